"""Streams, set-point frames, commands and the mission protocol of both personalities (MiniClient
on 127.0.0.1, in simulated time: the mocks and the clients step together on one event loop).
Judged on the mock's true state."""

from __future__ import annotations

import math

import pytest

from eso_offboard_sitl import MockVehicle
from eso_offboard_sitl import rotation as rot
from eso_offboard_sitl.client import MiniClient
from eso_offboard_sitl.geodesy import ned_to_global

GUIDED, AUTO = 4, 3
PX4_OFFBOARD_MODE = (1, 6)  # DO_SET_MODE params: custom flag, main mode
HOME = (47.397742, 8.545594, 488.0)

pytestmark = pytest.mark.flight  # starts a mock vehicle and flies it (pytest -m flight)


def _vehicle(loop, autopilot: str, **kw):
    cli = MiniClient(loop=loop)
    cli.keep |= {"MISSION_ITEM_REACHED", "MISSION_CURRENT", "MISSION_ACK"}
    mv = MockVehicle(autopilot, targets=[cli.address], disturbance="none", profile="ideal", **kw).start(loop)
    cli.wait_for("HEARTBEAT")
    # a position estimate before commanding, as a ground station waits for one: the first heartbeat
    # goes out at start, before the first estimate, and PX4 refuses to arm or take off without one
    cli.wait_for("LOCAL_POSITION_NED")
    return mv, cli


@pytest.fixture
def px4(sim_loop):
    mv, cli = _vehicle(sim_loop, "px4")
    yield mv, cli
    mv.stop()
    cli.close()
    assert mv.error is None


@pytest.fixture
def ardu(sim_loop):
    mv, cli = _vehicle(sim_loop, "ardupilot")
    yield mv, cli
    mv.stop()
    cli.close()
    assert mv.error is None


def _wait(mv: MockVehicle, cond, timeout_s: float, cli: MiniClient) -> bool:
    end = cli.now() + timeout_s
    while cli.now() < end:
        if cond(mv.snapshot()):
            return True
        cli.pump(0.05)
    return False


def test_default_streams_carry_gps_battery_hud_and_ekf(px4, ardu) -> None:
    for (_mv, cli), ekf in ((px4, False), (ardu, True)):
        types = {m.get_type() for m in cli.pump(2.2)}
        assert {"GPS_RAW_INT", "VFR_HUD", "BATTERY_STATUS", "MISSION_CURRENT", "SYS_STATUS"} <= types
        assert ("EKF_STATUS_REPORT" in types) == ekf
        gps = cli.last["GPS_RAW_INT"]
        assert gps.fix_type == 3 and gps.satellites_visible >= 6
        assert (gps.lat, gps.lon) == (round(HOME[0] * 1e7), round(HOME[1] * 1e7))
        assert cli.last["VFR_HUD"].alt == pytest.approx(HOME[2], abs=0.1)
    mv, cli = ardu
    assert cli.last["EKF_STATUS_REPORT"].flags & 512  # predicted horizontal absolute position


def test_ardupilot_request_data_stream_sets_the_group_rate(ardu) -> None:
    mv, cli = ardu
    cli.send(cli.mav.request_data_stream_encode(1, 1, 10, 2, 1))  # EXTRA1 (ATTITUDE) at 2 Hz
    cli.pump(0.3)
    n = sum(m.get_type() == "ATTITUDE" for m in cli.pump(2.0))
    assert 3 <= n <= 5, n
    cli.send(cli.mav.request_data_stream_encode(1, 1, 0, 0, 0))  # ALL: stop
    cli.pump(0.3)
    types = [m.get_type() for m in cli.pump(1.5)]
    assert "ATTITUDE" not in types and "GPS_RAW_INT" not in types and "HEARTBEAT" in types


def test_px4_refuses_to_stop_its_heartbeat_but_stops_other_streams(px4) -> None:
    _mv, cli = px4
    assert cli.command(511, 0, -1.0).result == 4  # HEARTBEAT: MAV_RESULT_FAILED, as PX4 answers
    assert cli.command(511, 24, -1.0).result == 0  # GPS_RAW_INT: stopped
    cli.pump(0.3)
    types = [m.get_type() for m in cli.pump(2.2)]
    assert types.count("HEARTBEAT") >= 2 and "GPS_RAW_INT" not in types


def _px4_takeoff(mv: MockVehicle, cli: MiniClient, alt_m: float = 3.0) -> None:
    mv.set_param("MIS_TAKEOFF_ALT", alt_m)
    assert cli.command(400, 1.0).result == 0
    assert cli.command(22, 0, 0, 0, math.nan, math.nan, math.nan, math.nan).result == 0
    assert _wait(mv, lambda s: s.mode == "AUTO.LOITER", 10.0, cli)


def test_px4_body_ned_velocity_is_rotated_by_the_attitude(px4) -> None:
    mv, cli = px4
    _px4_takeoff(mv, cli)
    yaw = math.radians(60.0)
    hold = mv.snapshot().pos_ned_m
    cli.position_target(hold, yaw=yaw, type_mask=0b100111111000)  # one set-point, then OFFBOARD
    assert cli.command(176, *PX4_OFFBOARD_MODE).result == 0
    for _ in range(60):  # turn to 60 deg in place (position set-point with yaw)
        cli.position_target(hold, yaw=yaw, type_mask=0b100111111000)
        cli.pump(0.05)
    assert abs(rot.yaw_of(mv.snapshot().q_wxyz) - yaw) < math.radians(5)
    t_end = cli.now() + 3.0
    while cli.now() < t_end:  # body forward 1.5 m/s, yaw held (MAVSDK set_velocity_body)
        cli.send(
            cli.mav.set_position_target_local_ned_encode(
                0, 1, 1, 8, 0b010111000111, 0, 0, 0, 1.5, 0, 0, 0, 0, 0, 0, 0
            )
        )
        cli.pump(0.05)
    v = mv.snapshot().vel_ned_m_s
    assert mv.snapshot().mode == "OFFBOARD"
    assert v[0] == pytest.approx(1.5 * math.cos(yaw), abs=0.25) and v[1] == pytest.approx(
        1.5 * math.sin(yaw), abs=0.25
    )


def test_px4_do_reposition_flies_there_and_holds_in_loiter(px4) -> None:
    mv, cli = px4
    _px4_takeoff(mv, cli)
    lat, lon, _ = ned_to_global(*HOME, (8.0, -6.0, 0.0))
    cli.send(
        cli.mav.command_int_encode(
            1, 1, 0, 192, 0, 0, -1, 1, 0, math.nan, int(lat * 1e7), int(lon * 1e7), HOME[2] + 5.0
        )
    )
    ack = cli.wait_for("COMMAND_ACK", 2.0, lambda m: m.command == 192)
    assert ack.result == 0
    assert _wait(
        mv,
        lambda s: math.dist(s.pos_ned_m, (8.0, -6.0, -5.0)) < 0.5 and abs(s.vel_ned_m_s[0]) < 0.2,
        15.0,
        cli,
    )
    assert mv.snapshot().mode == "AUTO.LOITER"


def test_ardupilot_guided_goto_global_target_and_change_speed(ardu) -> None:
    mv, cli = ardu
    assert cli.command(176, 1.0, GUIDED).result == 0
    assert cli.command(400, 1.0).result == 0
    assert cli.command(22, 0, 0, 0, 0, 0, 0, 4.0).result == 0
    assert _wait(mv, lambda s: s.pos_ned_m[2] < -3.7, 8.0, cli)
    assert cli.command(178, 1, 2.0, -1).result == 0  # DO_CHANGE_SPEED 2 m/s
    lat, lon, _ = ned_to_global(*HOME, (10.0, 0.0, 0.0))
    cli.send(cli.mav.mission_item_encode(1, 1, 0, 3, 16, 2, 1, 0, 0, 0, 0, lat, lon, 4.0))  # guided goto
    assert cli.wait_for("MISSION_ACK", 2.0).type == 0
    speeds = []
    ok = _wait(
        mv,
        lambda s: (
            speeds.append(math.hypot(*s.vel_ned_m_s[:2])) or math.dist(s.pos_ned_m, (10.0, 0, -4.0)) < 0.5
        ),
        15.0,
        cli,
    )
    assert ok and max(speeds) == pytest.approx(2.0, abs=0.4)
    lat, lon, _ = ned_to_global(*HOME, (10.0, 6.0, 0.0))
    cli.send(
        cli.mav.set_position_target_global_int_encode(
            0, 1, 1, 6, 0b110111111000, int(lat * 1e7), int(lon * 1e7), 5.0, 0, 0, 0, 0, 0, 0, 0, 0
        )
    )
    assert _wait(mv, lambda s: math.dist(s.pos_ned_m, (10.0, 6.0, -5.0)) < 0.5, 15.0, cli)


def _upload(cli: MiniClient, items: list[tuple], request: str) -> int:
    cli.send(cli.mav.mission_count_encode(1, 1, len(items), 0))
    for _ in items:
        req = cli.wait_for(request, 2.0)
        frame, cmd, p1, p2, x, y, z = items[req.seq]
        cli.send(cli.mav.mission_item_int_encode(1, 1, req.seq, frame, cmd, 0, 1, p1, p2, 0, 0, x, y, z, 0))
    return cli.wait_for("MISSION_ACK", 2.0).type


def _download(cli: MiniClient) -> list:
    cli.send(cli.mav.mission_request_list_encode(1, 1, 0))
    n = cli.wait_for("MISSION_COUNT", 2.0).count
    out = []
    for seq in range(n):
        cli.send(cli.mav.mission_request_int_encode(1, 1, seq, 0))
        out.append(cli.wait_for("MISSION_ITEM_INT", 2.0, lambda m, s=seq: m.seq == s))
    return out


def _wp(north: float, east: float, alt: float, hold: float = 0.0) -> tuple:
    lat, lon, _ = ned_to_global(*HOME, (north, east, 0.0))
    return (6, 16, hold, 0.0, int(lat * 1e7), int(lon * 1e7), alt)


def test_mission_round_trip_clear_and_ardupilot_home_item(px4, ardu) -> None:
    items = [_wp(5, 0, 3), (2, 178, 1, 3.0, 0, 0, 0), _wp(5, 5, 4)]
    for (_mv, cli), request, home0 in ((px4, "MISSION_REQUEST_INT", False), (ardu, "MISSION_REQUEST", True)):
        assert _upload(cli, [_wp(0, 0, 0), *items] if home0 else items, request) == 0
        got = _download(cli)
        assert len(got) == (4 if home0 else 3)
        if home0:  # ArduPilot item 0 is home, whatever was uploaded there
            assert (got[0].x, got[0].y) == (round(HOME[0] * 1e7), round(HOME[1] * 1e7))
            got = got[1:]
        assert [(g.command, g.x, g.y, g.z) for g in got] == [(c, x, y, z) for _, c, _, _, x, y, z in items]
        cli.send(cli.mav.mission_clear_all_encode(1, 1, 0))
        assert cli.wait_for("MISSION_ACK", 2.0).type == 0
        assert len(_download(cli)) == (1 if home0 else 0)


def test_px4_mission_from_the_ground_reports_each_item_then_rtl_climbs_first(px4) -> None:
    mv, cli = px4
    mv.set_param("RTL_RETURN_ALT", 6.0)
    items = [_wp(0, 0, 3), (2, 178, 1, 3.0, 0, 0, 0), _wp(6, 0, 3), (2, 20, 0, 0, 0, 0, 0)]
    assert _upload(cli, items, "MISSION_REQUEST_INT") == 0
    assert cli.command(400, 1.0).result == 0
    assert cli.command(176, 1, 4, 4).result == 0  # AUTO.MISSION
    assert _wait(mv, lambda s: s.mode == "AUTO.RTL", 25.0, cli)
    reached = [m.seq for _, m in cli.received["MISSION_ITEM_REACHED"]]
    assert reached[:3] == [0, 1, 2], reached
    # RTL: climbs to RTL_RETURN_ALT over the last waypoint before heading home
    climbed = _wait(mv, lambda s: s.pos_ned_m[2] < -5.7, 8.0, cli)
    assert climbed and mv.snapshot().pos_ned_m[0] > 5.0
    assert _wait(mv, lambda s: not s.armed, 30.0, cli)
    s = mv.snapshot()
    assert math.hypot(s.pos_ned_m[0], s.pos_ned_m[1]) < 1.0 and s.landed


def test_ardupilot_auto_mission_after_guided_takeoff(ardu) -> None:
    mv, cli = ardu
    items = [_wp(0, 0, 0), _wp(0, 5, 3, hold=1.0), (3, 21, 0, 0, 0, 0, 0)]  # home, waypoint, land
    assert _upload(cli, items, "MISSION_REQUEST") == 0
    assert cli.command(176, 1.0, GUIDED).result == 0
    assert cli.command(400, 1.0).result == 0
    assert cli.command(22, 0, 0, 0, 0, 0, 0, 3.0).result == 0
    assert _wait(mv, lambda s: s.pos_ned_m[2] < -2.7, 8.0, cli)
    assert cli.command(176, 1.0, AUTO).result == 0
    assert _wait(mv, lambda s: not s.armed, 25.0, cli)
    s = mv.snapshot()
    # lands where the waypoint's hold ended: near it (the mock overshoots a stop by up to ~1.2 m)
    assert s.pos_ned_m[1] == pytest.approx(5.0, abs=1.3) and abs(s.pos_ned_m[0]) < 0.3 and s.landed
    assert [m.seq for _, m in cli.received["MISSION_ITEM_REACHED"]][:1] == [1]


def test_ardupilot_do_reposition_switches_to_guided_and_flies_there(ardu) -> None:
    mv, cli = ardu
    assert cli.command(176, 1.0, GUIDED).result == 0
    assert cli.command(400, 1.0).result == 0
    assert cli.command(22, 0, 0, 0, 0, 0, 0, 3.0).result == 0
    assert _wait(mv, lambda s: s.pos_ned_m[2] < -2.7, 8.0, cli)
    assert cli.command(176, 1.0, 5).result == 0  # LOITER: reposition without the flag is refused
    lat, lon, _ = ned_to_global(*HOME, (-5.0, 4.0, 0.0))
    args = (0, 0, 0, 192, 0, 0, -1, 0, 0, math.nan, int(lat * 1e7), int(lon * 1e7), 4.0)
    cli.send(cli.mav.command_int_encode(1, 1, 6, *args[3:]))
    assert cli.wait_for("COMMAND_ACK", 2.0, lambda m: m.command == 192).result == 4  # FAILED
    flagged = (192, 0, 0, -1, 1, 0, math.nan, int(lat * 1e7), int(lon * 1e7), 4.0)
    cli.send(cli.mav.command_int_encode(1, 1, 6, *flagged))
    assert cli.wait_for("COMMAND_ACK", 2.0, lambda m: m.command == 192).result == 0
    assert _wait(mv, lambda s: math.dist(s.pos_ned_m, (-5.0, 4.0, -4.0)) < 0.5, 12.0, cli)
    assert mv.snapshot().mode == "GUIDED"
