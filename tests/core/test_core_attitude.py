import math

from hypothesis import given
from hypothesis import strategies as st

from eso_offboard.core.attitude import euler_from_quat, normalized, quat_from_euler, yaw_from_quat
from eso_offboard.core.setpoint import body_z_ned

angle = st.floats(-3.1, 3.1)


@given(angle, st.floats(-1.5, 1.5), angle)
def test_euler_round_trip(roll, pitch, yaw):
    q = quat_from_euler(roll, pitch, yaw)
    assert abs(math.sqrt(sum(c * c for c in q)) - 1.0) < 1e-12
    r, p, y = euler_from_quat(q)
    assert abs(r - roll) < 1e-9 and abs(p - pitch) < 1e-9 and abs(y - yaw) < 1e-9
    assert yaw_from_quat(q) == y


def test_pitch_up_tilts_thrust_backwards():
    # nose up by 30 deg (yaw 0): body z (down) tilts forward (+x), so thrust (-z) points back and up
    s, c = math.sin(math.radians(30.0)), math.cos(math.radians(30.0))
    bz = body_z_ned(quat_from_euler(0.0, math.radians(30.0), 0.0))
    assert abs(bz[0] - s) < 1e-12 and abs(bz[1]) < 1e-12 and abs(bz[2] - c) < 1e-12


def test_normalized_rejects_zero_and_nan():
    assert normalized((0.0, 0.0, 0.0, 0.0)) is None
    assert normalized((math.nan, 0.0, 0.0, 1.0)) is None
    assert normalized((2.0, 0.0, 0.0, 0.0)) == (1.0, 0.0, 0.0, 0.0)
