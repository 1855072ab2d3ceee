"""ArduPilot Copter personality flown by a pymavlink client in GUIDED (127.0.0.1, in simulated
time: the mock and the client step together on one event loop)."""

from __future__ import annotations

import math

import pytest

from eso_offboard_sitl import MockVehicle
from eso_offboard_sitl import rotation as rot
from eso_offboard_sitl.client import MiniClient

GUIDED = 4

pytestmark = pytest.mark.flight  # starts a mock vehicle and flies it (pytest -m flight)


@pytest.fixture
def ardu(sim_loop):
    cli = MiniClient(loop=sim_loop)
    mv = MockVehicle("ardupilot", targets=[cli.address], disturbance="none", seed=4).start(sim_loop)
    cli.wait_for("HEARTBEAT")
    yield mv, cli
    mv.stop()
    cli.close()
    assert mv.error is None


def _guided_armed(cli: MiniClient) -> None:
    assert cli.command(176, 1.0, GUIDED).result == 0  # DO_SET_MODE: custom mode in param2
    assert cli.command(400, 1.0).result == 0


def test_heartbeat_and_param_encoding(ardu) -> None:
    mv, cli = ardu
    hb = cli.last["HEARTBEAT"]
    assert (hb.autopilot, hb.type, hb.custom_mode) == (3, 2, 0)  # ARDUPILOTMEGA, quad, STABILIZE
    cli.send(cli.mav.set_mode_encode(1, 1, GUIDED))  # the SET_MODE message works too
    hb = cli.wait_for("HEARTBEAT", 2.0, lambda m: m.custom_mode == GUIDED)
    assert hb.base_mode & 1 and not hb.base_mode & 128
    cli.send(cli.mav.param_set_encode(1, 1, b"GUID_OPTIONS", 8.0, 6))  # ArduPilot: plain cast
    pv = cli.wait_for("PARAM_VALUE", 2.0, lambda m: m.param_id == "GUID_OPTIONS")
    assert pv.param_value == 8.0 and mv.param("GUID_OPTIONS") == 8
    assert cli.command(520, 1.0).result == 0
    assert cli.last["AUTOPILOT_VERSION"].capabilities & (1 << 17)  # C-cast params


def test_guided_attitude_thrust_is_throttle_with_guid_options_bit3(ardu) -> None:
    mv, cli = ardu
    mv.set_param("GUID_OPTIONS", 8)
    _guided_armed(cli)
    cli.stream_attitude(1.2, 0.65)
    s = mv.snapshot()
    assert s.mode == "GUIDED" and s.pos_ned_m[2] < -0.3 and s.vel_ned_m_s[2] < -1.0  # accelerating up
    a_up = -s.acc_ned_m_s2[2]
    assert a_up == pytest.approx((0.65 - 0.5) / 0.5 * 9.8, rel=0.1)  # T/W 2: throttle is thrust
    cli.stream_attitude(1.0, 0.30)
    s = mv.snapshot()
    assert s.acc_ned_m_s2[2] == pytest.approx((0.5 - 0.30) / 0.5 * 9.8, rel=0.1)
    # angle boost: a 20 deg bank with throttle 0.5 keeps the vertical force (ATC_ANGLE_BOOST=1)
    cli.stream_attitude(1.0, 0.5, rot.from_euler(math.radians(20.0), 0.0, 0.0))
    s = mv.snapshot()
    assert abs(s.acc_ned_m_s2[2]) < 0.5
    assert s.acc_ned_m_s2[1] == pytest.approx(9.8 * math.tan(math.radians(20.0)), rel=0.15)


def test_guided_thrust_is_climb_rate_without_bit3(ardu) -> None:
    mv, cli = ardu
    assert mv.param("GUID_OPTIONS") == 0
    _guided_armed(cli)
    cli.stream_attitude(2.0, 0.7)  # (0.7 - 0.5) * 2 * WPNAV_SPEED_UP 2.5 m/s = 1.0 m/s up
    s = mv.snapshot()
    assert s.vel_ned_m_s[2] == pytest.approx(-1.0, abs=0.2)
    cli.stream_attitude(1.0, 0.5)  # 0.5 = hold altitude
    s = mv.snapshot()
    assert abs(s.vel_ned_m_s[2]) < 0.15
    z_hold = s.pos_ned_m[2]
    cli.stream_attitude(0.7, 0.5)
    assert abs(mv.snapshot().pos_ned_m[2] - z_hold) < 0.15
    cli.stream_attitude(1.2, 0.3)  # (0.3 - 0.5) * 2 * WPNAV_SPEED_DN 1.5 m/s = 0.6 m/s down
    assert mv.snapshot().vel_ned_m_s[2] == pytest.approx(0.6, abs=0.15)


def test_guid_timeout_levels_and_holds_altitude(ardu) -> None:
    mv, cli = ardu
    mv.set_param("GUID_TIMEOUT", 0.5)
    _guided_armed(cli)
    cli.stream_attitude(1.5, 0.75)  # climb first
    tilted = rot.from_euler(math.radians(15.0), 0.0, math.radians(30.0))
    cli.stream_attitude(0.5, 0.5, tilted)
    assert math.degrees(rot.tilt_of(mv.snapshot().q_wxyz)) > 10.0
    # no more targets: levelling starts once GUID_TIMEOUT has passed (mock clock), not before
    end = cli.now() + 3.0
    while mv.ap.guided_att_active and cli.now() < end:
        assert math.degrees(rot.tilt_of(mv.snapshot().q_wxyz)) > 10.0, "levelled before GUID_TIMEOUT"
        cli.pump(0.01)
    waited = mv.snapshot().t_s - mv.ap.last_target_s
    # late by at most the mock's longest sleep (20 ms) and this poll (10 ms): in simulated time no
    # thread scheduling comes on top (the wall clock needed 0.25 s of slack)
    assert 0.5 <= waited < 0.5 + 0.03, waited
    cli.pump(0.6)  # ~5 attitude time constants
    s = mv.snapshot()
    assert math.degrees(rot.tilt_of(s.q_wxyz)) < 2.0
    assert math.degrees(rot.yaw_of(s.q_wxyz)) == pytest.approx(30.0, abs=3.0)  # yaw held
    cli.pump(1.0)
    assert abs(mv.snapshot().vel_ned_m_s[2]) < 0.2  # zero climb rate
    assert mv.snapshot().mode == "GUIDED"


def test_non_unit_quaternion_and_throttle_ignore_are_rejected(ardu) -> None:
    mv, cli = ardu
    mv.set_param("GUID_OPTIONS", 8)
    _guided_armed(cli)
    cli.received["STATUSTEXT"].clear()
    cli.stream_attitude(0.5, 0.9, (1.01, 0.0, 0.0, 0.0))
    s = mv.snapshot()
    assert s.landed and s.thrust_n < 1.0
    texts = [m.text for _, m in cli.received["STATUSTEXT"]]
    assert any("non-unit" in t for t in texts), texts
    cli.attitude_target((1.0, 0.0, 0.0, 0.0), 0.9, type_mask=7 | 64)
    cli.pump(0.2)
    assert mv.snapshot().landed
    assert any("THROTTLE_IGNORE" in m.text for _, m in cli.received["STATUSTEXT"])


def test_nav_takeoff_in_guided_then_land(ardu) -> None:
    mv, cli = ardu
    _guided_armed(cli)
    assert cli.command(22, 0, 0, 0, 0, 0, 0, 1.0).result == 0
    end = cli.now() + 6.0
    while cli.now() < end and mv.snapshot().pos_ned_m[2] > -0.95:
        cli.pump(0.05)
    assert mv.snapshot().pos_ned_m[2] == pytest.approx(-1.0, abs=0.1)
    assert cli.command(21).result == 0
    cli.wait_for("HEARTBEAT", 2.0, lambda m: m.custom_mode == 9)  # LAND
