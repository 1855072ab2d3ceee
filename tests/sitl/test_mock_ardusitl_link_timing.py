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
    from make_ardusitl_timing import timing

    log = signature(json.loads((DATA / "ardusitl_timing.json").read_text()))
    cfg = load_config(
        "default",
        {
            "supervisor.engage": "auto",
            "supervisor.auto_arm": True,
            "supervisor.duration_s": 4.0,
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
    mock = signature(timing(next(tmp_path.rglob("flight.tlog"))))
    # the log (its first 12 s): 0.99, 3.0 / 5.3 ms, -2.0 ms, 0.62 (the mock: 1.00, 2.9 / 5.4, -2.2,
    # 0.68 on the first 12 s of a 30 s circle); the mock before it stamped at the
    # send: 0.93, 0.0 / 1.0 ms, -1.9 ms, 0.94 (a 30 s circle)
    assert log["stamps_10ms"] > 0.95 and mock["stamps_10ms"] > 0.95, (log, mock)
    assert mock["above_p50_ms"] == pytest.approx(log["above_p50_ms"], abs=1.0), (log, mock)
    assert mock["above_p90_ms"] == pytest.approx(log["above_p90_ms"], abs=1.5), (log, mock)
    assert mock["age_p50_ms"] == pytest.approx(log["age_p50_ms"], abs=1.0), (log, mock)
    assert mock["early"] == pytest.approx(log["early"], abs=0.15), (log, mock)
