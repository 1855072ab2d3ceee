"""scripts/bench.py drives the S1 benchmark and prints exactly one JSON object with --json."""

import json
import math
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_bench_s1_json_quick():
    proc = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "bench.py"), "--json", "--quick", "--only", "s1"],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stderr
    figures = json.loads(proc.stdout)  # exactly one object: json.loads fails on trailing output
    for key in ("tick_us_median", "tick_us_p99", "pymavlink_io_us_median", "tick_vs_io_ratio"):
        assert math.isfinite(figures[key]) and figures[key] > 0
    ratio = figures["tick_us_median"] / figures["pymavlink_io_us_median"]
    assert abs(figures["tick_vs_io_ratio"] - ratio) < 2e-3


def test_bench_rejects_unknown_id():
    proc = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "bench.py"), "--only", "s9"], capture_output=True, text=True
    )
    assert proc.returncode == 2 and "unknown benchmark id" in proc.stderr
