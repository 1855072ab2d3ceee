"""Saturation and force-to-setpoint: properties (hypothesis), round trips, edge cases.

The quaternion checks use an independent formula (vector rotation ``q v q*`` with the Hamilton
product, and the ZYX Euler yaw), not the rotation-matrix code under test.
"""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from eso_offboard.core.saturation import ForceLimits, saturate_force
from eso_offboard.core.setpoint import (
    ThrustModel,
    attitude_thrust_from_force,
    force_from_attitude_thrust,
    wrap_pi,
)

any_float = st.floats(allow_nan=True, allow_infinity=True)
sane = st.floats(min_value=-1e4, max_value=1e4, allow_nan=False)
forces = st.tuples(any_float, any_float, any_float)
yaws = st.floats(min_value=-50.0, max_value=50.0)


def qmul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def rotate(q, v):
    """Body vector v expressed in NED: q v q* (Hamilton)."""
    w, x, y, z = q
    return qmul(qmul(q, (0.0, *v)), (w, -x, -y, -z))[1:]


def euler_yaw(q):
    w, x, y, z = q
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def tilt_rad(f):
    h = math.hypot(f[0], f[1])
    return 0.0 if h == 0.0 else math.atan2(h, -f[2])


@st.composite
def limits(draw):
    fmax = draw(st.floats(min_value=1.0, max_value=200.0))
    fmin = draw(st.floats(min_value=0.0, max_value=0.9)) * fmax
    tilt = draw(st.floats(min_value=0.0, max_value=math.radians(85.0)))
    return ForceLimits(max_thrust_n=fmax, min_thrust_n=fmin, max_tilt_rad=tilt, hover_thrust_n=0.5 * fmax)


@given(forces, limits())
@settings(max_examples=400, deadline=None)
def test_saturation_always_finite_within_thrust_and_tilt(f, lim):
    out = saturate_force(f, lim)
    assert all(math.isfinite(x) for x in out)
    mag = math.sqrt(sum(x * x for x in out))
    assert lim.min_thrust_n * (1 - 1e-12) - 1e-12 <= mag <= lim.max_thrust_n * (1 + 1e-12)
    assert out[2] <= 0.0  # never pushes down
    assert tilt_rad(out) <= lim.max_tilt_rad + 1e-9


@given(st.tuples(sane, sane, sane), limits())
@settings(max_examples=300, deadline=None)
def test_saturation_keeps_feasible_forces_and_horizontal_direction(f, lim):
    out = saturate_force(f, lim)
    feasible = (
        -f[2] >= lim.min_thrust_n
        and math.sqrt(sum(x * x for x in f)) <= lim.max_thrust_n
        and tilt_rad(f) <= lim.max_tilt_rad
    )
    if feasible:
        assert out == pytest.approx(f, rel=1e-12, abs=1e-12)
    if math.hypot(out[0], out[1]) > 1e-9 * lim.max_thrust_n:  # direction kept, never flipped
        assert out[0] * f[0] >= 0 and out[1] * f[1] >= 0
        assert abs(out[0] * f[1] - out[1] * f[0]) <= 1e-9 * (abs(f[0]) + abs(f[1])) * lim.max_thrust_n


def test_saturation_vertical_priority_and_edge_cases():
    lim = ForceLimits(max_thrust_n=40.0, min_thrust_n=2.0, max_tilt_rad=math.radians(45), hover_thrust_n=19.6)
    # vertical beyond max: all of it to vertical, nothing left for horizontal
    assert saturate_force((10.0, 0.0, -50.0), lim) == (0.0, 0.0, -40.0)
    # margin-limited horizontal: |F_h| = sqrt(40^2 - 30^2) = 26.46 < 30 tan 45
    out = saturate_force((100.0, 0.0, -30.0), lim)
    assert out[2] == -30.0 and out[0] == pytest.approx(math.sqrt(40.0**2 - 30.0**2))
    # downward / horizontal force: min thrust, horizontal within tilt at that thrust
    out = saturate_force((3.0, 4.0, 10.0), lim)
    assert out[2] == -2.0 and math.hypot(out[0], out[1]) == pytest.approx(2.0)
    assert out[0] / out[1] == pytest.approx(0.75)
    for bad in ((math.nan, 0.0, -10.0), (0.0, math.inf, -10.0), (0.0, 0.0, -math.inf)):
        assert saturate_force(bad, lim) == (0.0, 0.0, -19.6)
    assert ForceLimits(max_thrust_n=40.0, min_thrust_n=2.0).fallback_force_ned_n == (0.0, 0.0, -21.0)
    with pytest.raises(ValueError, match="min_thrust_n"):
        ForceLimits(max_thrust_n=10.0, min_thrust_n=10.0)
    with pytest.raises(ValueError, match="max_tilt_rad"):
        ForceLimits(max_thrust_n=10.0, max_tilt_rad=math.pi / 2)


@st.composite
def models(draw):
    return ThrustModel(
        hover_thrust=draw(st.floats(min_value=0.15, max_value=0.8)),
        mass_kg=draw(st.floats(min_value=0.2, max_value=20.0)),
        thr_mdl_fac=draw(st.floats(min_value=0.0, max_value=1.0)),
        thrust_min=draw(st.floats(min_value=0.0, max_value=0.1)),
        thrust_max=draw(st.floats(min_value=0.9, max_value=1.0)),
        angle_boost=draw(st.booleans()),
    )


@given(forces, st.floats(allow_nan=True, allow_infinity=True), models())
@settings(max_examples=400, deadline=None)
def test_setpoint_always_unit_quaternion_and_thrust_in_range(f, yaw, model):
    q, thr = attitude_thrust_from_force(f, yaw, model)
    assert all(math.isfinite(x) for x in q) and math.isfinite(thr)
    assert abs(math.sqrt(sum(x * x for x in q)) - 1.0) < 1e-12
    assert q[0] >= 0.0
    assert model.thrust_min <= thr <= model.thrust_max


@given(
    st.floats(min_value=0.0, max_value=math.radians(80)),
    st.floats(min_value=-math.pi, max_value=math.pi),
    st.floats(min_value=1.0, max_value=50.0),
    yaws,
    models(),
)
@settings(max_examples=400, deadline=None)
def test_round_trip_force_direction_quaternion_against_independent_formula(tilt, az, mag, yaw, model):
    f = (mag * math.sin(tilt) * math.cos(az), mag * math.sin(tilt) * math.sin(az), -mag * math.cos(tilt))
    q, thr = attitude_thrust_from_force(f, yaw, model)
    # body z (down) in NED must be -F/|F|
    zb = rotate(q, (0.0, 0.0, 1.0))
    assert zb == pytest.approx(tuple(-x / mag for x in f), abs=1e-9)
    # heading: PX4's construction gives exactly the requested ZYX yaw while upright
    assert math.cos(euler_yaw(q) - yaw) == pytest.approx(1.0, abs=1e-9)
    # and the body x axis is orthogonal to y_C = (-sin yaw, cos yaw, 0)
    xb = rotate(q, (1.0, 0.0, 0.0))
    assert abs(-math.sin(yaw) * xb[0] + math.cos(yaw) * xb[1]) < 1e-9
    # force back from attitude + thrust, when the thrust was not clamped
    if model.thrust_min < thr < model.thrust_max:
        back = force_from_attitude_thrust(q, thr, model)
        assert back == pytest.approx(f, rel=1e-9, abs=1e-9)


def test_pure_yaw_hover_and_thrust_meanings():
    model = ThrustModel(hover_thrust=0.4, mass_kg=1.5)
    for yaw in (0.0, 0.7, -2.5, math.pi):
        q, thr = attitude_thrust_from_force((0.0, 0.0, -1.5 * 9.8), yaw, model)
        h = 0.5 * wrap_pi(yaw)
        expect = (math.cos(h), 0.0, 0.0, math.sin(h))
        if expect[0] < 0:
            expect = tuple(-x for x in expect)
        assert q == pytest.approx(expect, abs=1e-12)
        assert thr == pytest.approx(0.4)
    # PX4 meaning: |F| / F_max with F_max = M g / hover, linear
    _, thr = attitude_thrust_from_force((0.0, 0.0, -0.5 * 1.5 * 9.8), 0.0, model)
    assert thr == pytest.approx(0.2)


@pytest.mark.parametrize("fac", [0.0, 0.3, 0.7, 1.0])
def test_thr_mdl_fac_curve_is_inverted(fac):
    model = ThrustModel(hover_thrust=0.5, mass_kg=2.0, thr_mdl_fac=fac)
    for u in (0.05, 0.3, 0.5, 0.8, 1.0):
        assert model.curve_inverse(model.curve(u)) == pytest.approx(u, rel=1e-12)
        assert model.curve(u) == pytest.approx(fac * u * u + (1 - fac) * u)
    # hover force -> hover thrust for any curve
    _, thr = attitude_thrust_from_force((0.0, 0.0, -2.0 * 9.8), 0.0, model)
    assert thr == pytest.approx(0.5)
    _, thr = attitude_thrust_from_force(
        (0.0, 0.0, -2.0 * 9.8 / model.curve(0.5) * model.curve(0.8)), 0.0, model
    )
    assert thr == pytest.approx(0.8)


def test_angle_boost_pre_multiplies_by_cos_tilt():
    plain = ThrustModel(hover_thrust=0.5, mass_kg=2.0)
    boost = ThrustModel(hover_thrust=0.5, mass_kg=2.0, angle_boost=True)
    tilt = math.radians(30)
    f = (19.6 * math.tan(tilt), 0.0, -19.6)  # level-equivalent hover force, tilted
    q, u_plain = attitude_thrust_from_force(f, 0.0, plain)
    _, u_boost = attitude_thrust_from_force(f, 0.0, boost)
    assert u_boost == pytest.approx(u_plain * math.cos(tilt))
    assert u_boost == pytest.approx(0.5)  # ArduPilot divides by cos(tilt) again: hover throttle
    assert force_from_attitude_thrust(q, u_boost, boost) == pytest.approx(f)


def test_zero_and_downward_force_give_level_attitude_with_yaw_and_min_thrust():
    model = ThrustModel(hover_thrust=0.5, mass_kg=2.0, thrust_min=0.08)
    for f in ((0.0, 0.0, 0.0), (0.0, 0.0, 5.0), (3.0, -1.0, 0.0), (1e-12, 0.0, 0.0), (math.nan, 0.0, -10.0)):
        q, thr = attitude_thrust_from_force(f, 1.0, model)
        assert q == pytest.approx((math.cos(0.5), 0.0, 0.0, math.sin(0.5)))
        assert thr == 0.08


def test_yaw_wrap():
    model = ThrustModel(hover_thrust=0.5, mass_kg=2.0)
    f = (3.0, -2.0, -18.0)
    q0, _ = attitude_thrust_from_force(f, 0.5, model)
    for k in (-3, -1, 1, 7):
        qk, _ = attitude_thrust_from_force(f, 0.5 + 2 * math.pi * k, model)
        assert qk == pytest.approx(q0, abs=1e-9)
    assert wrap_pi(math.pi) == pytest.approx(math.pi) and wrap_pi(-math.pi) == pytest.approx(math.pi)
    assert wrap_pi(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
