"""The replay's summary states what the flight did: its modes, take-off, touchdown, disarm and
the armed time on the ground and in the air (``summary.json`` ``flight``, and one printed line).

The real logs are cuts of ArduCopter SITL's LOITER hand-back (tests/data/NOTICE): eso-offboard
handed back to LOITER at 10 m with no pilot, LOITER followed the absent throttle stick down,
landed and ArduCopter disarmed itself (DISARM_DELAY 10 s)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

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
    t = FlightTimeline()
    t.mode(0.0, _mode(GUIDED, False, STANDBY), "GUIDED (disarmed)", "copter")
    t.mode(1.0, _mode(GUIDED, False, ACTIVE), "GUIDED (disarmed)", "copter")  # carried: not a flight
    t.mode(2.0, _mode(GUIDED, False, STANDBY), "GUIDED (disarmed)", "copter")
    t.mode(3.0, _mode(GUIDED, True, STANDBY), "GUIDED", "copter")
    t.mode(5.0, _mode(GUIDED, True, ACTIVE), "GUIDED", "copter")
    t.mode(9.0, _mode(GUIDED, True, CRITICAL), "GUIDED", "copter")  # a failsafe: landed unknown
    t.mode(15.0, _mode(LOITER, True, STANDBY), "LOITER", "copter")
    t.mode(16.0, _mode(LOITER, False, STANDBY), "LOITER (disarmed)", "copter")
    f = t.summary(20.0, "HEARTBEAT system_status")
    assert [(e["at_s"], e["event"]) for e in f["events"]] == [
        (3.0, "armed"), (5.0, "took off"), (15.0, "on the ground"), (16.0, "disarmed")
    ]  # fmt: skip
    assert (f["armed_s"], f["armed_on_ground_s"], f["armed_airborne_s"], f["armed_unknown_s"]) == (
        13.0, 3.0, 4.0, 6.0
    )  # fmt: skip
    assert [m["mode"] for m in f["modes"]] == ["GUIDED", "LOITER"]


def test_an_event_stream_tells_the_state_before_its_first_event() -> None:
    """DataFlash: nothing until NOT_LANDED, which says it was on the ground until then."""
    t = FlightTimeline()
    t.mode(0.0, _mode(GUIDED, True, 0), "GUIDED", "copter")
    t.mode(4.0, _mode(GUIDED, True, ACTIVE), "GUIDED", "copter")
    f = t.summary(10.0, "EV LAND_COMPLETE / NOT_LANDED")
    assert (f["armed_on_ground_s"], f["armed_airborne_s"], f["armed_unknown_s"]) == (4.0, 6.0, 0.0)
    assert [e["event"] for e in f["events"]] == ["armed", "took off"]


@pytest.mark.parametrize(("autopilot", "vehicle"), [(12, "px4"), (3, "sub")])
def test_a_status_that_does_not_mean_landed_is_not_read_as_it(autopilot: int, vehicle: str) -> None:
    """PX4's system_status says armed; ArduSub's is not Copter's land_complete."""
    t = FlightTimeline()
    t.mode(0.0, _mode(GUIDED, True, STANDBY, autopilot), "X", vehicle)
    t.mode(5.0, _mode(GUIDED, True, ACTIVE, autopilot), "X", vehicle)
    f = t.summary(8.0, "HEARTBEAT system_status")
    assert f["armed_on_ground_s"] is None and f["armed_unknown_s"] == 8.0 and f["landed_source"] is None
    assert "does not say when it was on the ground" in f["text"]
