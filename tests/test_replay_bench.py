"""The S4 benchmark module runs and reports its figures (quick).

The ratio itself is a benchmark figure (scripts/bench.py), not a timed assertion here.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

BENCH = Path(__file__).resolve().parents[1] / "scripts" / "benchmarks" / "s4_replay.py"


def test_s4_benchmark_runs_and_reports_both_passes() -> None:
    spec = importlib.util.spec_from_file_location("s4_replay", BENCH)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    figures = module.run(quick=True)  # also checks that both passes count the same messages
    assert figures["s4_ratio"] > 0, figures
    assert figures["s4_dronekit_mavutil_msgs_per_s"] > 0 and figures["s4_ardusub_replay_msgs_per_s"] > 0
