"""The replay benchmark modules run and report their figures (small inputs).

The figures themselves are benchmark output (scripts/bench.py), not timed assertions here.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[2] / "scripts" / "benchmarks"


def _load(name: str):
    sys.path.insert(0, str(BENCH))  # the benchmarks import their helper synth_logs
    spec = importlib.util.spec_from_file_location(name, BENCH / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_replay_memory_benchmark_measures_each_format_in_a_subprocess() -> None:
    figures = _load("replay_memory").run(quick=True, size_mb=2)
    for kind in ("tlog", "bin", "ulg"):
        assert figures[f"{kind}_2mb_exit"] == 0 and figures[f"{kind}_2mb_file_mb"] >= 2.0
        assert figures[f"{kind}_2mb_rss_mb"] >= figures["help_rss_mb"] > 0  # 2 MB may not show


def test_replay_scale_benchmark_runs_every_executor_and_checks_their_bytes() -> None:
    pytest.importorskip("distributed")
    figures = _load("replay_scale").run(quick=True, n=6)  # raises if an executor's bytes differ
    assert figures["scale_logs"] == 6 and figures["jobs1_logs_per_s"] > 0
    assert figures["pool2_speedup"] > 0 and figures["dask2_speedup"] > 0


def test_s4_benchmark_runs_and_reports_both_passes() -> None:
    figures = _load("s4_replay").run(quick=True)  # also checks that both passes count the same messages
    assert figures["s4_ratio"] > 0, figures
    assert figures["s4_dronekit_mavutil_msgs_per_s"] > 0 and figures["s4_ardusub_replay_msgs_per_s"] > 0
