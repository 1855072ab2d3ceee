"""The mock's ArduPilot link timing on the ardusitl3kg profile against the recorded ArduCopter
SITL link (tests/data/ardusitl_timing.json, eso_circle_calm: eso-offboard's own tlog). What the
companion's sample dating sees, measured alike on both: LOCAL_POSITION_NED stamped at the send
every 10 ms (GCS_Common.cpp send_local_position: AP_HAL::millis()), its arrival above the lower
envelope of arrival minus time_boot_ms (SITL's scheduling), and its age on the clock TIMESYNC
gives (ClockSync as the runner keeps it), which ArduPilot SITL's answer puts before the samples'
(GCS_Common.cpp timesync_receive_timestamp_ns, UARTDriver.cpp receive_time_constraint_us)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from eso_offboard.clock import run_simulated
from eso_offboard.config import load_config
from eso_offboard.runner.mockflight import fly_mock
from eso_offboard.timesync import ClockSync

DATA = Path(__file__).parents[1] / "data"
RTT_TOL_MS = (0.4, 0.75, 1.2, 0.75)  # shortest, 10th, 50th, 90th percentile (the test's comment)


def signature(data: dict) -> dict[str, float]:
    """Stamps 10 ms apart (fraction), arrival above the envelope (median, 90th percentile, ms),
    age on the TIMESYNC clock (median, ms), and the fraction of samples that arrive before their
    stamp on that clock by more than its error (the loop's contradiction)."""
    pos, ex = data["position"], data["timesync"]
    gaps = [b[1] - a[1] for a, b in zip(pos, pos[1:], strict=False)]
    bins: dict[int, float] = {}
    for a, tb in pos:
        k = a // 1_000_000
        bins[k] = min(bins.get(k, float("inf")), a * 1e-3 - tb)
    above = sorted(a * 1e-3 - tb - bins[a // 1_000_000] for a, tb in pos)
    events = sorted(
        [(s, 0, i) for i, (s, _, _) in enumerate(ex)] + [(r, 1, i) for i, (_, r, _) in enumerate(ex)]
    )
    events += [(a, 2, i) for i, (a, _) in enumerate(pos)]
    events.sort()
    sync, ts1, ages, early = ClockSync(), {}, [], 0
    for t, kind, i in events:
        if kind == 0:
            ts1[i] = sync.request(t * 1e-6)
        elif kind == 1:
            sync.on_reply(ex[i][2], ts1.pop(i), t * 1e-6)
        elif sync.offset_s is not None:
            age = t * 1e-6 - (pos[i][1] * 1e-3 + sync.offset_s)
            ages.append(age * 1e3)
            early += age < -(0.5 * sync.best[0] + 0.001)
    ages.sort()

    def q(v: list[float], p: float) -> float:
        return v[int(p * (len(v) - 1))]

    return {
        "stamps_10ms": sum(g == 10 for g in gaps) / len(gaps),
        "above_p50_ms": q(above, 0.5),
        "above_p90_ms": q(above, 0.9),
        "age_p50_ms": q(ages, 0.5),
        "early": early / len(ages),
    }


@pytest.mark.flight
def test_the_mocks_arducopter_link_times_its_samples_and_timesync_as_the_recorded_sitl(
    tmp_path: Path,
) -> None:
    sys.path.insert(0, str(DATA))
    from make_ardusitl_data import link_timing
    from make_ardusitl_timing import timing

    log = signature(json.loads((DATA / "ardusitl_timing.json").read_text()))
    cfg = load_config(
        "default",
        {
            "supervisor.engage": "auto",
            "supervisor.auto_arm": True,
            "supervisor.duration_s": 30.0,  # ~45 TIMESYNC exchanges, as the log's circle
            "trajectory.kind": "hover",
            "vehicle.mass_kg": 3.0,
            "vehicle.hover_thrust": 0.39,
        },
    )
    r = run_simulated(
        fly_mock(
            cfg, autopilot="ardupilot", profile="ardusitl3kg", disturbance="none", seed=1, record_dir=tmp_path
        )
    )
    assert r.exit_code == 0
    tlog = next(tmp_path.rglob("flight.tlog"))
    mock = signature(timing(tlog))
    # the log (its first 12 s): 0.99, 3.0 / 5.3 ms, -2.0 ms, 0.62 (the mock's hover: 1.00, 2.2 /
    # 5.3, -2.5, 0.66; with the profile before the io runs 1.00, 2.9 / 5.4, -2.1, 0.66); the mock
    # before it stamped at the send: 0.93, 0.0 / 1.0 ms, -1.9 ms, 0.94 (a 30 s circle)
    assert log["stamps_10ms"] > 0.95 and mock["stamps_10ms"] > 0.95, (log, mock)
    assert mock["above_p50_ms"] == pytest.approx(log["above_p50_ms"], abs=1.0), (log, mock)
    assert mock["above_p90_ms"] == pytest.approx(log["above_p90_ms"], abs=1.5), (log, mock)
    assert mock["age_p50_ms"] == pytest.approx(log["age_p50_ms"], abs=1.0), (log, mock)
    assert mock["early"] == pytest.approx(log["early"], abs=0.15), (log, mock)
    # SITL's io runs (vehicle.py IoRuns), over the whole flight as make_ardusitl_data.py
    # link_timing measured the log: round trips shortest / 10th / 50th / 90th percentile 0.66 /
    # 1.07 / 4.16 / 5.79 ms (the mock's hover 0.56 / 1.61 / 3.68 / 6.23); arrival gaps 5.9 / 11.5
    # / 12.5 ms (6.0 / 11.5 / 12.5); bursts 6.04 +- 0.52 ms apart (6.19 +- 0.51). The profile
    # before (every frame at once, 0-6 ms of iid jitter on LOCAL_POSITION_NED only): round trips
    # all 0 ms, gaps 6.7 / 10.0 / 13.3 ms, bursts 5.76 +- 0.83 ms
    # tolerances: twice the sampling error of each of two ~40-exchange percentiles (round trips
    # spread over ~5.5 ms: 0.25 ms at the 10th / 90th, 0.41 ms at the median; the shortest by
    # about their spacing)
    rec = json.loads((DATA / "ardusitl_logs.json").read_text())["eso_circle_calm"]["link_timing"]
    got = link_timing(tlog)
    for got_ms, log_ms, tol_ms in zip(
        got["rtt_ms_min_p10_p50_p90"], rec["rtt_ms_min_p10_p50_p90"], RTT_TOL_MS, strict=True
    ):
        assert got_ms == pytest.approx(log_ms, abs=tol_ms), (got, rec)
    for got_ms, log_ms in zip(
        got["arrival_gap_ms_p10_p50_p90"], rec["arrival_gap_ms_p10_p50_p90"], strict=True
    ):
        assert got_ms == pytest.approx(log_ms, abs=1.0), (got, rec)
    assert got["burst_interval_ms_mean_std"][0] == pytest.approx(
        rec["burst_interval_ms_mean_std"][0], abs=0.3
    ), (got, rec)
    assert got["burst_interval_ms_mean_std"][1] == pytest.approx(
        rec["burst_interval_ms_mean_std"][1], rel=0.3
    ), (got, rec)
