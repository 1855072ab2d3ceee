"""Replay engine on synthetic tlogs with a known disturbance: estimate, quirks, assumptions."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from test_replay_synth import ARDUPILOT, Pos, mutate_positions, simulate, write_flight

from eso_offboard.config import load_config
from eso_offboard.replay.engine import replay
from eso_offboard.replay.readers.tlog import read_tlog

SIGMA = (1.0, -0.6, 0.4)


@pytest.fixture(scope="module")
def flight():
    return simulate(duration_s=12.0, sigma=SIGMA)


def _run(tmp_path: Path, data: bytes, **overrides):
    path = tmp_path / "f.tlog"
    path.write_bytes(data)
    return replay(read_tlog(path), load_config(None, overrides or None))


def test_sigma_estimate_matches_the_known_disturbance_with_logged_thrust(tmp_path, flight) -> None:
    r = _run(tmp_path, write_flight(flight))
    s = r.summary
    assert s["status"] == "ok" and s["thrust"]["source"] == "ATTITUDE_TARGET.thrust"
    assert s["thrust"]["input_time_s"] == {"thrust": pytest.approx(12.0)}
    mean = s["disturbance"]["all"]["mean_sigma_m_s2"]
    assert mean == pytest.approx(SIGMA, abs=0.01)
    assert max(s["disturbance"]["all"]["std_sigma_m_s2"]) < 0.01
    assert s["disturbance"]["all"]["mean_force_N"] == pytest.approx([2 * x for x in SIGMA], abs=0.02)
    assert list(s["disturbance"]["by_mode"]) == ["OFFBOARD"]
    # the CSV's force column is M sigma^ and the time column is the vehicle clock
    c = r.columns
    assert c["force_dist_n_N"][-1] == pytest.approx(2.0 * c["sigma_n_m_s2"][-1])
    assert c["time_boot_ms"][0] == 10_000 and c["mode"][0] == "OFFBOARD"


def test_without_thrust_the_assumption_is_stated_and_used(tmp_path, flight) -> None:
    data = write_flight(flight, with_thrust=False)
    level = _run(tmp_path, data).summary
    assert level["thrust"]["no_thrust_in_log"] is True
    assert level["thrust"]["input_time_s"] == {"assumed level_along_attitude": pytest.approx(12.0)}
    assert any("no thrust in this log" in n for n in level["notes"])
    # level flight thrust along the measured attitude: the horizontal part of sigma survives,
    # the vertical balance is assumed (so sigma_z reads ~0)
    mean = level["disturbance"]["all"]["mean_sigma_m_s2"]
    assert mean[0] == pytest.approx(SIGMA[0], abs=0.1) and mean[1] == pytest.approx(SIGMA[1], abs=0.1)
    assert abs(mean[2]) < 0.05
    # minus_z ignores the attitude: sigma^ is then the whole acceleration minus g, mean ~0 here
    minus_z = _run(tmp_path, data, **{"replay.thrust_assumption": "minus_z"}).summary
    assert minus_z["thrust"]["input_time_s"] == {"assumed minus_z": pytest.approx(12.0)}
    assert max(abs(v) for v in minus_z["disturbance"]["all"]["mean_sigma_m_s2"][:2]) < 0.1


def test_no_attitude_and_no_thrust_falls_back_to_minus_z_and_says_so(tmp_path, flight) -> None:
    s = _run(tmp_path, write_flight(flight, with_thrust=False, with_attitude=False)).summary
    assert s["thrust"]["input_time_s"] == {"assumed minus_z (no attitude)": pytest.approx(12.0)}


def test_duplicates_out_of_order_nan_and_jumps_are_rejected_by_reason(tmp_path, flight) -> None:
    def damage(ps: list[Pos]) -> list[Pos]:
        out = []
        for i, p in enumerate(ps):
            out.append(p)
            if i == 100:
                out.append(p)  # duplicate
            if i == 200:
                out.append(ps[150])  # 1 s old: out of order (less than the reboot threshold)
            if i == 300:
                out.append(Pos(p.t_ms + 1, (math.nan, 0.0, 0.0), p.vel))
            if i == 400:
                out.append(Pos(p.t_ms + 1, (p.pos[0] + 30.0, p.pos[1], p.pos[2]), p.vel))  # jump
        return out

    s = _run(tmp_path, write_flight(mutate_positions(flight, damage))).summary
    assert s["position_samples"]["rejected"] == {
        "duplicate": 1,
        "jump": 1,
        "non_finite": 1,
        "out_of_order": 1,
    }
    assert s["position_samples"]["used"] == len(flight.positions)
    assert s["resets"]["first"] == 1 and s["resets"]["gap"] == 0 and s["resets"]["observer_error"] == 0
    # the bad samples never reached the observer: the estimate is as good as without them
    assert s["disturbance"]["all"]["mean_sigma_m_s2"] == pytest.approx(SIGMA, abs=0.01)


def test_gap_resets_the_observer_configurably(tmp_path, flight) -> None:
    damaged = mutate_positions(flight, lambda ps: ps[:200] + ps[275:])  # 1.5 s without position
    data = write_flight(damaged)
    s = _run(tmp_path, data).summary
    assert s["gaps"]["count"] == 1 and s["gaps"]["max_s"] == pytest.approx(1.52, abs=0.001)
    assert s["resets"]["gap"] == 1
    r = _run(tmp_path, data, **{"gate.gap_reset_s": 2.0})
    assert r.summary["gaps"]["count"] == 0 and r.summary["resets"]["gap"] == 0
    assert r.columns["segment"][-1] == 1


def test_reboot_restarts_the_observer_and_is_reported(tmp_path) -> None:
    before = simulate(duration_s=6.0, sigma=SIGMA, t0_ms=500_000)
    after = simulate(duration_s=6.0, sigma=SIGMA, t0_ms=3_000)
    data = write_flight(before) + write_flight(after, host_t0_us=1_700_000_000_000_000 + 10_000_000)
    r = _run(tmp_path, data)
    s = r.summary
    assert s["reboots"] == [{"at_elapsed_s": 6.0, "time_boot_ms": [506_000, 3_000]}]
    assert s["resets"] == {"first": 1, "gap": 0, "reboot": 1, "observer_error": 0}
    assert r.columns["boot"][-1] == 1 and r.columns["event"].count("reboot") == 1
    # elapsed time continues across the reboot (the time the vehicle was down counts as zero)
    e, boot = r.columns["elapsed_s"], r.columns["boot"]
    assert all(b > a or (b == a and k2 > k1) for a, b, k1, k2 in zip(e, e[1:], boot, boot[1:], strict=False))
    assert s["disturbance"]["all"]["mean_sigma_m_s2"] == pytest.approx(SIGMA, abs=0.02)


def test_autopilot_source_is_chosen_among_several_heartbeats_and_sysid_overrides(tmp_path, flight) -> None:
    data = write_flight(flight, other_sources=True)
    auto = _run(tmp_path, data).summary
    assert auto["source"] == "1:1" and auto["source_reason"].startswith("autopilot heartbeat")
    assert set(auto["sources"]) == {"1:1", "1:100", "1:194", "255:190"}
    assert auto["disturbance"]["all"]["mean_sigma_m_s2"] == pytest.approx(SIGMA, abs=0.01)
    path = tmp_path / "s.tlog"
    path.write_bytes(data)
    gcs = replay(read_tlog(path, sysid=255), load_config(None)).summary
    assert gcs["status"] == "no_position" and "no usable position" in gcs["message"]


def test_ardupilot_attitude_target_is_not_thrust_without_guid_options_bit_3(tmp_path, flight) -> None:
    s = _run(tmp_path, write_flight(flight, autopilot=ARDUPILOT, custom_mode=4)).summary
    assert s["thrust"]["no_thrust_in_log"] is True
    assert any("GUID_OPTIONS" in n for n in s["notes"])
    assert list(s["disturbance"]["by_mode"]) == ["GUIDED"]


def test_mavlink1_frames_replay_the_same(tmp_path, flight) -> None:
    v2 = _run(tmp_path, write_flight(flight)).summary["disturbance"]
    v1 = _run(tmp_path, write_flight(flight, mavlink1=True)).summary["disturbance"]
    assert v1 == v2


def test_reference_adds_the_open_loop_command(tmp_path, flight) -> None:
    r = _run(tmp_path, write_flight(flight), **{"replay.reference": True, "trajectory.kind": "hover"})
    c = r.columns
    assert {"ref_pos_n_m", "cmd_force_d_N", "cmd_thrust", "cmd_tilt_deg"} <= set(c)
    # hover anchored where the replay started: the reference is the first accepted position
    assert (c["ref_pos_n_m"][-1], c["ref_pos_d_m"][-1]) == (c["pos_n_m"][0], c["pos_d_m"][0])
    assert all(math.isfinite(v) for v in c["cmd_force_d_N"]) and all(0.0 <= v <= 1.0 for v in c["cmd_thrust"])
    assert max(c["cmd_tilt_deg"]) <= 35.0 + 1e-9


def test_hover_thrust_comes_from_the_log_when_it_has_one() -> None:
    from eso_offboard.replay.engine import hover_thrust_for
    from eso_offboard.replay.readers.base import LogInfo

    cfg = load_config(None, {"vehicle.hover_thrust": 0.45})
    info = LogInfo(path="x", format="tlog")
    assert hover_thrust_for(info, cfg) == (0.45, "config vehicle.hover_thrust")
    info.params = {"THR_MID": 400.0}
    assert hover_thrust_for(info, cfg) == (0.4, "log THR_MID / 1000")
    info.params = {"THR_MID": 400.0, "MOT_THST_HOVER": 0.33}
    assert hover_thrust_for(info, cfg) == (0.33, "log MOT_THST_HOVER")
    info.params = {"MPC_THR_HOVER": 0.6, "hover_thrust_estimate": 0.52}
    assert hover_thrust_for(info, cfg) == (0.52, "log hover_thrust_estimate")
    off = load_config(None, {"vehicle.hover_thrust": 0.45, "replay.hover_thrust_from_log": False})
    assert hover_thrust_for(info, off) == (0.45, "config vehicle.hover_thrust")


def test_statistics_separate_armed_samples(tmp_path, flight) -> None:
    disarmed_mode = 1 | 16 | 8 | 4  # OFFBOARD but not armed
    s = _run(tmp_path, write_flight(flight, base_mode=disarmed_mode)).summary
    assert s["disturbance"]["armed"] is None and list(s["disturbance"]["by_mode"]) == ["OFFBOARD (disarmed)"]
    s = _run(tmp_path, write_flight(flight)).summary
    assert s["disturbance"]["armed"] == s["disturbance"]["all"]


def test_single_sample_time_spikes_are_damage_not_gaps_or_reboots() -> None:
    from eso_offboard.replay.engine import time_outliers
    from eso_offboard.samples import AttitudeSample, PositionSample

    def pos(t: int) -> PositionSample:
        return PositionSample(t, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

    # 900 s ahead between neighbours 0.2 s apart: a damaged stamp; 1.4 s back (index 5) is within
    # the 2 s threshold: left to the gate (out of order), not a spike
    times = [1000, 1100, 900_000, 1300, 1400, 5, 1600, 1700]
    other_stream = [AttitudeSample(1150, (1.0, 0.0, 0.0, 0.0))]  # streams are judged separately
    assert time_outliers([pos(t) for t in times] + other_stream, 2000) == {2}
    times[5] = -500_000  # now far back between agreeing neighbours: a spike too
    assert time_outliers([pos(t) for t in times], 2000) == {2, 5}
    # a reboot continues from the new time: not a spike
    assert time_outliers([pos(t) for t in (500_000, 500_100, 3_000, 3_100, 3_200)], 2000) == set()
