"""QUALITY.md S4 through its benchmark module (quick): replay throughput vs a bare mavutil pass."""

from __future__ import annotations

import importlib.util
from pathlib import Path

BENCH = Path(__file__).resolve().parents[1] / "scripts" / "benchmarks" / "s4_replay.py"


def test_s4_replay_is_at_least_0_7x_a_bare_mavutil_pass() -> None:
    spec = importlib.util.spec_from_file_location("s4_replay", BENCH)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    figures = module.run(quick=True)  # also checks that both passes count the same messages
    assert figures["s4_ratio"] >= 0.7, figures
    assert figures["s4_dronekit_mavutil_msgs_per_s"] > 0 and figures["s4_ardusub_replay_msgs_per_s"] > 0
