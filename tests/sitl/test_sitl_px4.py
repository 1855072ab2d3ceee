"""PX4 personality over MAVLink (pymavlink client on 127.0.0.1, in simulated time: the mock and the
client step together on one event loop)."""

from __future__ import annotations

import asyncio
import math
import socket
import struct

import pytest

from eso_offboard_sitl import MockVehicle
from eso_offboard_sitl.client import MiniClient

OFFBOARD = 6 << 16
POSCTL = 3 << 16
AUTO_LAND = (4 << 16) | (6 << 24)
AUTO_LOITER = (4 << 16) | (3 << 24)

pytestmark = pytest.mark.flight  # starts a mock vehicle and flies it (pytest -m flight)


@pytest.fixture
def px4(sim_loop):
    cli = MiniClient(loop=sim_loop)
    mv = MockVehicle("px4", targets=[cli.address], disturbance="none", seed=2).start(sim_loop)
    cli.wait_for("HEARTBEAT")
    cli.wait_for("LOCAL_POSITION_NED")  # as a ground station does: a position estimate before arming
    yield mv, cli
    mv.stop()
    cli.close()
    assert mv.error is None


def test_arming_and_take_off_wait_for_a_local_position_estimate(sim_loop) -> None:
    """HealthAndArmingChecks/checks/modeCheck.cpp: POSCTL and AUTO.TAKEOFF need a local position;
    without one the arm is TEMPORARILY_REJECTED (Commander.cpp) and so is the take-off."""
    cli = MiniClient(loop=sim_loop)
    mv = MockVehicle("px4", targets=[cli.address], disturbance="none").start(sim_loop)
    try:
        cli.wait_for("HEARTBEAT")  # sent at start, before the first estimate (20-30 ms later)
        assert "LOCAL_POSITION_NED" not in cli.last
        assert cli.command(400, 1.0).result == 1
        assert cli.command(22, 0, 0, 0, 0, 0, 0, 0).result == 1
        texts = [str(m.text) for _, m in cli.received["STATUSTEXT"]] + [
            str(m.text) for m in cli.pump(0.05) if m.get_type() == "STATUSTEXT"
        ]
        assert any("No valid local position estimate" in t for t in texts), texts
        assert not mv.snapshot().armed
        cli.wait_for("LOCAL_POSITION_NED")
        assert cli.command(400, 1.0).result == 0 and mv.snapshot().armed
    finally:
        mv.stop()
        cli.close()


def test_heartbeat_ack_addressing_and_offboard_needs_one_recent_setpoint(px4) -> None:
    """PX4 offboardCheck.cpp: available once the latest setpoint is younger than COM_OF_LOSS_T."""
    mv, cli = px4
    hb = cli.last["HEARTBEAT"]
    assert (hb.autopilot, hb.type, hb.base_mode, hb.custom_mode) == (12, 2, 29, POSCTL)
    assert cli.last["HEARTBEAT"].get_srcComponent() == 1
    ack = cli.command(400, 1.0)
    assert (ack.result, ack.target_system, ack.target_component) == (0, 255, 190)
    ack = cli.command(176, 1.0, 6.0)  # no setpoint at all
    assert ack.result == 1  # TEMPORARILY_REJECTED
    cli.pump(0.1)  # the STATUSTEXT follows the ACK
    assert any(
        b"Offboard" in m.text.encode() if isinstance(m.text, str) else b"Offboard" in m.text
        for _, m in cli.received["STATUSTEXT"]
    )
    mv.set_param("COM_OF_LOSS_T", 0.3)
    cli.attitude_target((1.0, 0.0, 0.0, 0.0), 0.3)  # one setpoint, then too old
    cli.pump(0.5)
    assert cli.command(176, 1.0, 6.0).result == 1
    mv.set_param("COM_OF_LOSS_T", 1.0)
    cli.attitude_target((1.0, 0.0, 0.0, 0.0), 0.3)  # one recent setpoint is enough
    assert cli.command(176, 1.0, 6.0).result == 0
    assert mv.snapshot().mode == "OFFBOARD"
    t_accepted = cli.now()
    cli.stream_attitude(1.2, 0.3)  # keep it (COM_OF_LOSS_T) while a heartbeat (1 Hz) shows it
    t_hb, hb = cli.received["HEARTBEAT"][-1]
    assert t_hb > t_accepted and hb.custom_mode == OFFBOARD
    assert hb.base_mode == 157
    assert mv.snapshot().mode == "OFFBOARD"


def test_offboard_loss_after_com_of_loss_t_goes_to_com_obl_rc_act(px4) -> None:
    mv, cli = px4
    mv.set_param("COM_OF_LOSS_T", 0.5)
    mv.set_param("COM_OBL_RC_ACT", 4)  # Land
    cli.command(400, 1.0)
    cli.stream_attitude(1.2, 0.7)
    assert cli.command(176, 1.0, 6.0).result == 0
    last_sent = cli.stream_attitude(1.0, 0.55)  # climbing, in offboard
    assert mv.snapshot().mode == "OFFBOARD" and not mv.snapshot().landed
    while mv.snapshot().mode == "OFFBOARD" and cli.now() - last_sent < 3.0:
        cli.pump(0.005)
    elapsed = cli.now() - last_sent
    snap = mv.snapshot()
    assert snap.mode == "AUTO.LAND" and snap.custom_mode == AUTO_LAND
    assert elapsed >= 0.5, elapsed  # never early
    # on the mock's own clock: last setpoint received -> failsafe, within a few loop periods
    assert 0.5 <= mv.ap.mode_entry_s - mv.ap.last_setpoint_s < 0.5 + 0.1
    hb = cli.wait_for("HEARTBEAT", 2.0, lambda m: m.custom_mode == AUTO_LAND)
    assert hb.base_mode & 128


def test_messages_before_loss_keep_offboard(px4) -> None:
    """A 0.4 s gap (under COM_OF_LOSS_T = 1 s) is no loss."""
    mv, cli = px4
    cli.command(400, 1.0)
    cli.stream_attitude(1.2, 0.6)
    assert cli.command(176, 1.0, 6.0).result == 0
    cli.pump(0.4)
    cli.stream_attitude(0.3, 0.5)
    assert mv.snapshot().mode == "OFFBOARD"


def test_params_bytewise_ints_set_and_list(px4) -> None:
    mv, cli = px4
    mav = cli.mav
    cli.send(mav.param_request_read_encode(1, 1, b"COM_OBL_RC_ACT", -1))
    pv = cli.wait_for("PARAM_VALUE", 2.0, lambda m: m.param_id == "COM_OBL_RC_ACT")
    assert pv.param_type == 6 and struct.unpack("<i", struct.pack("<f", pv.param_value))[0] == 0
    cli.send(mav.param_set_encode(1, 1, b"COM_OF_LOSS_T", 2.5, 9))
    pv = cli.wait_for("PARAM_VALUE", 2.0, lambda m: m.param_id == "COM_OF_LOSS_T")
    assert pv.param_value == pytest.approx(2.5) and mv.param("COM_OF_LOSS_T") == 2.5
    value = struct.unpack("<f", struct.pack("<i", 5))[0]
    cli.send(mav.param_set_encode(1, 1, b"COM_OBL_RC_ACT", value, 6))
    cli.wait_for("PARAM_VALUE", 2.0, lambda m: m.param_id == "COM_OBL_RC_ACT")
    assert mv.param("COM_OBL_RC_ACT") == 5
    cli.received["PARAM_VALUE"].clear()
    cli.send(mav.param_request_list_encode(1, 1))
    cli.pump(0.3)
    ids = {m.param_id for _, m in cli.received["PARAM_VALUE"]}
    assert {"COM_OF_LOSS_T", "COM_OBL_RC_ACT", "MPC_THR_HOVER", "THR_MDL_FAC", "MPC_XY_P"} <= ids
    assert all(m.param_count == len(mv.ap.params) for _, m in cli.received["PARAM_VALUE"])


def test_autopilot_version_and_message_interval(px4) -> None:
    mv, cli = px4
    ack = cli.command(512, 148.0)
    assert ack.result == 0
    av = cli.last["AUTOPILOT_VERSION"]
    assert av.capabilities & 8192 and av.capabilities & 16  # MAVLink 2, byte-wise params (PX4)
    assert av.flight_sw_version >> 24 == 1
    del cli.last["AUTOPILOT_VERSION"]
    assert cli.command(520, 1.0).result == 0
    assert "AUTOPILOT_VERSION" in cli.last
    assert cli.command(511, 30.0, 100_000.0).result == 0  # ATTITUDE at 10 Hz
    assert cli.command(511, 32.0, 200_000.0).result == 0  # LOCAL_POSITION_NED at 5 Hz
    cli.pump(0.2)
    n0 = {k: len(cli.received[k]) for k in ("LOCAL_POSITION_NED",)}
    seen = [m.get_type() for m in cli.pump(1.0)]
    assert 7 <= seen.count("ATTITUDE") <= 13
    assert 3 <= len(cli.received["LOCAL_POSITION_NED"]) - n0["LOCAL_POSITION_NED"] <= 7
    assert cli.command(12345, 0.0).result == 3  # UNSUPPORTED, still acknowledged


@pytest.mark.parametrize("interval_us", [20_000.0, 10_000.0])
def test_position_stream_sends_each_estimate_once_as_it_arrives(px4, interval_us) -> None:
    """PX4 LOCAL_POSITION_NED.hpp sends only an updated vehicle_local_position, and
    mavlink_stream.cpp leaves a due slot open until it does: at the estimator's rate or faster,
    every estimate goes out once, with no wait for a slot on top of its latency."""
    mv, cli = px4
    sensor = mv.profile.sensor
    assert cli.command(511, 32.0, interval_us).result == 0
    cli.pump(0.3)
    cli.received["LOCAL_POSITION_NED"].clear()
    cli.pump(2.0)
    now, now_tb_ms = cli.now(), mv.time_boot_ms()
    rows = cli.received["LOCAL_POSITION_NED"]
    stamps = [m.time_boot_ms for _, m in rows]
    ages_ms = [now_tb_ms - (now - t) * 1e3 - m.time_boot_ms for t, m in rows]
    assert len(stamps) == len(set(stamps))  # no estimate twice
    assert abs(len(stamps) - 2.0 * sensor.rate_hz) <= 4  # none skipped
    budget_ms = (sensor.latency_s + sensor.latency_jitter_s) * 1e3 + 2.0  # + the clocks' milliseconds
    assert max(ages_ms) <= budget_ms, (max(ages_ms), budget_ms)


def test_position_setpoint_cascade_reaches_and_holds_a_point(px4) -> None:
    mv, cli = px4
    target = (1.0, -1.0, -2.0)
    cli.command(400, 1.0)
    end = cli.now() + 1.1
    while cli.now() < end:
        cli.position_target(target, type_mask=0b110111111000)  # position only (+ yaw ignored bits)
        cli.pump(0.05)
    assert cli.command(176, 1.0, 6.0).result == 0
    reached_at = None
    hold: list[float] = []
    t_end = cli.now() + 8.0
    while cli.now() < t_end:
        cli.position_target(target, type_mask=0b110111111000)
        cli.pump(0.05)
        err = math.dist(mv.snapshot().pos_ned_m, target)
        if reached_at is None and err < 0.1:
            reached_at = cli.now()
        elif reached_at is not None:
            hold.append(err)
            if cli.now() - reached_at > 1.0:
                break
    assert reached_at is not None, "never reached the point"
    assert max(hold) < 0.15, hold  # and holds it for a second
    assert mv.snapshot().mode == "OFFBOARD"
    # LOCAL_POSITION_NED agrees with the truth (same frame, noise 1 cm)
    lp = cli.last["LOCAL_POSITION_NED"]
    assert math.dist((lp.x, lp.y, lp.z), mv.snapshot().pos_ned_m) < 0.1


def test_tcp_client_commands_and_receives_telemetry(sim_loop) -> None:
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    mv = MockVehicle("px4", targets=[], tcp_bind=("127.0.0.1", 0), disturbance="none").start(sim_loop)
    try:
        sim_loop.run_until_complete(asyncio.sleep(0.1))  # a position estimate, which arming needs
        assert mv.tcp_address is not None
        with socket.create_connection(mv.tcp_address, timeout=1.0) as conn:
            conn.setblocking(False)
            mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
            mav.robust_parsing = True
            conn.sendall(mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(mav))
            seen: dict[str, object] = {}
            end = sim_loop.time() + 1.5
            while sim_loop.time() < end and not {"COMMAND_ACK", "HEARTBEAT", "LOCAL_POSITION_NED"} <= set(
                seen
            ):
                sim_loop.run_until_complete(asyncio.sleep(0.01))  # the mock accepts, answers, streams
                try:
                    data = conn.recv(65536)
                except BlockingIOError:
                    continue
                for msg in mav.parse_buffer(data) or []:
                    seen[msg.get_type()] = msg
        assert seen["COMMAND_ACK"].result == 0 and seen["COMMAND_ACK"].target_system == 255
        assert mv.snapshot().armed
    finally:
        mv.stop()
