"""The mock's ArduPilot reports on the ground or in the air as ArduCopter does: HEARTBEAT
``system_status`` STANDBY while landed (armed on the ground too), ACTIVE in the air
(``GCS_MAVLink_Copter.cpp`` ``vehicle_system_status``), as the recorded ArduCopter SITL's
heartbeats show (``tests/data/loiter_handback_cut.tlog``: the LOITER hand-back without a pilot,
down to touchdown and the disarm); EXTENDED_SYS_STATE only when asked for."""

from __future__ import annotations

from pathlib import Path

import pytest
from pymavlink import mavutil

from eso_offboard_sitl import MockVehicle
from eso_offboard_sitl.client import MiniClient

DATA = Path(__file__).resolve().parents[1] / "data"
GUIDED, LOITER = 4, 5
STANDBY, ACTIVE = 3, 4

pytestmark = pytest.mark.flight


def _changes(seq: list[tuple]) -> list[tuple]:
    """(armed, mode, system_status) at each change."""
    out: list[tuple] = []
    for k in seq:
        if not out or out[-1] != k:
            out.append(k)
    return out


def test_the_recorded_heartbeats_are_standby_on_the_ground_armed_and_active_in_the_air() -> None:
    m = mavutil.mavlink_connection(str(DATA / "loiter_handback_cut.tlog"))
    seq = []
    while (msg := m.recv_match(type="HEARTBEAT")) is not None:
        if (msg.get_srcSystem(), msg.get_srcComponent()) == (1, 1):
            seq.append((bool(msg.base_mode & 128), msg.custom_mode, msg.system_status))
    assert _changes(seq) == [
        (True, GUIDED, ACTIVE), (True, LOITER, ACTIVE), (True, LOITER, STANDBY), (False, LOITER, STANDBY)
    ]  # fmt: skip


def test_the_mock_reports_the_same_through_take_off_loiter_descent_touchdown_and_disarm(sim_loop) -> None:
    cli = MiniClient(loop=sim_loop)
    mv = MockVehicle(
        "ardupilot", profile="ardusitl3kg", targets=[cli.address], seed=3, params={"GUID_OPTIONS": 8}
    ).start(sim_loop)
    seq: list[tuple] = []

    def beat(seconds: float) -> None:
        end = cli.now() + seconds
        while cli.now() < end:
            for hb in cli.pump(0.05):
                if hb.get_type() == "HEARTBEAT":
                    seq.append((bool(hb.base_mode & 128), hb.custom_mode, hb.system_status))

    try:
        cli.wait_for("HEARTBEAT")
        assert cli.command(176, 1.0, GUIDED).result == 0
        assert cli.command(400, 1.0).result == 0
        seq.clear()  # from the arming on
        beat(2.0)  # armed on the ground
        assert cli.command(22, 0, 0, 0, 0, 0, 0, 5.0).result == 0
        beat(8.0)
        assert cli.command(176, 1.0, LOITER).result == 0  # no pilot: LOITER descends
        beat(25.0)
    finally:
        mv.stop()
        cli.close()
    assert mv.error is None
    assert _changes(seq) == [
        (True, GUIDED, STANDBY), (True, GUIDED, ACTIVE), (True, LOITER, ACTIVE), (True, LOITER, STANDBY),
        (False, LOITER, STANDBY),
    ]  # fmt: skip


def test_extended_sys_state_only_when_asked_for_as_arducopter(sim_loop) -> None:
    """ArduCopter's stream groups carry none (GCS_MAVLink_Copter.cpp STREAM_*_msgs); a
    SET_MESSAGE_INTERVAL starts it (GCS_Common.cpp send_extended_sys_state). PX4 streams it."""
    got = {}
    for autopilot in ("ardupilot", "px4"):
        cli = MiniClient(loop=sim_loop)
        mv = MockVehicle(autopilot, targets=[cli.address], seed=1).start(sim_loop)
        try:
            cli.wait_for("HEARTBEAT")
            before = [m for m in cli.pump(3.0) if m.get_type() == "EXTENDED_SYS_STATE"]
            assert cli.command(511, 245, 200_000).result == 0  # 5 Hz
            after = [m for m in cli.pump(2.0) if m.get_type() == "EXTENDED_SYS_STATE"]
            got[autopilot] = (len(before), len(after))
        finally:
            mv.stop()
            cli.close()
    assert got["ardupilot"][0] == 0 and got["ardupilot"][1] >= 8
    assert got["px4"][0] >= 10
