#!/usr/bin/env python3
"""The measured comparisons behind the bundled default config (docs/runner.md, "Beyond the ideal
plant"): each variant flies the paper helix against the mock (PX4, realistic profile, paper
disturbance) over UDP and is scored with the mock's true state; RMS over the second half.

    .venv/bin/python scripts/benchmarks/runner_choices.py            # 16 s helix per flight
    .venv/bin/python scripts/benchmarks/runner_choices.py --quick    # 10 s

Variants fly two at a time (one mock each, separate ports), in simulated time
(``eso_offboard.clock.run_simulated``).
"""

from __future__ import annotations

import asyncio
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

VARIANTS: dict[str, dict[str, object]] = {
    "default (configs/default.yaml)": {},
    "ESO fed the command, not the applied force": {"loop.eso_input": "command"},
    "no feed-forward lead (ref_lead_s 0)": {"loop.ref_lead_s": 0.0},
    "no state prediction between samples": {"loop.predict": False},
    "timer at 50 Hz (sample ticks only, ~)": {"runner.rate_hz": 50.0},
    "paper gains (P 12, lambda 1.8, k 10/30/100)": {
        "controller.p_diag": [12.0, 12.0, 12.0],
        "controller.lam": 1.8,
        "observer.holder.k1": 10.0,
        "observer.holder.k2": 30.0,
        "observer.holder.k3": 100.0,
    },
    "default gains without the ESO": {"controller.use_disturbance_estimate": False},
    "paper gains without the ESO": {
        "controller.p_diag": [12.0, 12.0, 12.0],
        "controller.lam": 1.8,
        "controller.use_disturbance_estimate": False,
    },
}


def run(quick: bool) -> dict[str, float]:
    from eso_offboard.clock import run_simulated
    from eso_offboard.config import load_config
    from eso_offboard.runner.mockflight import fly_mock

    duration = 10.0 if quick else 16.0
    base = {"supervisor.engage": "auto", "supervisor.auto_arm": True, "supervisor.duration_s": duration}
    names = list(VARIANTS)
    out: dict[str, float] = {}

    async def pair(chunk: list[str]) -> None:
        flights = [
            fly_mock(load_config(ROOT / "configs" / "default.yaml", {**base, **VARIANTS[n]}), seed=i)
            for i, n in enumerate(chunk)
        ]
        for n, r in zip(chunk, await asyncio.gather(*flights), strict=True):
            out[n] = round(r.rms_pos_err_m, 4) if r.exit_code == 0 else float("nan")

    for i in range(0, len(names), 2):
        run_simulated(pair(names[i : i + 2]))
    return out


if __name__ == "__main__":
    res = run("--quick" in sys.argv)
    if "--json" in sys.argv:
        print(json.dumps(res))
    else:
        for k, v in res.items():
            print(f"{k:<46} RMS {v * 100:6.1f} cm")
