"""Every shared real log (as the cuts in tests/data, see NOTICE) replays with its expected quirks."""

from __future__ import annotations

from pathlib import Path

import pytest

from eso_offboard.config import load_config
from eso_offboard.replay import modes
from eso_offboard.replay.engine import replay
from eso_offboard.replay.readers import LogError, detect_format, read_log
from eso_offboard.replay.readers.tlog import choose_source

DATA = Path(__file__).resolve().parents[1] / "data"
CFG = load_config(None)


@pytest.fixture(scope="module")
def results():
    out = {}
    for name in (
        "dronekit_flight_cut.tlog",
        "ardusub_small_cut.tlog",
        "ardusub_no_position_cut.tlog",
        "px4_events_topics.ulg",
        "copter_sitl_cut.BIN",
    ):
        out[name] = replay(read_log(DATA / name), CFG)
    return out


def test_dronekit_reboot_gaps_bad_crc_truncated_tail_and_sources(results) -> None:
    r = results["dronekit_flight_cut.tlog"]
    s = r.summary
    assert s["format"] == "tlog" and s["vehicle"] == "copter" and s["status"] == "ok"
    assert s["source"] == "1:1" and set(s["sources"]) == {"1:1", "51:68", "255:0"}
    assert s["reboots"] == [
        {"at_elapsed_s": pytest.approx(10.268, abs=0.01), "time_boot_ms": [279402, 18951]}
    ]
    assert s["integrity"]["issue_counts"] == {"bad_crc": 193, "truncated": 1}
    assert s["integrity"]["issues"][0]["detail"] == "bad CRC: msgid 142 from 255:0"
    # ~2-3 Hz position with an 18.6 s gap: the observer restarts after it
    assert s["position_samples"]["median_period_s"] == pytest.approx(0.344, abs=0.05)
    assert s["gaps"]["count"] == 1 and s["gaps"]["max_s"] == pytest.approx(18.572)
    assert s["resets"]["gap"] == 1 and r.columns["segment"][-1] == 2
    # ArduCopter 2015: thrust from the motor throttle; the cut has no PARAM_VALUE (the full log's
    # THR_MID comes earlier), so the configured hover thrust is used, and said so
    assert s["thrust"]["source"].startswith("VFR_HUD.throttle")
    assert s["thrust"]["hover_thrust_source"] == "config vehicle.hover_thrust"
    assert {"STABILIZE", "LOITER"} <= set(s["disturbance"]["by_mode"])


def test_ardusub_heartbeat_sources_three_hz_position_no_thrust(results) -> None:
    s = results["ardusub_small_cut.tlog"].summary
    assert s["vehicle"] == "sub" and s["source"] == "1:1"
    assert {"1:1", "1:100", "1:194", "255:190"} <= set(s["sources"])
    assert s["integrity"]["issue_counts"] == {"bad_crc": 4}
    assert s["position_samples"]["median_period_s"] == pytest.approx(0.334, abs=0.01)
    assert s["position_samples"]["rejected"] == {}
    c = results["ardusub_small_cut.tlog"].columns
    assert max(abs(v) for a in "ned" for v in c[f"pos_{a}_m"]) < 1.0  # within +-1 m
    assert s["thrust"]["no_thrust_in_log"] and set(s["thrust"]["input_time_s"]) == {
        "assumed level_along_attitude"
    }
    assert any("ArduPilot sub" in n for n in s["notes"])
    assert list(s["disturbance"]["by_mode"]) == ["MANUAL (disarmed)"]  # the cut ends before arming


def test_log_without_position_is_reported_not_replayed(results) -> None:
    s = results["ardusub_no_position_cut.tlog"].summary
    assert s["status"] == "no_position" and s["position_samples"]["used"] == 0
    assert "no usable position samples" in s["message"] and "ardusub_no_position_cut.tlog" in s["message"]
    assert s["integrity"]["issue_counts"]["bad_crc"] > 100
    assert any(i["detail"] == "bad CRC: msgid 132 from 1:194" for i in s["integrity"]["issues"])


def test_px4_ulog_modes_hover_estimate_and_a_physical_disturbance(results) -> None:
    r = results["px4_events_topics.ulg"]
    s = r.summary
    assert s["format"] == "ulog" and s["vehicle"] == "px4"
    assert s["position_samples"]["used"] == 215 and s["position_samples"]["rejected"] == {
        "reader_position_marked_invalid": 98
    }
    assert s["thrust"]["source"].startswith("vehicle_thrust_setpoint")
    assert s["thrust"]["hover_thrust_source"] == "log hover_thrust_estimate"
    assert s["thrust"]["hover_thrust"] == pytest.approx(0.49, abs=0.01)
    assert {"AUTO.TAKEOFF", "AUTO.LOITER", "AUTO.RTL"} <= set(s["disturbance"]["by_mode"])
    # physics: hovering in AUTO.LOITER (airborne) the thrust balances gravity, sigma^ ~ 0; on the
    # ground and disarmed the ground carries the weight, so sigma^_z ~ -g
    loiter = s["disturbance"]["by_mode"]["AUTO.LOITER"]
    assert max(abs(v) for v in loiter["mean_sigma_m_s2"]) < 0.3
    ground = s["disturbance"]["by_mode"]["AUTO.LOITER (disarmed)"]
    assert ground["mean_sigma_m_s2"][2] == pytest.approx(-9.8, abs=0.3)


def test_ardupilot_dataflash_xkf1_core0_ctun_modes(results) -> None:
    s = results["copter_sitl_cut.BIN"].summary
    assert s["format"] == "dataflash" and s["vehicle"] == "copter"
    assert s["position_samples"]["used"] == 635 and s["position_samples"]["median_period_s"] == pytest.approx(
        0.1
    )
    assert "position from XKF1 core 0 (cores in log: [0, 1])" in s["notes"]
    assert s["thrust"]["source"].startswith("CTUN.ThO") and s["thrust"]["hover_thrust"] == pytest.approx(0.35)
    assert {"GUIDED", "LAND (disarmed)"} <= set(s["disturbance"]["by_mode"])
    c = results["copter_sitl_cut.BIN"].columns
    assert max(c["pos_n_m"]) - min(c["pos_n_m"]) == pytest.approx(8.5, abs=0.5)  # README: ~8.5 x 8.8 x 7.9 m


def test_choose_source_prefers_a_real_autopilot_at_compid_1() -> None:
    hb = {(1, 1): (3, 12), (1, 100): (8, 30), (1, 194): (8, 18), (255, 190): (8, 6), (2, 1): (12, 2)}
    counts = {(1, 1): 10, (1, 100): 99, (1, 194): 99, (255, 190): 99, (2, 1): 50}
    from collections import Counter

    src, why = choose_source(hb, Counter(counts), Counter(), None)
    assert src == (2, 1) and why.startswith("autopilot heartbeat")  # most messages among autopilots
    assert choose_source(hb, Counter(counts), Counter(), 1)[0] == (1, 1)
    src, why = choose_source({}, Counter(counts), Counter({(1, 194): 3}), None)
    assert src == (1, 194) and "no autopilot heartbeat" in why


def test_mode_labels_px4_and_ardupilot() -> None:
    from eso_offboard.autopilot.px4 import custom_mode_from_nav_state
    from eso_offboard.samples import ModeSample

    def label(vehicle: str, autopilot: int, custom: int, armed: bool = True) -> str:
        return modes.describe(vehicle, ModeSample(0, autopilot, 1 | (128 if armed else 0), custom, 4))

    assert label("px4", 12, 393216) == "OFFBOARD" and label("px4", 12, 50593792) == "AUTO.LOITER"
    assert label("px4", 12, 100925440) == "AUTO.LAND" and label("px4", 12, 84148224) == "AUTO.RTL"
    assert label("px4", 12, 33816576, armed=False) == "AUTO.TAKEOFF (disarmed)"
    assert label("px4", 12, 196608) == "POSCTL"
    assert custom_mode_from_nav_state(14) == 393216  # NAVIGATION_STATE_OFFBOARD
    assert label("copter", 3, 4) == "GUIDED" and label("copter", 3, 20) == "GUIDED_NOGPS"
    assert label("sub", 3, 19) == "MANUAL" and label("copter", 3, 99) == "MODE_99"
    assert label("copter", 8, 4) == "MODE_4" and modes.describe("copter", None) == "unknown"


def test_unreadable_files_are_refused_with_the_reason(tmp_path) -> None:
    (tmp_path / "empty.tlog").write_bytes(b"")
    (tmp_path / "notes.txt").write_text("hello world")
    with pytest.raises(LogError, match="empty file"):
        detect_format(tmp_path / "empty.tlog")
    with pytest.raises(LogError, match="no MAVLink tlog, DataFlash or ULog content"):
        detect_format(tmp_path / "notes.txt")
    with pytest.raises(LogError, match="cannot open"):
        detect_format(tmp_path / "missing.tlog")


@pytest.mark.parametrize("name", ["px4_events_topics.ulg", "copter_sitl_cut.BIN"])
def test_damaged_ulog_and_dataflash_replay_or_are_refused_never_crash(tmp_path, name, capfd) -> None:
    """These formats have no CRC: the readers (pyulog, DFReader) skip what they cannot parse;
    the replay must still end in a summary or a LogError. Damaged time stamps far ahead are
    dropped and counted, not taken for a gap."""
    import random

    buf = (DATA / name).read_bytes()
    rng = random.Random(3)
    variants = [buf[: int(len(buf) * f)] for f in (0.00001, 0.01, 0.5, 0.9)]
    for _ in range(4):
        b = bytearray(buf)
        for _ in range(20):
            b[rng.randrange(len(b))] ^= 0xFF
        variants.append(bytes(b))
    statuses = []
    for k, data in enumerate(variants):
        path = tmp_path / f"{k}_{name}"
        path.write_bytes(data)
        try:
            s = replay(read_log(path), CFG).summary
        except LogError as exc:
            assert str(path) in str(exc)
            statuses.append("refused")
            continue
        statuses.append(s["status"])
        assert s["position_samples"]["span_s"] < 100.0  # no absurd time axis from a damaged stamp
    assert statuses[0] in ("no_position", "refused") and statuses[3] == "ok"
    capfd.readouterr()  # the third-party readers' own complaints on stdout/stderr
