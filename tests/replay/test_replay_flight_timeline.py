"""The replay's summary states what the flight did: its modes, take-off, touchdown, disarm and
the armed time on the ground and in the air (``summary.json`` ``flight``, and one printed line).

The real logs are cuts of ArduCopter SITL's LOITER hand-back (tests/data/NOTICE): eso-offboard
handed back to LOITER at 10 m with no pilot, LOITER followed the absent throttle stick down,
landed and ArduCopter disarmed itself (DISARM_DELAY 10 s)."""

from __future__ import annotations

import json
import struct
import subprocess
import sys
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from eso_offboard.config import load_config
from eso_offboard.replay.engine import replay
from eso_offboard.replay.readers import read_log
from eso_offboard.replay.timeline import FlightTimeline
from eso_offboard.samples import ModeSample

DATA = Path(__file__).resolve().parents[1] / "data"
GUIDED, LOITER = 4, 5
STANDBY, ACTIVE, CRITICAL = 3, 4, 5


@pytest.fixture(scope="module")
def replayed(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, str]:
    out = tmp_path_factory.mktemp("timeline")
    logs = [str(DATA / "loiter_handback_cut.BIN"), str(DATA / "loiter_handback_cut.tlog")]
    r = subprocess.run(
        [sys.executable, "-m", "eso_offboard.cli", "replay", *logs, "--out", str(out)],
        capture_output=True, text=True, timeout=120, check=True,
    )  # fmt: skip
    summary = json.loads((out / "summary.json").read_text())
    return {Path(s["file"]).suffix: s["flight"] for s in summary["logs"]}, r.stdout


@pytest.mark.parametrize("suffix", [".BIN", ".tlog"])
def test_the_loiter_hand_back_is_told_as_a_descent_to_touchdown_then_the_disarm(replayed, suffix) -> None:
    f = replayed[0][suffix]
    modes = [m["mode"] for m in f["modes"]]
    assert modes == ["GUIDED", "LOITER"]
    loiter = f["modes"][1]
    assert loiter["alt_start_m"] > 9.0 and abs(loiter["alt_end_m"]) < 0.3  # from 10 m to the ground
    events = {e["event"]: e["at_s"] for e in f["events"]}
    assert loiter["from_s"] < events["touched down"] < events["disarmed"]
    # ArduCopter disarms a landed, idle vehicle after DISARM_DELAY (10 s)
    assert events["disarmed"] - events["touched down"] == pytest.approx(10.0, abs=0.8)
    parts = f["armed_on_ground_s"] + f["armed_airborne_s"] + f["armed_unknown_s"]
    assert parts == pytest.approx(f["armed_s"])
    assert f["armed_unknown_s"] == 0.0
    assert f["armed_on_ground_s"] > 9.5  # the wait for the disarm is on the ground
    assert f["landed_source"] in ("HEARTBEAT system_status", "EV LAND_COMPLETE / NOT_LANDED")


def test_the_bin_has_the_take_off_and_both_records_agree_on_the_descent(replayed) -> None:
    b, t = replayed[0][".BIN"], replayed[0][".tlog"]
    eb, et = ({e["event"]: e["at_s"] for e in f["events"]} for f in (b, t))
    assert eb["armed"] < eb["took off"] < b["modes"][1]["from_s"]  # the cut tlog starts in the air
    # the same flight on two clocks: LOITER to touchdown agrees
    descent_b = eb["touched down"] - b["modes"][1]["from_s"]
    descent_t = et["touched down"] - t["modes"][1]["from_s"]
    assert descent_b == pytest.approx(descent_t, abs=1.0)


def test_the_command_prints_one_line_per_log(replayed) -> None:
    stdout = replayed[1]
    line = next(ln for ln in stdout.splitlines() if ln.startswith("loiter_handback_cut.BIN: "))
    assert "LOITER" in line and "touched down at" in line and "on the ground" in line


def _mode(custom: int, armed: bool, status: int, autopilot: int = 3) -> ModeSample:
    return ModeSample(0, autopilot, 1 | (128 if armed else 0), custom, status)


def test_a_failsafe_span_is_not_guessed_and_a_disarmed_report_is_no_event() -> None:
    t = FlightTimeline("copter", "tlog")
    t.mode(0.0, _mode(GUIDED, False, STANDBY), "GUIDED (disarmed)")
    t.mode(1.0, _mode(GUIDED, False, ACTIVE), "GUIDED (disarmed)")  # carried: not a flight
    t.mode(2.0, _mode(GUIDED, False, STANDBY), "GUIDED (disarmed)")
    t.mode(3.0, _mode(GUIDED, True, STANDBY), "GUIDED")
    t.mode(5.0, _mode(GUIDED, True, ACTIVE), "GUIDED")
    t.mode(9.0, _mode(GUIDED, True, CRITICAL), "GUIDED")  # a failsafe: landed unknown
    t.mode(15.0, _mode(LOITER, True, STANDBY), "LOITER")
    t.mode(16.0, _mode(LOITER, False, STANDBY), "LOITER (disarmed)")
    f = t.summary(20.0)
    assert [(e["at_s"], e["event"]) for e in f["events"]] == [
        (3.0, "armed"), (5.0, "took off"), (15.0, "on the ground"), (16.0, "disarmed")
    ]  # fmt: skip
    assert (f["armed_s"], f["armed_on_ground_s"], f["armed_airborne_s"], f["armed_unknown_s"]) == (
        13.0, 3.0, 4.0, 6.0
    )  # fmt: skip
    assert [m["mode"] for m in f["modes"]] == ["GUIDED", "LOITER"]


def test_an_event_stream_tells_the_state_before_its_first_event() -> None:
    """DataFlash: nothing until NOT_LANDED, which says it was on the ground until then."""
    t = FlightTimeline("copter", "dataflash")
    t.mode(0.0, _mode(GUIDED, True, 0), "GUIDED")
    t.mode(4.0, _mode(GUIDED, True, ACTIVE), "GUIDED")
    f = t.summary(10.0)
    assert (f["armed_on_ground_s"], f["armed_airborne_s"], f["armed_unknown_s"]) == (4.0, 6.0, 0.0)
    assert [e["event"] for e in f["events"]] == ["armed", "took off"]
    assert f["landed_source"] == "EV LAND_COMPLETE / NOT_LANDED"


def test_a_failsafe_at_the_start_leaves_the_time_before_the_first_report_unknown() -> None:
    t = FlightTimeline("copter", "tlog")
    t.mode(0.0, _mode(GUIDED, True, CRITICAL), "GUIDED")
    t.mode(4.0, _mode(GUIDED, True, ACTIVE), "GUIDED")
    f = t.summary(10.0)
    assert (f["armed_on_ground_s"], f["armed_airborne_s"], f["armed_unknown_s"]) == (0.0, 6.0, 4.0)
    assert [e["event"] for e in f["events"]] == ["armed"]


def test_px4s_landed_flag_gives_the_split_and_its_heartbeat_is_not_read_for_it() -> None:
    """ULog vehicle_land_detected (or EXTENDED_SYS_STATE in a tlog) as LandedSamples."""
    t = FlightTimeline("px4", "ulog")
    t.landed(0.0, True)
    t.mode(1.0, _mode(3, True, ACTIVE, 12), "AUTO.TAKEOFF")
    t.landed(3.0, False)
    t.mode(9.0, _mode(3, True, STANDBY, 12), "AUTO.LAND")  # PX4: STANDBY says nothing of landing
    t.landed(12.0, True)
    t.mode(14.0, _mode(3, False, STANDBY, 12), "AUTO.LAND (disarmed)")
    f = t.summary(15.0)
    assert [(e["at_s"], e["event"]) for e in f["events"]] == [
        (1.0, "armed"), (3.0, "took off"), (12.0, "touched down"), (14.0, "disarmed")
    ]  # fmt: skip
    assert (f["armed_s"], f["armed_on_ground_s"], f["armed_airborne_s"]) == (13.0, 4.0, 9.0)
    assert f["landed_source"] == "vehicle_land_detected"


@pytest.mark.parametrize(("autopilot", "vehicle"), [(12, "px4"), (3, "sub")])
def test_a_status_that_does_not_mean_landed_is_not_read_as_it(autopilot: int, vehicle: str) -> None:
    """PX4's system_status says armed; ArduSub's is not Copter's land_complete."""
    t = FlightTimeline(vehicle, "tlog")
    t.mode(0.0, _mode(GUIDED, True, STANDBY, autopilot), "X")
    t.mode(5.0, _mode(GUIDED, True, ACTIVE, autopilot), "X")
    f = t.summary(8.0)
    assert f["armed_on_ground_s"] is None and f["armed_unknown_s"] == 8.0 and f["landed_source"] is None
    assert "does not say when it was on the ground" in f["text"]


def test_a_px4_ulog_gives_the_split_from_vehicle_land_detected() -> None:
    """Real PX4 SITL (tests/data/px4_events_topics.ulg): take-off, loiter, RTL, land."""
    f = replay(read_log(DATA / "px4_events_topics.ulg"), load_config("default")).summary["flight"]
    ev = {e["event"]: e["at_s"] for e in f["events"]}
    rtl = next(m for m in f["modes"] if m["mode"] == "AUTO.RTL")
    assert ev["armed"] < ev["took off"] < rtl["from_s"] < ev["touched down"] < ev["disarmed"]
    assert f["armed_unknown_s"] == 0.0 and f["armed_airborne_s"] > 8.0
    assert f["landed_source"] == "vehicle_land_detected"


def test_a_px4_tlog_gives_the_split_from_extended_sys_state(tmp_path: Path) -> None:
    """EXTENDED_SYS_STATE.landed_state (ON_GROUND, TAKEOFF, IN_AIR, LANDING), on change."""
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    path = tmp_path / "px4.tlog"
    with path.open("wb") as out:
        for k in range(200):  # 10 s at 20 Hz: armed at 1 s, TAKEOFF 2-3 s, IN_AIR to 7 s, LANDING to 8 s
            t_ms = k * 50
            stamp = struct.pack(">Q", 1_700_000_000_000_000 + t_ms * 1000)
            armed = 128 if 1000 <= t_ms < 9000 else 0
            z = -2.0 if 3000 <= t_ms < 7000 else 0.0  # (a HEARTBEAT takes the last time_boot_ms)
            out.write(stamp + mavlink.MAVLink_local_position_ned_message(t_ms, 0, 0, z, 0, 0, 0).pack(mav))
            if k % 4 == 0:  # PX4 (12) quad, AUTO.LOITER
                hb = mavlink.MAVLink_heartbeat_message(2, 12, armed | 1, 4 << 16, 4, 3)
                out.write(stamp + hb.pack(mav))
            state = 1 if t_ms < 2000 or t_ms >= 8000 else 3 if t_ms < 3000 else 2 if t_ms < 7000 else 4
            out.write(stamp + mavlink.MAVLink_extended_sys_state_message(0, state).pack(mav))
    f = replay(read_log(path), load_config("default")).summary["flight"]
    assert [(e["at_s"], e["event"]) for e in f["events"]] == [
        (1.0, "armed"), (2.0, "took off"), (8.0, "touched down"), (9.0, "disarmed")
    ]  # fmt: skip
    assert (f["armed_on_ground_s"], f["armed_airborne_s"]) == (2.0, 6.0)
    assert f["landed_source"] == "EXTENDED_SYS_STATE landed_state"
