"""The stock offboard flow (``benchmarks.stock_planners``: MAVSDK's ``offboard_position_ned``
sequence, arming on the ground, the last target at ground level) through ``eso-offboard proxy``
and straight to the mock's own position controller at the autopilot's defaults and tuned for the
vehicle (``eso_offboard_sitl.tuning``), under 3 N of wind plus 1 N gusts, in simulated time.

Per target: the mean distance of the true position from it over the second half of its phase
(cm) and the time to first come within 25 cm (s). PX4 flies the flow as written (OFFBOARD on the
ground); ArduPilot takes off first (GUIDED, arm, NAV_TAKEOFF 5 m), since ArduCopter does not fly
position targets while landed. Run: ``.venv/bin/python scripts/benchmarks/stock_flow.py --seeds 2``.

``--wind const`` (the 3 N without gusts) and ``--wind none`` (calm) take the disturbance apart:
what is left in calm air is the sensor noise the loop flies (the mock's 1 cm / 5 cm/s estimate).
``--autopilot`` flies one personality only. ``--set KEY=VALUE`` sets a config key of the proxy's
loop (e.g. ``--set loop.attitude_shaping=vehicle``: the prediction over ArduPilot's attitude
shaping, docs/robustness.md 2.8).
"""

from __future__ import annotations

import argparse
import asyncio
import math
import subprocess
import sys
from functools import partial
from pathlib import Path
from typing import Any

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from planner_flight import PlannerFlight, fly_planner  # noqa: E402
from stock_planners import STOCK_HOLDS_S, STOCK_TARGETS, phase_errors, pymavlink_offboard  # noqa: E402

from eso_offboard.clock import run_simulated  # noqa: E402
from eso_offboard.config import load_config  # noqa: E402
from eso_offboard_sitl.profile import load_profile  # noqa: E402
from eso_offboard_sitl.tuning import tuned_params  # noqa: E402

WINDS: dict[str, Any] = {
    "gust": {"constant_n": (3.0, 0.0, 0.0), "gust_std_n": 1.0, "gust_time_constant_s": 1.0},
    "const": {"constant_n": (3.0, 0.0, 0.0), "gust_std_n": 0.0, "gust_time_constant_s": 1.0},
    "none": "none",
}
BASE = {"px4": {}, "ardupilot": {"GUID_OPTIONS": 8.0}}
REACHED_M = 0.25


def reach_times(f: PlannerFlight) -> list[float]:
    out = []
    for i, t in enumerate(STOCK_TARGETS):
        taus = [tau for tau, j, p, _ in f.trace if j == i and math.dist(p, t[:3]) < REACHED_M]
        out.append(min(taus) if taus else math.nan)
    return out


async def flights(
    autopilot: str, seed: int, wind: str = "gust", extra: dict[str, Any] | None = None
) -> dict[str, PlannerFlight]:
    cfg = load_config("default", {"runner.rate_hz": 100.0, **(extra or {})})
    takeoff = 5.0 if autopilot == "ardupilot" else None
    script = partial(pymavlink_offboard, takeoff_alt_m=takeoff)
    tuned = {**BASE[autopilot], **tuned_params(autopilot, load_profile("realistic"))}
    kw = dict(
        disturbance=WINDS[wind], seed=seed, autopilot=autopilot, hold_s=max(STOCK_HOLDS_S), timeout_s=200.0
    )
    proxy, default, tuned_f = await asyncio.gather(
        fly_planner(script, cfg, via_proxy=True, params=BASE[autopilot] or None, **kw),
        fly_planner(script, cfg, via_proxy=False, params=BASE[autopilot] or None, **kw),
        fly_planner(script, cfg, via_proxy=False, params=tuned, **kw),
    )
    return {"proxy (ESO)": proxy, "cascade, defaults": default, "cascade, tuned": tuned_f}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--wind", choices=tuple(WINDS), default="gust", help="3 N + gusts (default), 3 N, calm")
    ap.add_argument("--autopilot", choices=("px4", "ardupilot"), action="append", help="default: both")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a config key")
    args = ap.parse_args()
    extra = {k: yaml.safe_load(v) for k, v in (item.split("=", 1) for item in args.set)}
    git = partial(subprocess.run, capture_output=True, text=True)
    commit = git(["git", "rev-parse", "--short", "HEAD"]).stdout.strip()
    dirty = bool(git(["git", "status", "--porcelain", "-uno"]).stdout)
    print(
        f"commit {commit}{' (dirty)' if dirty else ''}; wind {args.wind}; "
        f"targets {STOCK_TARGETS}, holds {STOCK_HOLDS_S} s" + (f"; set {extra}" if extra else "")
    )
    for autopilot in args.autopilot or ("px4", "ardupilot"):
        for seed in range(1, args.seeds + 1):
            for name, f in run_simulated(flights(autopilot, seed, args.wind, extra)).items():
                if f.error is not None:
                    print(f"{autopilot} seed {seed} {name}: failed: {f.error!r}")
                    continue
                errs = phase_errors(f.trace, STOCK_TARGETS, STOCK_HOLDS_S)
                reach = reach_times(f)
                cells = "  ".join(f"{e * 100:6.1f} cm {r:5.1f} s" for e, r in zip(errs, reach, strict=True))
                air = sum(errs[:3]) / 3.0
                print(f"{autopilot:9s} seed {seed} {name:18s} {cells}   airborne mean {air * 100:.1f} cm")


if __name__ == "__main__":
    main()
