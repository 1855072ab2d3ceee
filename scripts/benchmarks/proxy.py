"""MAVSDK's offboard position pattern flown on the mock, directly (the mock's own controller: its
PX4-style cascade, or the ArduPilot personality's GUIDED position controller) and through
``eso-offboard proxy`` (the ESO controller), under a disturbance: the error at each target, side
by side for each autopilot personality, and a plot (PX4).

    .venv/bin/python scripts/benchmarks/proxy.py [--seeds 3] [--hold 8] [--autopilot px4 ardupilot]
        [--plot docs/api_proxy.png]

Each target is scored over the last 3 s of its hold (mean distance of the mock's true position
from the target). Disturbances: 3 N constant (north) plus 1 N gusts (OU, 1 s), and none. The two
paths of one seed fly at the same time in one event loop, same seed, so they share the load. The
ArduPilot mock runs with ``GUID_OPTIONS = 8`` (SET_ATTITUDE_TARGET thrust is a throttle, which the
supervisor insists on).
"""

from __future__ import annotations

import argparse
import asyncio
import importlib.util
import logging
import math
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))  # its harness beside it, however it is run

from planner_flight import PlannerFlight, fly_planner  # noqa: E402

from eso_offboard.clock import run_realtime  # noqa: E402
from eso_offboard.config import load_config  # noqa: E402
from eso_offboard_sitl.profile import load_profile  # noqa: E402
from eso_offboard_sitl.tuning import tuned_params  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
WIND = {"constant_n": (3.0, 0.0, 0.0), "gust_std_n": 1.0, "gust_time_constant_s": 1.0}
CASES = {"3 N + gusts": WIND, "none": "none"}
PARAMS = {"px4": None, "ardupilot": {"GUID_OPTIONS": 8.0}}


def _example() -> Any:
    path = ROOT / "examples" / "mavsdk_offboard_position.py"
    spec = importlib.util.spec_from_file_location("mavsdk_offboard_position", path)
    assert spec and spec.loader
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


async def flights(
    ex: Any, disturbance: Any, seed: int, hold_s: float, autopilot: str = "px4"
) -> tuple[PlannerFlight, PlannerFlight, PlannerFlight]:
    """The script straight to the mock's own controller at the autopilot's default gains, through
    the proxy, and straight to the mock's controller tuned for the vehicle (``tuned_params``)."""
    cfg = load_config("default", {"runner.rate_hz": 100.0})

    async def script(url: str, on_target: Any) -> None:
        await ex.fly(url, hold_s=hold_s, on_target=on_target)

    base = PARAMS[autopilot] or {}
    tuned = {**base, **tuned_params(autopilot, load_profile("realistic"))}  # fly_planner's mock
    kw: dict[str, Any] = dict(disturbance=disturbance, seed=seed, hold_s=hold_s, autopilot=autopilot)
    direct, proxied, direct_tuned = await asyncio.gather(
        fly_planner(script, cfg, via_proxy=False, params=base or None, **kw),
        fly_planner(script, cfg, via_proxy=True, params=base or None, **kw),
        fly_planner(script, cfg, via_proxy=False, params=tuned, **kw),
    )
    for f in (direct, proxied, direct_tuned):
        if f.error is not None:
            raise SystemExit(f"{autopilot} {'proxy' if f.via_proxy else 'direct'} flight failed: {f.error!r}")
    return direct, proxied, direct_tuned


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--hold", type=float, default=8.0)
    ap.add_argument("--autopilot", nargs="+", choices=tuple(PARAMS), default=list(PARAMS))
    ap.add_argument("--plot", type=Path, default=None)
    args = ap.parse_args()
    logging.basicConfig(level=logging.ERROR)
    ex = _example()
    for autopilot in args.autopilot:
        results = {
            name: [run_realtime(flights(ex, dist, seed, args.hold, autopilot)) for seed in range(args.seeds)]
            for name, dist in CASES.items()
        }
        report(ex, autopilot, results, args)
        if args.plot and autopilot == "px4":
            plot(results["3 N + gusts"][0], ex.TARGETS, args.hold, args.plot)
            print(f"plot: {args.plot}")


def report(ex: Any, autopilot: str, results: dict[str, list[tuple[PlannerFlight, ...]]], args: Any) -> None:
    own = "cascade" if autopilot == "px4" else "GUIDED"
    print(
        f"{autopilot}: error at each target, mean over the last 3 s of an {args.hold:g} s hold, "
        f"{args.seeds} seeds (m); {own}: the mock's own controller at the autopilot's default gains, "
        "tuned: the same tuned for the vehicle"
    )
    head = f"{'disturbance':<12} {'target (N, E, D, yaw)':<24} {own:>8} {'tuned':>8} {'ESO proxy':>10}"
    print(f"{head} {'/default':>9} {'/tuned':>7}")
    for name, runs in results.items():
        for k, target in enumerate(ex.TARGETS):
            d, p, t = (sum(r[j].scores[k].mean_err_m for r in runs) / len(runs) for j in (0, 1, 2))
            tgt = "(" + ", ".join(f"{v:g}" for v in target) + ")"
            print(f"{name:<12} {tgt:<24} {d:8.3f} {t:8.3f} {p:10.3f} {p / d:9.2f} {p / t:7.2f}")
        d, p, t = (sum(r[j].mean_err_m for r in runs) / len(runs) for j in (0, 1, 2))
        print(f"{name:<12} {'all targets':<24} {d:8.3f} {t:8.3f} {p:10.3f} {p / d:9.2f} {p / t:7.2f}")
        yd = sum(s.yaw_err_deg for r in runs for s in r[0].scores) / (len(runs) * len(ex.TARGETS))
        yp = sum(s.yaw_err_deg for r in runs for s in r[1].scores) / (len(runs) * len(ex.TARGETS))
        print(f"{name:<12} {'yaw error (deg)':<24} {yd:8.2f} {yp:10.2f}")


def plot(flights: tuple[PlannerFlight, PlannerFlight], targets: Any, hold_s: float, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for f, label, color in (
        (flights[0], "MAVSDK -> mock cascade", "tab:red"),
        (flights[1], "MAVSDK -> eso-offboard proxy", "tab:blue"),
    ):
        t = [i * hold_s + tau for tau, i, _, _ in f.trace]
        err = [math.dist(p, targets[i][:3]) for _, i, p, _ in f.trace]
        axes[0].plot(t, err, color=color, label=label, lw=1)
        axes[1].plot(t, [p[0] for _, _, p, _ in f.trace], color=color, lw=1)
    steps = [k * hold_s for k in range(len(targets) + 1)]
    north = [tg[0] for tg in targets]
    axes[1].step(steps, [*north, north[-1]], where="post", color="k", ls="--", lw=1, label="target north")
    axes[0].set_ylabel("distance to target (m)")
    axes[0].set_yscale("log")
    axes[0].legend()
    axes[0].set_title("Five position/yaw targets under 3 N constant + 1 N gusts (mock, PX4 personality)")
    axes[1].set_ylabel("north (m)")
    axes[1].set_xlabel("time since offboard start (s)")
    axes[1].legend()
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    main()
