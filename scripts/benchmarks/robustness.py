"""Robustness matrix: vehicle x scenario x trajectory x variant x seed, flown against the mock.

Each cell is one flight of the live runner against the in-process mock
(``eso_offboard.runner.mockflight.fly_mock``, PX4 personality), scored with the mock's true
state over the second half of the trajectory. No paper-phase alignment. Every flight runs in
simulated time on an event loop of its own (``eso_offboard.clock``): a row depends on its cell
alone, not on the machine's load or on what else was flown (``--real-time``: on the wall clock,
one flight at a time per process).

- vehicles: the bundled profiles ``micro``, ``quad250``, ``quad2kg``, ``hexa8kg``, each flown with
  its class config ``configs/<class>.yaml``;
- scenarios (mock settings on top of the class profile): ``quiet`` (no disturbance, no sensor
  noise, the class's lag and latency), ``wind`` (constant wind through the drag), ``gusts``
  (Ornstein-Uhlenbeck gusts on the wind), ``payload`` (+25 % mass half-way through the
  trajectory), ``sag`` (thrust falling 15 % over 30 s), ``hover_hi`` / ``hover_lo`` (realised
  thrust 1.2x / 0.8x the modelled: a +-20 % hover-thrust error), ``paper`` (the paper's
  ``tau_d`` scaled by mass / 2 kg), ``latency0`` / ``latency40`` (wind, LOCAL_POSITION_NED 0 /
  40 ms late);
- trajectories: ``hover``, ``figure8`` (4 m x 2 m lemniscate at ~2 m/s peak), ``helix`` (the
  class config's helix);
- variants: ``holder`` (the class config), ``no_eso`` (same controller, no disturbance
  estimate), ``linear`` (the class's linear-ESO bandwidth), ``cascade`` (the mock's PX4-style
  position cascade fed position, velocity and acceleration of the reference).

``run(quick)`` returns ``{"cells": [...]}`` (bench.py prints it as one JSON line; each row says its
``clock``) and writes a
heat map of the Hölder ESO's RMS over each baseline's (``bench-out/robustness.png``, or the
folder in ``ESO_BENCH_OUT``). ``--quick``: every vehicle, the ``quiet`` hover and the ``gusts``
helix, one seed. Run directly for a chosen sub-matrix (``--help``), or with ``--judge`` to judge the
saved rows of several runs together without flying (other seeds of the same commit, or a
sub-matrix flown again after a change, whose rows replace the earlier ones).
"""

import argparse
import asyncio
import dataclasses
import json
import logging
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

log = logging.getLogger("robustness")

VEHICLES = ("micro", "quad250", "quad2kg", "hexa8kg")
TRAJECTORIES = ("hover", "figure8", "helix")
VARIANTS = ("holder", "no_eso", "linear", "cascade")
WIND = (3.0, -2.0, 0.0)
SCENARIOS: dict[str, dict[str, Any]] = {
    "quiet": {"noise": False},
    "wind": {"dist": {"wind_ned_m_s": WIND}},
    "gusts": {
        "dist": {"wind_ned_m_s": (2.0, -1.0, 0.0), "wind_gust_std_m_s": 1.5, "wind_gust_time_constant_s": 2.0}
    },
    "payload": {"payload": 0.25},
    "sag": {"dist": {"thrust_sag_frac": 0.15, "thrust_sag_s": 30.0}},
    "hover_hi": {"dist": {"thrust_scale": 1.2}},
    "hover_lo": {"dist": {"thrust_scale": 0.8}},
    "paper": {"paper": True},
    "latency0": {"dist": {"wind_ned_m_s": WIND}, "latency_s": 0.0},
    "latency40": {"dist": {"wind_ned_m_s": WIND}, "latency_s": 0.04},
}
QUICK = (("quiet", "hover"), ("gusts", "helix"))
SETTLED_M = 0.002  # the quiet-hover bar (issue 9 point 2)
DURATION_S = {"hover": 12.0, "figure8": 16.0, "helix": 16.0}


@dataclasses.dataclass(frozen=True)
class Cell:
    vehicle: str
    scenario: str
    trajectory: str
    variant: str
    seed: int


def cells_for(
    vehicles: tuple[str, ...] = VEHICLES,
    pairs: tuple[tuple[str, str], ...] | None = None,
    variants: tuple[str, ...] = VARIANTS,
    seeds: tuple[int, ...] = (1, 2),
) -> list[Cell]:
    """Every combination (``pairs``: (scenario, trajectory) pairs, default all of both)."""
    if pairs is None:
        pairs = tuple((s, t) for s in SCENARIOS for t in TRAJECTORIES)
    return [
        Cell(v, s, t, var, seed) for v in vehicles for s, t in pairs for var in variants for seed in seeds
    ]


def _profile(cell: Cell) -> Any:
    from eso_offboard_sitl.profile import DisturbanceProfile, load_profile

    prof = load_profile(cell.vehicle)
    sc = SCENARIOS[cell.scenario]
    dist: dict[str, Any] = dict(sc.get("dist", {}))
    if sc.get("paper"):
        dist.update(paper=True, paper_scale=prof.mass_kg / 2.0)
    sensor = prof.sensor
    if not sc.get("noise", True):
        sensor = dataclasses.replace(sensor, pos_noise_m=0.0, vel_noise_m_s=0.0)
    if "latency_s" in sc:
        sensor = dataclasses.replace(sensor, latency_s=sc["latency_s"], latency_jitter_s=0.0)
    return dataclasses.replace(prof, sensor=sensor, disturbance=DisturbanceProfile(**dist))


def _config(cell: Cell, duration_s: float) -> Any:
    from eso_offboard.config import load_config

    over: dict[str, Any] = {
        "supervisor.engage": "auto",
        "supervisor.auto_arm": True,
        "supervisor.duration_s": duration_s,
    }
    if cell.trajectory == "hover":
        over["trajectory.kind"] = "hover"
    elif cell.trajectory == "figure8":
        over.update(
            {"trajectory.kind": "figure_eight", "trajectory.size_x_m": 4.0, "trajectory.size_y_m": 2.0}
        )
        over["trajectory.omega_rad_s"] = 0.45  # peak speed sqrt(4^2 + 2^2) * 0.45 = 2.0 m/s
    if cell.variant == "no_eso":
        over["observer.kind"] = "none"
        over["controller.use_disturbance_estimate"] = False
    elif cell.variant == "linear":
        over["observer.kind"] = "linear"
    return load_config(ROOT / "configs" / f"{cell.vehicle}.yaml", over)


def _sat_counter(runner: Any) -> dict[str, int]:
    """Count the ticks whose force was saturated, wrapping whichever tick methods the loop has."""
    counts = {"ticks": 0, "saturated": 0}
    loop = runner.loop

    def wrap(name: str) -> None:
        fn = getattr(loop, name, None)
        if fn is None:
            return

        def counted(*a: Any, **k: Any) -> Any:
            out = fn(*a, **k)
            f, fs = getattr(out, "force_ned_n", None), getattr(out, "force_sat_ned_n", None)
            if f is not None and fs is not None and getattr(out, "valid", True):
                counts["ticks"] += 1
                if math.dist(f, fs) > 1e-6 * (1.0 + math.hypot(*f)):
                    counts["saturated"] += 1
            return out

        setattr(loop, name, counted)

    for name in ("on_sample", "on_timer"):
        wrap(name)
    return counts


async def fly_cell(cell: Cell, duration_s: float | None = None) -> dict[str, Any]:
    """One cell's flight on the running loop, as a row."""
    from eso_offboard.runner.mockflight import fly_mock

    dur = duration_s if duration_s is not None else DURATION_S[cell.trajectory]
    payload = SCENARIOS[cell.scenario].get("payload", 0.0)
    holder: dict[str, dict[str, int]] = {}

    async def during(runner: Any, mock: Any) -> None:
        holder["c"] = _sat_counter(runner)
        if not payload:
            return
        while getattr(runner.supervisor, "track_start_s", None) is None:
            await asyncio.sleep(0.05)
        await asyncio.sleep(0.5 * dur)  # the payload lands half-way through the trajectory
        d = mock.plant.disturbance
        d.cfg = dataclasses.replace(
            d.cfg, payload_step_frac=payload, payload_step_t_s=mock.snapshot().dist_t_s
        )

    r = await fly_mock(
        _config(cell, dur),
        profile=_profile(cell),
        disturbance=None,
        seed=cell.seed,
        setpoint="position" if cell.variant == "cascade" else "attitude",
        align_paper_phase=False,
        during=during,
    )
    c = holder.get("c", {"ticks": 0, "saturated": 0})
    sat = None if cell.variant == "cascade" or not c["ticks"] else round(c["saturated"] / c["ticks"], 4)
    out = dataclasses.asdict(cell)
    ok = r.exit_code == 0 and len(r.errors) > 50
    out.update(
        rms_pos_err_m=round(r.rms_pos_err_m, 7) if ok else None,
        max_pos_err_m=round(r.max_pos_err_m, 7) if ok else None,
        saturated_fraction=sat,
    )
    run = r.runner
    if run is not None and run.loop.sample_age_s is not None:  # measured with TIMESYNC
        out["sample_age_ms"] = round(run.loop.sample_age_s * 1e3, 2)
    if run is not None:
        if cell.variant != "cascade":  # the cascade flies on the autopilot: our loop's scale means nothing
            out["thrust_scale"] = round(run.loop.thrust_scale, 3)  # learned (loop.hover_thrust_tau_s)
        out["stalls"] = run.stalls  # the runner's own scheduling stalls (a loaded machine, wall clock)
        if run.loop.ignored:
            out["ignored"] = dict(run.loop.ignored)  # what the loop itself set aside, by reason
    if not ok:
        out["error"] = f"exit {r.exit_code}, {len(r.errors)} scored samples: {r.messages[-3:]}"
    return out


def fly_one(cell: Cell, simulated: bool = True) -> dict[str, Any]:
    """Fly one cell on an event loop of its own: simulated time (lockstep) or the wall clock."""
    from eso_offboard.clock import run

    row = run(fly_cell(cell), simulated=simulated)
    row["clock"] = "simulated" if simulated else "wall"
    return row


def _init_worker() -> None:
    logging.basicConfig(level=logging.WARNING)


def fly_matrix(cells: list[Cell], jobs: int = 2, simulated: bool = True) -> list[dict[str, Any]]:
    """Fly ``cells`` in ``jobs`` processes, each taking the next cell when it is free; the rows
    come back in the order of ``cells``."""
    import eso_offboard.runner.mockflight  # noqa: F401 - before the pool forks: the workers have it
    import eso_offboard_sitl.vehicle  # noqa: F401

    if jobs <= 1:
        _init_worker()
        return [fly_one(c, simulated) for c in cells]
    with ProcessPoolExecutor(max_workers=jobs, initializer=_init_worker) as pool:
        return list(pool.map(fly_one, cells, [simulated] * len(cells)))


# -- verdicts ------------------------------------------------------------------------------
def mean_rms(rows: list[dict[str, Any]]) -> dict[tuple[str, str, str, str], float]:
    """Mean RMS over seeds per (vehicle, scenario, trajectory, variant) (NaN if a flight failed)."""
    acc: dict[tuple[str, str, str, str], list[float]] = {}
    for r in rows:
        key = (r["vehicle"], r["scenario"], r["trajectory"], r["variant"])
        v = r["rms_pos_err_m"]
        acc.setdefault(key, []).append(math.nan if v is None else float(v))
    return {k: sum(v) / len(v) for k, v in acc.items()}


def verdicts(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Issue 9 point 2 per cell: the Hölder ESO against each baseline (ratios and pass/fail)."""
    m = mean_rms(rows)
    out = []
    for (veh, sc, tr, var), h in sorted(m.items()):
        if var != "holder":
            continue
        cell: dict[str, Any] = {"vehicle": veh, "scenario": sc, "trajectory": tr, "holder_rms_m": h}
        checks = []
        if not math.isfinite(h):
            cell["failed"] = ["holder flight failed"]
            out.append(cell)
            continue
        for base in ("no_eso", "linear", "cascade"):
            b = m.get((veh, sc, tr, base))
            if b is None or not math.isfinite(b):  # not flown, or the flight failed: no verdict
                continue
            cell[f"vs_{base}"] = h / b if b > 0 else math.inf
            if h < SETTLED_M:  # settled below the limit-cycle bar: ratios of noise-free zeros mean nothing
                continue
            if base == "no_eso" and sc != "quiet":
                checks.append(("half of no_eso", h <= 0.5 * b))
            if base == "cascade":
                checks.append(("below cascade", h < b))
            if base == "linear":
                checks.append(("within 10 % of linear", h <= 1.1 * b))
        if sc == "quiet" and tr == "hover":
            checks.append(("quiet hover < 2 mm", h < SETTLED_M))
        cell["failed"] = [name for name, ok in checks if not ok]
        out.append(cell)
    return out


def _log_ratio(a: float | None, b: float | None) -> float:
    if a is None or b is None or not (a > 0.0 and b > 0.0) or not math.isfinite(a / b):
        return math.nan
    return math.log2(a / b)


def _settled(a: float | None, b: float | None) -> bool:
    return a is not None and b is not None and a < SETTLED_M and b < SETTLED_M


def heatmap(rows: list[dict[str, Any]], path: Path) -> Path | None:
    """Heat map of holder RMS / baseline RMS: one panel per baseline, a row per vehicle and
    scenario, a column per trajectory (green: the Hölder ESO better; grey text: both < 2 mm)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        log.warning("matplotlib missing: no heat map")
        return None
    m = mean_rms(rows)
    vs = sorted(
        {(v, s) for v, s, _, _ in m},
        key=lambda k: (VEHICLES.index(k[0]) if k[0] in VEHICLES else 99, list(SCENARIOS).index(k[1])),
    )
    trajs = [t for t in TRAJECTORIES if any(k[2] == t for k in m)]
    bases = [b for b in ("no_eso", "linear", "cascade") if any(k[3] == b for k in m)]
    if not vs or not bases or not trajs:
        return None
    fig, axes = plt.subplots(
        1, len(bases), figsize=(2.0 + 2.3 * len(bases), 1.2 + 0.24 * len(vs)), sharey=True, squeeze=False
    )
    im = None
    for ax, b in zip(axes[0], bases, strict=True):
        data, text = [], []
        for v, s in vs:
            drow, trow = [], []
            for t in trajs:
                h, x = m.get((v, s, t, "holder")), m.get((v, s, t, b))
                if _settled(h, x):
                    drow.append(math.nan)
                    trow.append("<2mm")
                else:
                    r = _log_ratio(h, x)
                    drow.append(r)
                    trow.append(f"{2**r:.2f}" if math.isfinite(r) else "-")
            data.append(drow)
            text.append(trow)
        im = ax.imshow(data, cmap="RdYlGn_r", vmin=-4, vmax=4, aspect="auto")
        for i, trow in enumerate(text):
            for j, label in enumerate(trow):
                ax.text(
                    j,
                    i,
                    label,
                    ha="center",
                    va="center",
                    fontsize=6,
                    color="gray" if label == "<2mm" else "k",
                )
        ax.set_xticks(range(len(trajs)), trajs, fontsize=7)
        ax.set_title(f"holder / {b}", fontsize=8)
    axes[0][0].set_yticks(range(len(vs)), [f"{v} {s}" for v, s in vs], fontsize=6)
    fig.suptitle("RMS position error, Hölder ESO over each baseline (green: ESO better)", fontsize=8)
    if im is not None:
        fig.colorbar(im, ax=axes[0].tolist(), label="log2 ratio", shrink=0.5)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def table_md(rows: list[dict[str, Any]]) -> str:
    """A markdown table: mean RMS (cm) per variant and the failed checks, per cell."""
    m = mean_rms(rows)
    lines = [
        "| vehicle | scenario | trajectory | holder | no_eso | linear | cascade | fails |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for v in verdicts(rows):
        key = (v["vehicle"], v["scenario"], v["trajectory"])
        cm = [m.get((*key, var)) for var in VARIANTS]
        cells = " | ".join("-" if x is None else f"{100 * x:.2f}" for x in cm)
        lines.append(f"| {key[0]} | {key[1]} | {key[2]} | {cells} | {', '.join(v['failed']) or 'none'} |")
    return "\n".join(lines)


def summary_md(rows: list[dict[str, Any]]) -> str:
    """The matrix as a whole: per baseline the summed RMS, the geometric-mean ratio and how many
    cells the Hölder ESO wins (cells where both settled below 2 mm are not counted); saturation;
    how many cells pass every check."""
    m = mean_rms(rows)
    lines = []
    for base in VARIANTS[1:]:
        both = [(h, m.get((v, s, t, base), math.nan)) for (v, s, t, var), h in m.items() if var == "holder"]
        pairs = [(h, b) for h, b in both if math.isfinite(h) and math.isfinite(b)]
        if not pairs:
            continue
        judged = [(h, b) for h, b in pairs if not _settled(h, b)]
        logs = [math.log(h / b) for h, b in judged if h > 0.0 and b > 0.0]
        gm = math.exp(sum(logs) / len(logs)) if logs else math.nan
        lines.append(
            f"- vs {base}: {len(pairs)} cells; sum of RMS {sum(h for h, _ in pairs):.2f} m (holder) vs "
            f"{sum(b for _, b in pairs):.2f} m; geometric-mean ratio {gm:.2f}; holder lower in "
            f"{sum(h < b for h, b in judged)} of {len(judged)}"
        )
    holder = [r["saturated_fraction"] for r in rows if r["variant"] == "holder"]
    sat = sorted(x for x in holder if x is not None)
    if sat:
        lines.append(f"- holder saturated fraction: median {sat[len(sat) // 2]:.3f}, max {sat[-1]:.3f}")
    v = verdicts(rows)
    lines.append(f"- cells with every check passed: {sum(not c['failed'] for c in v)} of {len(v)}")
    return "\n".join(lines)


def run(quick: bool) -> dict[str, Any]:
    if getattr(sys.modules.get("benchmarks.robustness"), "run", None) is not run:
        # loaded from its file (bench.py): the worker processes need an importable module
        if str(ROOT / "scripts") not in sys.path:
            sys.path.insert(0, str(ROOT / "scripts"))
        import importlib

        return importlib.import_module("benchmarks.robustness").run(quick)
    cells = cells_for(pairs=QUICK, seeds=(1,)) if quick else cells_for()
    t0 = time.monotonic()
    rows = fly_matrix(cells, jobs=int(os.environ.get("ESO_BENCH_JOBS", "2")))
    out_dir = Path(os.environ.get("ESO_BENCH_OUT", "bench-out"))
    png = heatmap(rows, out_dir / "robustness.png")
    print(table_md(rows), file=sys.stderr)
    print(summary_md(rows), file=sys.stderr)
    print(
        f"robustness: {len(rows)} flights in {time.monotonic() - t0:.0f} s; heat map {png}", file=sys.stderr
    )
    return {"cells": rows}


def saved_rows(paths: list[Path]) -> list[dict[str, Any]]:
    """The rows of several ``robustness.json`` files. A flight (vehicle, scenario, trajectory,
    variant, seed) in more than one is taken from the last: a sub-matrix flown again after a
    change replaces those rows, and no flight counts twice in a cell's mean."""
    keys = ("vehicle", "scenario", "trajectory", "variant", "seed")
    rows: dict[tuple[Any, ...], dict[str, Any]] = {}
    replaced = 0
    for path in paths:
        try:
            cells = json.loads(path.read_text())["cells"]
            flights = [(tuple(c[k] for k in keys), c) for c in cells]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise ValueError(f"{path}: not a robustness.json ({{'cells': [...]}}): {exc}") from exc
        for key, c in flights:
            replaced += key in rows
            rows[key] = c
    if replaced:
        print(f"robustness: {replaced} flights taken from a later file", file=sys.stderr)
    return list(rows.values())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--vehicles", default=",".join(VEHICLES))
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument("--trajectories", default=",".join(TRAJECTORIES))
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--seeds", default="1,2")
    ap.add_argument("--jobs", type=int, default=2, help="processes (default 2)")
    ap.add_argument(
        "--real-time", action="store_true", help="fly on the wall clock (default: simulated time, lockstep)"
    )
    ap.add_argument("--out", type=Path, default=Path("bench-out"))
    ap.add_argument("--json", action="store_true")
    ap.add_argument(
        "--judge",
        type=Path,
        nargs="+",
        metavar="JSON",
        help="fly nothing: judge earlier runs' robustness.json together (other seeds; a later file's "
        "flight replaces the same flight of an earlier one)",
    )
    a = ap.parse_args(argv)
    split = lambda s: tuple(x for x in s.split(",") if x)  # noqa: E731
    t0 = time.monotonic()
    if a.judge:
        try:
            rows = saved_rows(a.judge)
        except ValueError as exc:
            print(f"robustness: {exc}", file=sys.stderr)
            return 2
    else:
        pairs = tuple((s, t) for s in split(a.scenarios) for t in split(a.trajectories))
        seeds = tuple(int(x) for x in split(a.seeds))
        cells = cells_for(split(a.vehicles), pairs, split(a.variants), seeds)
        rows = fly_matrix(cells, a.jobs, simulated=not a.real_time)
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "robustness.json").write_text(json.dumps({"cells": rows}))
    png = heatmap(rows, a.out / "robustness.png")
    print(table_md(rows), file=sys.stderr)
    print(summary_md(rows), file=sys.stderr)
    how = f"judged from {len(a.judge)} files" if a.judge else f"in {time.monotonic() - t0:.0f} s"
    print(f"{len(rows)} flights {how}; heat map {png}", file=sys.stderr)
    if a.json:
        print(json.dumps({"cells": rows}))
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT / "scripts"))
    from benchmarks import robustness

    sys.exit(robustness.main())
