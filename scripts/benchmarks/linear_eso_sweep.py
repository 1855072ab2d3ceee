"""The linear ESO's bandwidth factor per vehicle class: a sweep against the mock.

The linear-ESO baseline of the robustness matrix flies ``w = beta / tau_u``
(``eso_offboard.core.linear_eso.linear_gains_for_loop``, ``tau_u`` the Hölder rule's lag budget:
motor lag + mean sample age + 20 ms margin + half the sample period), with the same applied-force
model and measured delay as the Hölder ESO. Which ``beta`` is the linear ESO's best is a
property of the linear ESO, not of ours, so it is swept here rather than copied from the Hölder
rule's ``beta``: each class is flown with its class config (``observer.kind = linear``, only the
bandwidth changed) on ``PAIRS`` of the matrix (``scripts/benchmarks/robustness.py``'s
``fly_cell``, simulated time, PX4 personality), ``SEEDS`` each.

Score per class and ``beta``: the geometric mean over the disturbed cells of the mean RMS over
seeds (no cell dominates, as a sum of RMS would let the largest one), and the quiet hover as a
bar: a ``beta`` whose quiet hover is not below 2 mm (a limit cycle) is out. The best ``beta`` is
the lowest score among those in. Where the best is at an end of the grid (``BETAS``) the grid
of that class is extended by the next step of ``LADDER`` past that end, until the best is inside
(or the ladder ends). ``eso_offboard.core.linear_eso.LINEAR_BETA`` holds the result
and ``configs/<class>.yaml`` the bandwidth it gives (``tests/core/test_robust_configs.py`` checks).

Usage: ``linear_eso_sweep.py [--classes ...] [--betas 0.8,1.2,...] [--seeds 1,2] [--jobs 2]
[--out DIR]``: prints the table (markdown) and writes ``DIR/linear_eso_sweep.json`` (every row,
with the commit it was flown at).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
for p in (ROOT, ROOT / "scripts"):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))

BETAS = (0.8, 1.2, 1.6, 2.0, 2.5)
LADDER = (0.3, 0.4, 0.5, 0.6, 0.8, 1.2, 1.6, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0)  # where the grid extends
PAIRS = (("quiet", "hover"), ("wind", "hover"), ("gusts", "helix"), ("payload", "figure8"))
SEEDS = (1, 2)
MARGIN_S = 0.02  # the Hölder rule's delay margin (observer.gains_for_loop)


def lag_budget(vehicle: str) -> float:
    """``tau_u`` of the class, from its mock profile (as its config was made)."""
    from eso_offboard.core.observer import lag_budget_s
    from eso_offboard_sitl.profile import load_profile

    prof = load_profile(vehicle)
    age = prof.sensor.latency_s + 0.5 * prof.sensor.latency_jitter_s
    return lag_budget_s(prof.thrust_time_constant_s, age, 1.0 / prof.sensor.rate_hz, MARGIN_S)


def fly(job: tuple[str, str, str, int, float]) -> dict[str, Any]:
    """One flight: the class's linear ESO at ``beta / tau_u`` on one cell, in simulated time."""
    from benchmarks.robustness import Cell, fly_cell

    from eso_offboard.clock import run_simulated

    vehicle, scenario, trajectory, seed, beta = job
    w = beta / lag_budget(vehicle)
    row = run_simulated(
        fly_cell(
            Cell(vehicle, scenario, trajectory, "linear", seed),
            overrides={"observer.linear.bandwidth_rad_s": w},
        )
    )
    row.update(beta=beta, bandwidth_rad_s=round(w, 3))
    return row


def _init_worker() -> None:
    logging.basicConfig(level=logging.WARNING)


def _fly_all(work: list[tuple[str, str, str, int, float]], jobs: int) -> list[dict[str, Any]]:
    import eso_offboard.runner.mockflight  # noqa: F401 - before the pool forks

    if jobs <= 1:
        _init_worker()
        return [fly(j) for j in work]
    with ProcessPoolExecutor(max_workers=jobs, initializer=_init_worker) as pool:
        return list(pool.map(fly, work))


def _extension(flown: set[float], b0: float | None) -> float | None:
    """The next ladder step past the end of ``flown`` where the best ``b0`` sits, if any."""
    if b0 is None:
        return None
    lo, hi = min(flown), max(flown)
    if b0 == lo:
        below = [b for b in LADDER if b < lo]
        return below[-1] if below else None
    if b0 == hi:
        above = [b for b in LADDER if b > hi]
        return above[0] if above else None
    return None


def sweep(
    classes: tuple[str, ...], betas: tuple[float, ...], seeds: tuple[int, ...], jobs: int
) -> list[dict[str, Any]]:
    """Fly the grid, then extend each class's grid where its best sits at an end (module
    docstring); every row flown."""
    rows: list[dict[str, Any]] = []
    todo = {v: tuple(betas) for v in classes}
    while todo:
        work = [(v, s, t, seed, b) for v, bs in todo.items() for b in bs for s, t in PAIRS for seed in seeds]
        rows += _fly_all(work, jobs)
        sc = scores(rows)
        todo = {}
        for v in classes:
            flown = {b for (c, b) in sc if c == v}
            nxt = _extension(flown, best(sc, v))
            if nxt is not None:
                todo[v] = (nxt,)
    return rows


def scores(rows: list[dict[str, Any]]) -> dict[tuple[str, float], dict[str, float]]:
    """Per (class, beta): ``score`` (geometric mean over the disturbed cells of the mean RMS, m),
    ``quiet`` (the quiet hover's mean RMS, m) and each cell's mean RMS under its name."""
    acc: dict[tuple[str, float, str], list[float]] = {}
    for r in rows:
        v = r["rms_pos_err_m"]
        key = (r["vehicle"], r["beta"], f"{r['scenario']} {r['trajectory']}")
        acc.setdefault(key, []).append(math.nan if v is None else float(v))
    out: dict[tuple[str, float], dict[str, float]] = {}
    for (veh, beta, cell), xs in acc.items():
        out.setdefault((veh, beta), {})[cell] = sum(xs) / len(xs)
    for d in out.values():
        disturbed = [x for c, x in d.items() if not c.startswith("quiet")]
        ok = disturbed and all(x > 0.0 and math.isfinite(x) for x in disturbed)
        d["score"] = math.exp(sum(math.log(x) for x in disturbed) / len(disturbed)) if ok else math.nan
        d["quiet"] = d.get("quiet hover", math.nan)
    return out


def best(sc: dict[tuple[str, float], dict[str, float]], vehicle: str) -> float | None:
    """The ``beta`` of the lowest score whose quiet hover stays below 2 mm."""
    from benchmarks.robustness import SETTLED_M

    cand = [(d["score"], b) for (v, b), d in sc.items() if v == vehicle and math.isfinite(d["score"])]
    cand = [(s, b) for s, b in cand if sc[(vehicle, b)]["quiet"] < SETTLED_M]
    return min(cand)[1] if cand else None


def table(rows: list[dict[str, Any]]) -> str:
    sc = scores(rows)
    classes = list(dict.fromkeys(r["vehicle"] for r in rows))
    betas = sorted({b for _, b in sc})
    head = "| class | tau_u | " + " | ".join(f"beta {b:g}" for b in betas) + " | best |"
    lines = [head, "|---|---|" + "---|" * len(betas) + "---|"]
    for v in classes:
        tau = lag_budget(v)
        b0 = best(sc, v)
        cells = []
        for b in betas:
            d = sc.get((v, b))
            if d is None:
                cells.append("-")
                continue
            mark = "**" if b == b0 else ""
            quiet = "" if d["quiet"] < 0.002 else f" (quiet {100 * d['quiet']:.2f})"
            cells.append(f"{mark}{100 * d['score']:.2f}{mark}{quiet}")
        bw = f"{b0:g} ({b0 / tau:.2f} rad/s)" if b0 is not None else "-"
        lines.append(f"| {v} | {1e3 * tau:.0f} ms | {' | '.join(cells)} | {bw} |")
    lines.append("")
    lines.append(
        "Geometric mean over " + ", ".join(f"{s} {t}" for s, t in PAIRS if s != "quiet") + " of the mean RMS "
        "(cm) over the seeds; (quiet x): the quiet hover's RMS (cm) where it is not below 2 mm (out)."
    )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    from benchmarks.robustness import VEHICLES, provenance, stamped

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--classes", default=",".join(VEHICLES))
    ap.add_argument("--betas", default=",".join(f"{b:g}" for b in BETAS))
    ap.add_argument("--seeds", default=",".join(map(str, SEEDS)))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, default=Path("bench-out"))
    a = ap.parse_args(argv)
    split = lambda s: tuple(x for x in s.split(",") if x)  # noqa: E731
    prov = provenance()
    t0 = time.monotonic()
    rows = stamped(
        sweep(split(a.classes), tuple(map(float, split(a.betas))), tuple(map(int, split(a.seeds))), a.jobs),
        prov,
    )
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "linear_eso_sweep.json").write_text(json.dumps({"rows": rows}))
    print(table(rows))
    failed = [r for r in rows if r["rms_pos_err_m"] is None]
    print(
        f"\n{len(rows)} flights in {time.monotonic() - t0:.0f} s at {prov['commit']}"
        f"{' (dirty)' if prov['dirty'] else ''}; {len(failed)} without a result",
        file=sys.stderr,
    )
    return 0


if __name__ == "__main__":
    import importlib

    sys.exit(importlib.import_module("benchmarks.linear_eso_sweep").main())
