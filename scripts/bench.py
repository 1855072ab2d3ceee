#!/usr/bin/env python3
"""Benchmarks of docs/quality.md S1-S4 and S6, and the issue matrices.

Each benchmark is a module in ``scripts/benchmarks/`` exposing ``run(quick: bool) -> dict[str,
float]``; add yours to ``BENCHMARKS``. Prints the figures readably, or with ``--json`` exactly one
JSON object merging all of them.

    .venv/bin/python scripts/bench.py            # all
    .venv/bin/python scripts/bench.py --only s1  # a selection (comma-separated ids)
    .venv/bin/python scripts/bench.py --json --quick
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

# id -> (module file in scripts/benchmarks, what it measures)
BENCHMARKS: dict[str, tuple[str, str]] = {
    "s1": ("s1_tick.py", "S1: one control tick vs pymavlink decode+encode"),
    "s2": ("s2_latency.py", "S2: LOCAL_POSITION_NED in -> SET_ATTITUDE_TARGET out, against the mock"),
    "s3": ("s3_loop.py", "S3: the 250 Hz loop against the mock: jitter, gaps, CPU"),
    "s4": ("s4_replay.py", "S4: tlog replay vs a bare pymavlink.mavutil pass"),
    "s6": ("simtime.py", "S6: one 20 s flight in simulated time on one core; repeatable; vs the wall clock"),
    "replay_mem": ("replay_memory.py", "Replay peak RSS for a 44 MB tlog and .bin (subprocess, ru_maxrss)"),
    "replay_scale": ("replay_scale.py", "Replay logs/s over a 200-log archive: --jobs 1, process pool, Dask"),
    "robustness": ("robustness.py", "Q4: vehicle x scenario x trajectory x variant x mismatch, mock"),
    "pointmass": ("pointmass.py", "Offline point mass with motor lag and sample delay (no mock)"),
    "noise_floor": ("noise_floor.py", "Hover noise floor per observer and noise source (no mock)"),
}


def _load(file: str):
    path = HERE / "benchmarks" / file
    spec = importlib.util.spec_from_file_location(f"benchmarks.{path.stem}", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", action="store_true", help="print one JSON object with every figure")
    ap.add_argument("--quick", action="store_true", help="fewer samples (for smoke tests)")
    ap.add_argument("--only", default="", help=f"comma-separated ids out of {', '.join(BENCHMARKS)}")
    args = ap.parse_args(argv)
    ids = [s.strip().lower() for s in args.only.split(",") if s.strip()] or list(BENCHMARKS)
    unknown = [i for i in ids if i not in BENCHMARKS]
    if unknown:
        ap.error(f"unknown benchmark id(s): {', '.join(unknown)} (known: {', '.join(BENCHMARKS)})")
    merged: dict[str, float] = {}
    for bid in ids:
        file, title = BENCHMARKS[bid]
        figures = _load(file).run(args.quick)
        merged.update(figures)
        if not args.json:
            print(title)
            for key, value in figures.items():
                print(f"  {key:32s} {value}")
    if args.json:
        print(json.dumps(merged))
    return 0


if __name__ == "__main__":
    sys.exit(main())
