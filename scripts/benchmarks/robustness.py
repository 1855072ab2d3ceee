"""Robustness matrix: vehicle x scenario x trajectory x variant x seed, flown against the mock.

Each cell is one flight of the live runner against the in-process mock
(``eso_offboard.runner.mockflight.fly_mock``, PX4 personality), scored with the mock's true
state over the second half of the trajectory. No paper-phase alignment. Every flight runs in
simulated time on an event loop of its own (``eso_offboard.clock``): a row depends on its cell
alone, not on the machine's load or on what else was flown (``--real-time``: on the wall clock,
one flight at a time per process).

- vehicles: the bundled profiles ``micro``, ``quad250``, ``racer`` (a stiff 0.5 kg racer, T/W 8,
  8 ms motors), ``quad2kg``, ``hexa8kg``, each flown with its class config ``configs/<class>.yaml``;
- scenarios (mock settings on top of the class profile): ``quiet`` (no disturbance, no sensor
  noise, the class's lag and latency), ``wind`` (constant wind through the drag), ``gusts``
  (Ornstein-Uhlenbeck gusts on the wind), ``payload`` (+25 % mass half-way through the
  trajectory), ``sag`` (thrust falling 15 % over 30 s), ``hover_hi`` / ``hover_lo`` (realised
  thrust 1.2x / 0.8x the modelled: a +-20 % hover-thrust error), ``paper`` (the paper's
  ``tau_d`` scaled by mass / 2 kg), ``latency0`` / ``latency40`` (wind, LOCAL_POSITION_NED 0 /
  40 ms late);
- trajectories: ``hover``, ``figure8`` (4 m x 2 m lemniscate at ~2 m/s peak), ``helix`` (the
  class config's helix);
- mismatch (``MISMATCHES``; ``none`` is the matched cell): the plant is not the one the config
  was made from, the config stays the class's: motor lag x0.5 / x2, latency x0.5 / x1.5, sensor
  noise x2, mass x0.7 / x1.3 with the same motors (the config's hover thrust off by as much), or
  ``neighbour``: the next class's config (``NEIGHBOUR``) flying this class's trajectory;
- variants: ``holder`` (the class config), ``no_eso`` (same controller, no disturbance
  estimate), ``linear`` (the linear ESO with the same input model and measured delay, the
  class's bandwidth), ``cascade`` (the mock's PX4-style position cascade fed position, velocity
  and acceleration of the reference, PX4's default gains), ``cascade_tuned`` (the same with the
  gains ``eso_offboard_sitl.tuning.tuned_params`` gives for the config's class).

Criteria per cell: :func:`verdicts`. Every row carries the ``commit`` and ``dirty`` flag of the
tree it was flown from (:func:`provenance`, taken once per run).

``run(quick)`` returns ``{"cells": [...]}`` (bench.py prints it as one JSON line; each row says its
``clock``) and writes a heat map of the Hölder ESO's RMS over each baseline's
(``bench-out/robustness.png``, or the folder in ``ESO_BENCH_OUT``); ``run(False)`` flies
:func:`full_cells`. ``--quick``: every vehicle, the ``quiet`` hover and the ``gusts`` helix, one
seed, every variant, and two mismatches per class on the gusts helix (``QUICK_MISMATCH``), then
the serial set (:func:`serial_cells`: the 2 kg ``QUICK`` pairs over the mock's serial port at
921600 and 57600 at the rates the rate budget fits, the Hölder ESO and no ESO; rows with
``link``, judged apart by :func:`serial_verdicts`; ``--serial`` flies it alone). Run
directly for a chosen sub-matrix (``--help``), or with ``--judge`` to judge the saved rows of
several runs of one commit together without flying (other seeds); rows of different commits and
a flight present twice are refused.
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

VEHICLES = ("micro", "quad250", "racer", "quad2kg", "hexa8kg")  # by mass
TRAJECTORIES = ("hover", "figure8", "helix")
VARIANTS = ("holder", "no_eso", "linear", "cascade", "cascade_tuned")
BASELINES = VARIANTS[1:]
CASCADES = ("cascade", "cascade_tuned")  # the mock's own controller flies: our loop computes only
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
# Mismatch: the plant is not the one the class config was made from (the config stays the
# class's). Factors on the class profile's motor lag, latency (and its jitter), sensor noise; mass
# with the motors unchanged (the thrust-to-weight falls as the mass grows: the config's hover
# thrust is off by the same factor); or the neighbouring class's config on this plant.
MISMATCHES: dict[str, dict[str, float]] = {
    "none": {},
    "lag_x0.5": {"lag": 0.5},
    "lag_x2": {"lag": 2.0},
    "latency_x0.5": {"latency": 0.5},
    "latency_x1.5": {"latency": 1.5},
    "noise_x2": {"noise": 2.0},
    "mass_x0.7": {"mass": 0.7},
    "mass_x1.3": {"mass": 1.3},
    "neighbour": {},
}
NEIGHBOUR = {
    "micro": "quad250",
    "quad250": "racer",
    "racer": "quad2kg",
    "quad2kg": "hexa8kg",
    "hexa8kg": "quad2kg",
}
MISMATCH_PAIRS = (("quiet", "hover"), ("wind", "hover"), ("gusts", "helix"), ("payload", "figure8"))
QUICK = (("quiet", "hover"), ("gusts", "helix"))
QUICK_MISMATCH = {  # the gusts helix, every mismatch on at least one class
    "micro": ("lag_x2", "neighbour"),
    "quad250": ("latency_x1.5", "mass_x0.7"),
    "racer": ("noise_x2", "lag_x0.5"),
    "quad2kg": ("mass_x1.3", "latency_x0.5"),
    "hexa8kg": ("lag_x2", "neighbour"),
}
QUICK_MISMATCH_VARIANTS = ("holder", "no_eso", "linear")
# Over a serial link (issue 26): the quick matrix's 2 kg cells over the mock's serial port (a
# pty paced as a UART) at each baud, at the rates the rate budget picks for it
# (runner.rate_budget=fit), the Hölder ESO and no ESO. An extra set: its rows carry ``link`` and
# are judged by :func:`serial_verdicts` only, never mixed into the UDP matrix's verdicts.
LINKS = {"udp": None, "serial921600": 921600, "serial57600": 57600}
SERIAL_LINKS = ("serial921600", "serial57600")
SERIAL_VEHICLE = "quad2kg"
SERIAL_VARIANTS = ("holder", "no_eso")
SETTLED_M = 0.002  # the quiet-hover bar (issue 9 point 2)
MISMATCH_RATIO = 1.5  # a mismatch cell's Hölder RMS against its matched cell's
DURATION_S = {"hover": 12.0, "figure8": 16.0, "helix": 16.0}


@dataclasses.dataclass(frozen=True)
class Cell:
    vehicle: str
    scenario: str
    trajectory: str
    variant: str
    seed: int
    mismatch: str = "none"
    link: str = "udp"  # a key of LINKS: UDP, or the mock's serial port at a baud


def cells_for(
    vehicles: tuple[str, ...] = VEHICLES,
    pairs: tuple[tuple[str, str], ...] | None = None,
    variants: tuple[str, ...] = VARIANTS,
    seeds: tuple[int, ...] = (1, 2),
    mismatches: tuple[str, ...] = ("none",),
) -> list[Cell]:
    """Every combination (``pairs``: (scenario, trajectory) pairs, default all of both)."""
    if pairs is None:
        pairs = tuple((s, t) for s in SCENARIOS for t in TRAJECTORIES)
    return [
        Cell(v, s, t, var, seed, mm)
        for v in vehicles
        for mm in mismatches
        for s, t in pairs
        for var in variants
        for seed in seeds
    ]


def full_cells(seeds: tuple[int, ...] = (1, 2)) -> list[Cell]:
    """The whole matrix: every matched cell, and every mismatch on ``MISMATCH_PAIRS``."""
    mm = tuple(m for m in MISMATCHES if m != "none")
    return cells_for(seeds=seeds) + cells_for(pairs=MISMATCH_PAIRS, seeds=seeds, mismatches=mm)


def quick_cells() -> list[Cell]:
    """``--quick``: the ``QUICK`` pairs on every class, and the ``QUICK_MISMATCH`` cells."""
    mm = [
        Cell(v, "gusts", "helix", var, 1, m)
        for v, ms in QUICK_MISMATCH.items()
        for m in ms
        for var in QUICK_MISMATCH_VARIANTS
    ]
    return cells_for(pairs=QUICK, seeds=(1,)) + mm


def serial_cells(seeds: tuple[int, ...] = (1,)) -> list[Cell]:
    """The ``QUICK`` pairs of the 2 kg class over the mock's serial port at each of
    ``SERIAL_LINKS``, the Hölder ESO and no ESO (``bench.py``'s quick run flies them after
    :func:`quick_cells`; ``--serial`` here)."""
    return [
        Cell(SERIAL_VEHICLE, s, t, var, seed, "none", link)
        for link in SERIAL_LINKS
        for s, t in QUICK
        for var in SERIAL_VARIANTS
        for seed in seeds
    ]


def config_class(cell: Cell) -> str:
    """The class whose config (and tuned cascade) flies the cell."""
    return NEIGHBOUR[cell.vehicle] if cell.mismatch == "neighbour" else cell.vehicle


def plant_profile(vehicle: str, mismatch: str = "none") -> Any:
    """The class profile with the mismatch applied (no scenario yet)."""
    from eso_offboard_sitl.profile import load_profile

    prof = load_profile(vehicle)
    mm = MISMATCHES[mismatch]
    if "lag" in mm:
        prof = dataclasses.replace(prof, thrust_time_constant_s=prof.thrust_time_constant_s * mm["lag"])
    if "latency" in mm:
        f = mm["latency"]
        sensor = prof.sensor
        sensor = dataclasses.replace(
            sensor, latency_s=sensor.latency_s * f, latency_jitter_s=sensor.latency_jitter_s * f
        )
        prof = dataclasses.replace(prof, sensor=sensor)
    if "noise" in mm:
        f = mm["noise"]
        sensor = dataclasses.replace(
            prof.sensor, pos_noise_m=prof.sensor.pos_noise_m * f, vel_noise_m_s=prof.sensor.vel_noise_m_s * f
        )
        prof = dataclasses.replace(prof, sensor=sensor)
    if "mass" in mm:  # the same motors: the maximum thrust stays, the hover thrust moves with the mass
        f = mm["mass"]
        prof = dataclasses.replace(prof, mass_kg=prof.mass_kg * f, thrust_to_weight=prof.thrust_to_weight / f)
    return prof


def _profile(cell: Cell) -> Any:
    from eso_offboard_sitl.profile import DisturbanceProfile

    prof = plant_profile(cell.vehicle, cell.mismatch)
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


def _config(cell: Cell, duration_s: float, overrides: dict[str, Any] | None = None) -> Any:
    """The class config (the neighbour's for ``neighbour``, flying this class's trajectory) with
    the cell's settings and ``overrides`` (dotted keys) on top."""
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
    over.update(overrides or {})
    cfg = load_config(ROOT / "configs" / f"{config_class(cell)}.yaml", over)
    if config_class(cell) != cell.vehicle:  # the same trajectory as the matched cell
        own = load_config(ROOT / "configs" / f"{cell.vehicle}.yaml", over)
        cfg = dataclasses.replace(cfg, trajectory=own.trajectory)
    return cfg


def tuned_cascade_params(cell: Cell) -> dict[str, float]:
    """The tuned cascade's autopilot parameters for the class the config was made from (not the
    mismatched plant: the tuning knows what our rule knows). Imported when flown."""
    from eso_offboard_sitl.profile import load_profile
    from eso_offboard_sitl.tuning import tuned_params

    return tuned_params("px4", load_profile(config_class(cell)))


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


async def fly_cell(
    cell: Cell, duration_s: float | None = None, overrides: dict[str, Any] | None = None
) -> dict[str, Any]:
    """One cell's flight on the running loop, as a row (``overrides``: config keys on top of
    the cell's, e.g. a swept bandwidth)."""
    from eso_offboard.runner.mockflight import fly_mock

    dur = duration_s if duration_s is not None else DURATION_S[cell.trajectory]
    params = None
    if cell.variant == "cascade_tuned":
        try:
            params = tuned_cascade_params(cell)
        except ImportError as exc:  # no tuning rule yet: the row says so, the cell gets no verdict
            out = dataclasses.asdict(cell)
            out.update(rms_pos_err_m=None, max_pos_err_m=None, saturated_fraction=None)
            out["error"] = f"no tuned cascade: {exc}"
            return out
    payload = SCENARIOS[cell.scenario].get("payload", 0.0)
    holder: dict[str, dict[str, int]] = {}
    baud = LINKS[cell.link]
    if baud is not None:  # flown at the rates the budget fits to the link, as `run` would with fit
        overrides = {"runner.rate_budget": "fit", **(overrides or {})}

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
        _config(cell, dur, overrides),
        profile=_profile(cell),
        disturbance=None,
        params=params,
        seed=cell.seed,
        setpoint="position" if cell.variant in CASCADES else "attitude",
        align_paper_phase=False,
        during=during,
        serial_baud=baud,
    )
    c = holder.get("c", {"ticks": 0, "saturated": 0})
    sat = None if cell.variant in CASCADES or not c["ticks"] else round(c["saturated"] / c["ticks"], 4)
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
        if cell.variant not in CASCADES:  # the cascade flies on the autopilot: our loop's scale means nothing
            out["thrust_scale"] = round(run.loop.thrust_scale, 3)  # learned (loop.hover_thrust_tau_s)
        out["stalls"] = run.stalls  # the runner's own scheduling stalls (a loaded machine, wall clock)
        if run.loop.ignored:
            out["ignored"] = dict(run.loop.ignored)  # what the loop itself set aside, by reason
    if baud is not None and run is not None:
        rc = run.cfg.runner  # what the budget picked: setpoints / position / attitude / GCS Hz
        out["rates_hz"] = [rc.rate_hz, rc.position_rate_hz, rc.attitude_rate_hz, rc.gcs_rate_hz]
        counters = r.mock.link.counters
        out["serial"] = {k: counters[k] for k in ("bytes_out", "bytes_in", "overflow_out", "overflow_in")}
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


def provenance(root: Path = ROOT) -> dict[str, Any]:
    """``commit`` (``git rev-parse HEAD``) and ``dirty`` (a tracked file differs from it) of the
    tree the flights run from; both None outside a git checkout. Taken once per run, in the
    parent, and stamped on every row."""
    import subprocess

    def git(*args: str) -> str | None:
        try:
            out = subprocess.run(["git", *args], cwd=root, capture_output=True, text=True, timeout=30)
        except (OSError, subprocess.SubprocessError):
            return None
        return out.stdout if out.returncode == 0 else None

    head = git("rev-parse", "HEAD")
    status = git("status", "--porcelain", "--untracked-files=no")
    return {
        "commit": head.strip() if head else None,
        "dirty": None if status is None else bool(status.strip()),
    }


def stamped(rows: list[dict[str, Any]], prov: dict[str, Any]) -> list[dict[str, Any]]:
    """Every row with the run's ``commit`` and ``dirty``."""
    return [{**r, **prov} for r in rows]


# -- verdicts ------------------------------------------------------------------------------
Key = tuple[str, str, str, str, str]  # vehicle, scenario, trajectory, mismatch, variant


def mean_rms(rows: list[dict[str, Any]]) -> dict[Key, float]:
    """Mean RMS over seeds per (vehicle, scenario, trajectory, mismatch, variant) (NaN if a
    flight failed; rows without ``mismatch`` are matched cells)."""
    acc: dict[Key, list[float]] = {}
    for r in rows:
        if r.get("link", "udp") != "udp":  # the serial set: serial_verdicts
            continue
        key = (r["vehicle"], r["scenario"], r["trajectory"], r.get("mismatch", "none"), r["variant"])
        v = r["rms_pos_err_m"]
        acc.setdefault(key, []).append(math.nan if v is None else float(v))
    return {k: sum(v) / len(v) for k, v in acc.items()}


def _finite(x: float | None) -> bool:
    return x is not None and math.isfinite(x)


def verdicts(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per cell, the Hölder ESO against each baseline flown in it (ratios and failed checks).

    Every cell: at most 0.5x no ESO where a disturbance is present (not ``quiet``), below the
    stock and the tuned cascade, at most 1.1x the linear ESO with the same information; the quiet
    hover below 2 mm. Where the Hölder ESO settled below 2 mm the ratios are not judged (noise
    against noise). A mismatch cell: below no ESO (instead of half of it), the other baselines
    as above, and at most ``MISMATCH_RATIO`` x its matched cell (unless both settled). A baseline
    not flown, or whose flight failed, gives no verdict."""
    m = mean_rms(rows)
    out = []
    for (veh, sc, tr, mm, var), h in sorted(m.items()):
        if var != "holder":
            continue
        cell: dict[str, Any] = {
            "vehicle": veh, "scenario": sc, "trajectory": tr, "mismatch": mm, "holder_rms_m": h,
        }  # fmt: skip
        checks = []
        if not math.isfinite(h):
            cell["failed"] = ["holder flight failed"]
            out.append(cell)
            continue
        for base in BASELINES:
            b = m.get((veh, sc, tr, mm, base))
            if not _finite(b):  # not flown, or the flight failed: no verdict
                continue
            assert b is not None
            cell[f"vs_{base}"] = h / b if b > 0 else math.inf
            if h < SETTLED_M:  # settled below the limit-cycle bar: ratios of noise-free zeros mean nothing
                continue
            if base == "no_eso" and sc != "quiet":
                if mm == "none":
                    checks.append(("half of no_eso", h <= 0.5 * b))
                else:
                    checks.append(("below no_eso", h < b))
            if base in CASCADES:
                checks.append((f"below {base}", h < b))
            if base == "linear":
                checks.append(("within 10 % of linear", h <= 1.1 * b))
        if mm != "none":
            h0 = m.get((veh, sc, tr, "none", "holder"))
            if _finite(h0):
                assert h0 is not None
                cell["vs_matched"] = h / h0 if h0 > 0 else math.inf
                if not _settled(h, h0):
                    checks.append((f"within {MISMATCH_RATIO:g}x of matched", h <= MISMATCH_RATIO * h0))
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


def _order(k: tuple[str, str, str]) -> tuple[int, int, int]:
    v, s, mm = k
    return (
        VEHICLES.index(v) if v in VEHICLES else 99,
        list(MISMATCHES).index(mm) if mm in MISMATCHES else 99,
        list(SCENARIOS).index(s) if s in SCENARIOS else 99,
    )


def heatmap(rows: list[dict[str, Any]], path: Path) -> Path | None:
    """Heat map of holder RMS / baseline RMS: one panel per baseline, a row per vehicle,
    scenario and mismatch, a column per trajectory (green: the Hölder ESO better; grey text:
    both < 2 mm)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        log.warning("matplotlib missing: no heat map")
        return None
    m = mean_rms(rows)
    vs = sorted({(v, s, mm) for v, s, _, mm, _ in m}, key=_order)
    trajs = [t for t in TRAJECTORIES if any(k[2] == t for k in m)]
    bases = [b for b in BASELINES if any(k[4] == b and _finite(x) for k, x in m.items())]
    if not vs or not bases or not trajs:
        return None
    fig, axes = plt.subplots(
        1, len(bases), figsize=(2.0 + 2.3 * len(bases), 1.2 + 0.24 * len(vs)), sharey=True, squeeze=False
    )
    im = None
    for ax, b in zip(axes[0], bases, strict=True):
        data, text = [], []
        for v, s, mm in vs:
            drow, trow = [], []
            for t in trajs:
                h, x = m.get((v, s, t, mm, "holder")), m.get((v, s, t, mm, b))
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
    labels = [f"{v} {s}" + ("" if mm == "none" else f" [{mm}]") for v, s, mm in vs]
    axes[0][0].set_yticks(range(len(vs)), labels, fontsize=6)
    fig.suptitle("RMS position error, Hölder ESO over each baseline (green: ESO better)", fontsize=8)
    if im is not None:
        fig.colorbar(im, ax=axes[0].tolist(), label="log2 ratio", shrink=0.5)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def _cell_name(v: dict[str, Any]) -> str:
    mm = v.get("mismatch", "none")
    return f"{v['vehicle']} {v['scenario']} {v['trajectory']}" + ("" if mm == "none" else f" [{mm}]")


def table_md(rows: list[dict[str, Any]]) -> str:
    """A markdown table: mean RMS (cm) per variant and the failed checks, per cell."""
    m = mean_rms(rows)
    lines = [
        "| vehicle | scenario | trajectory | mismatch | " + " | ".join(VARIANTS) + " | fails |",
        "|---|---|---|---|" + "---|" * len(VARIANTS) + "---|",
    ]
    for v in verdicts(rows):
        key = (v["vehicle"], v["scenario"], v["trajectory"], v["mismatch"])
        cm = [m.get((*key, var)) for var in VARIANTS]
        cells = " | ".join("-" if x is None or not math.isfinite(x) else f"{100 * x:.2f}" for x in cm)
        lines.append(f"| {' | '.join(key)} | {cells} | {', '.join(v['failed']) or 'none'} |")
    return "\n".join(lines)


def summary_md(rows: list[dict[str, Any]]) -> str:
    """The matrix as a whole: per baseline the summed RMS, the geometric-mean ratio and how many
    cells the Hölder ESO wins (cells where both settled below 2 mm are not counted), matched and
    mismatch cells apart; saturation; the flights that failed; how many cells pass every check,
    and every cell that does not, with the checks it fails."""
    m = mean_rms(rows)
    lines = []
    for label, matched in (("matched", True), ("mismatch", False)):
        for base in BASELINES:
            both = [
                (h, m.get((v, s, t, mm, base), math.nan))
                for (v, s, t, mm, var), h in m.items()
                if var == "holder" and (mm == "none") == matched
            ]
            pairs = [(h, b) for h, b in both if math.isfinite(h) and math.isfinite(b)]
            if not pairs:
                continue
            judged = [(h, b) for h, b in pairs if not _settled(h, b)]
            logs = [math.log(h / b) for h, b in judged if h > 0.0 and b > 0.0]
            gm = math.exp(sum(logs) / len(logs)) if logs else math.nan
            lines.append(
                f"- {label} vs {base}: {len(pairs)} cells; sum of RMS {sum(h for h, _ in pairs):.2f} m "
                f"(holder) vs {sum(b for _, b in pairs):.2f} m; geometric-mean ratio {gm:.2f}; holder "
                f"lower in {sum(h < b for h, b in judged)} of {len(judged)}"
            )
    holder = [r["saturated_fraction"] for r in rows if r["variant"] == "holder"]
    sat = sorted(x for x in holder if x is not None)
    if sat:
        lines.append(f"- holder saturated fraction: median {sat[len(sat) // 2]:.3f}, max {sat[-1]:.3f}")
    failed = [r for r in rows if r.get("rms_pos_err_m") is None]
    if failed:
        lines.append(f"- flights without a result: {len(failed)}")
        for r in failed[:20]:
            lines.append(f"  - {_cell_name(r)} {r['variant']} seed {r['seed']}: {r.get('error', '?')}")
    v = verdicts(rows)
    bad = [c for c in v if c["failed"]]
    lines.append(f"- cells with every check passed: {len(v) - len(bad)} of {len(v)}")
    for c in bad:
        lines.append(f"  - fails: {_cell_name(c)}: {', '.join(c['failed'])}")
    return "\n".join(lines)


def _link(r: dict[str, Any]) -> str:
    return r.get("link", "udp")


def serial_verdicts(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per serial cell (vehicle, scenario, trajectory, link), the Hölder ESO against no ESO
    flown over the same link at the same budgeted rates, and each variant's RMS against the
    same cell over ``serial921600`` (and over UDP, when flown in the same run). Judged: where a
    disturbance is present (not ``quiet``), the ESO below no ESO; the quiet hover below 2 mm, as
    over UDP. The ratios against 921600 are reported, not judged (what the slower link costs);
    no ratio of two flights that both settled below 2 mm (noise against noise). A flight that
    failed fails its cell."""
    acc: dict[tuple[str, ...], list[float]] = {}
    rates: dict[tuple[str, ...], Any] = {}
    for r in rows:
        key = (r["vehicle"], r["scenario"], r["trajectory"], _link(r), r["variant"])
        v = r["rms_pos_err_m"]
        acc.setdefault(key, []).append(math.nan if v is None else float(v))
        if "rates_hz" in r:
            rates[key[:4]] = r["rates_hz"]
    m = {k: sum(v) / len(v) for k, v in acc.items()}
    out = []
    order = list(LINKS)
    for (veh, sc, tr, link, var), h in sorted(m.items(), key=lambda kv: (*kv[0][:3], order.index(kv[0][3]))):
        if var != "holder" or link == "udp":
            continue
        cell: dict[str, Any] = {
            "vehicle": veh, "scenario": sc, "trajectory": tr, "link": link, "holder_rms_m": h,
            "no_eso_rms_m": m.get((veh, sc, tr, link, "no_eso")), "rates_hz": rates.get((veh, sc, tr, link)),
        }  # fmt: skip
        checks = [("holder flight failed", math.isfinite(h))]
        b = cell["no_eso_rms_m"]
        if _finite(b) and math.isfinite(h):
            if not _settled(h, b):
                cell["vs_no_eso"] = h / b if b > 0 else math.inf
            if sc != "quiet":
                checks.append(("below no_eso", h < b))
        elif b is not None:
            checks.append(("no_eso flight failed", False))
        for var2 in SERIAL_VARIANTS:
            x = m.get((veh, sc, tr, link, var2))
            for ref_link, name in (("serial921600", "vs_921600"), ("udp", "vs_udp")):
                y = m.get((veh, sc, tr, ref_link, var2))
                if ref_link != link and _finite(x) and _finite(y) and not _settled(x, y):
                    assert x is not None and y is not None
                    cell[f"{var2}_{name}"] = x / y if y > 0 else math.inf
        if sc == "quiet" and tr == "hover":
            checks.append(("quiet hover < 2 mm", h < SETTLED_M))
        cell["failed"] = [name for name, ok in checks if not ok]
        out.append(cell)
    return out


def serial_md(rows: list[dict[str, Any]]) -> str:
    """The serial set as a markdown table: per cell and link the rates flown (setpoints /
    position / attitude / GCS Hz), each variant's RMS (cm), the ratios, the failed checks."""
    lines = [
        "| cell | link | rates (Hz) | holder | no_eso | holder / no_eso | holder vs 921600 | "
        "no_eso vs 921600 | holder vs udp | fails |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]

    def cm(x: float | None) -> str:
        return "-" if not _finite(x) else f"{100 * x:.2f}"  # type: ignore[operator]

    def ratio(x: float | None) -> str:
        return "-" if not _finite(x) else f"{x:.2f}"

    for v in serial_verdicts(rows):
        rates = "/".join(f"{x:g}" for x in v["rates_hz"]) if v["rates_hz"] else "-"
        lines.append(
            f"| {v['vehicle']} {v['scenario']} {v['trajectory']} | {v['link']} | {rates} | "
            f"{cm(v['holder_rms_m'])} | {cm(v['no_eso_rms_m'])} | {ratio(v.get('vs_no_eso'))} | "
            f"{ratio(v.get('holder_vs_921600'))} | {ratio(v.get('no_eso_vs_921600'))} | "
            f"{ratio(v.get('holder_vs_udp'))} | {', '.join(v['failed']) or 'none'} |"
        )
    return "\n".join(lines)


def report(rows: list[dict[str, Any]], out_dir: Path) -> Path | None:
    """Print the UDP matrix's table and summary (the serial set's rows apart, in their own
    table) and write its heat map; return the heat map's path."""
    udp = [r for r in rows if _link(r) == "udp"]
    serial = [r for r in rows if _link(r) != "udp"]
    png = heatmap(udp, out_dir / "robustness.png") if udp else None
    if udp:
        print(table_md(udp), file=sys.stderr)
        print(summary_md(udp), file=sys.stderr)
    if serial:
        print("\nover the mock's serial port (rates from the rate budget):", file=sys.stderr)
        print(serial_md(rows), file=sys.stderr)
        bad = [v for v in serial_verdicts(rows) if v["failed"]]
        print(f"- serial cells with every check passed: {len(serial_verdicts(rows)) - len(bad)} of "
              f"{len(serial_verdicts(rows))}", file=sys.stderr)  # fmt: skip
    return png


def run(quick: bool) -> dict[str, Any]:
    if getattr(sys.modules.get("benchmarks.robustness"), "run", None) is not run:
        # loaded from its file (bench.py): the worker processes need an importable module
        if str(ROOT / "scripts") not in sys.path:
            sys.path.insert(0, str(ROOT / "scripts"))
        import importlib

        return importlib.import_module("benchmarks.robustness").run(quick)
    cells = quick_cells() + serial_cells() if quick else full_cells()
    prov = provenance()
    t0 = time.monotonic()
    rows = stamped(fly_matrix(cells, jobs=int(os.environ.get("ESO_BENCH_JOBS", "2"))), prov)
    out_dir = Path(os.environ.get("ESO_BENCH_OUT", "bench-out"))
    png = report(rows, out_dir)
    print(
        f"robustness: {len(rows)} flights in {time.monotonic() - t0:.0f} s at {prov['commit']}"
        f"{' (dirty)' if prov['dirty'] else ''}; heat map {png}",
        file=sys.stderr,
    )
    return {"cells": rows}


FLIGHT = ("vehicle", "scenario", "trajectory", "mismatch", "variant", "seed", "link")
FLIGHT_DEFAULTS = {"mismatch": "none", "link": "udp"}  # rows saved before the field existed


def saved_rows(paths: list[Path]) -> list[dict[str, Any]]:
    """The rows of several ``robustness.json`` files, to judge together (other seeds of the
    same commit). Refused (``ValueError``): a file that is not a run; rows of more than one
    commit (a figure is one commit's, never spliced); a flight (vehicle, scenario, trajectory,
    mismatch, variant, seed) in more than one row, which would count twice in a cell's mean or
    silently replace another."""
    rows: list[dict[str, Any]] = []
    seen: dict[tuple[Any, ...], Path] = {}
    commits: dict[Path, set[str]] = {}
    for path in paths:
        try:
            cells = json.loads(path.read_text())["cells"]
            flights = [
                (tuple(c.get(k, FLIGHT_DEFAULTS[k]) if k in FLIGHT_DEFAULTS else c[k] for k in FLIGHT), c)
                for c in cells
            ]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise ValueError(f"{path}: not a robustness.json ({{'cells': [...]}}): {exc}") from exc
        for key, c in flights:
            if key in seen:
                where = f"{seen[key]} and {path}" if seen[key] != path else f"{path} twice"
                raise ValueError(
                    f"flight {dict(zip(FLIGHT, key, strict=True))} is in {where}: a flight counts once; "
                    "judge one of them"
                )
            seen[key] = path
            commits.setdefault(path, set()).add(
                f"{c.get('commit') or 'no commit'}{' (dirty)' if c.get('dirty') else ''}"
            )
            rows.append(c)
    if len({r.get("commit") for r in rows}) > 1:
        named = "; ".join(f"{p}: {', '.join(sorted(cs))}" for p, cs in commits.items())
        raise ValueError(f"rows of different commits ({named}): judge one commit's runs together")
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--vehicles", default=",".join(VEHICLES))
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument("--trajectories", default=",".join(TRAJECTORIES))
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument(
        "--mismatches", default="none", help=f"comma-separated, of {', '.join(MISMATCHES)} (default none)"
    )
    ap.add_argument("--seeds", default="1,2")
    ap.add_argument(
        "--full",
        action="store_true",
        help="the whole matrix as bench.py flies it (every matched cell, every mismatch on "
        "MISMATCH_PAIRS; --seeds applies, the other selections do not)",
    )
    ap.add_argument(
        "--serial",
        action="store_true",
        help="fly the serial set instead (serial_cells: the 2 kg quiet hover and gusts helix over the "
        "mock's serial port at 921600 and 57600, holder and no_eso) and the same cells over UDP beside it; "
        "--seeds applies",
    )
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
        help="fly nothing: judge earlier runs' robustness.json together (other seeds of one commit; "
        "rows of different commits, or the same flight twice, are refused)",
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
        seeds = tuple(int(x) for x in split(a.seeds))
        if a.serial:
            cells = cells_for((SERIAL_VEHICLE,), QUICK, SERIAL_VARIANTS, seeds) + serial_cells(seeds)
        elif a.full:
            cells = full_cells(seeds)
        else:
            unknown = [x for x in split(a.mismatches) if x not in MISMATCHES]
            if unknown:
                print(
                    f"robustness: unknown mismatch {unknown} (known: {', '.join(MISMATCHES)})",
                    file=sys.stderr,
                )
                return 2
            pairs = tuple((s, t) for s in split(a.scenarios) for t in split(a.trajectories))
            cells = cells_for(split(a.vehicles), pairs, split(a.variants), seeds, split(a.mismatches))
        prov = provenance()
        rows = stamped(fly_matrix(cells, a.jobs, simulated=not a.real_time), prov)
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "robustness.json").write_text(json.dumps({"cells": rows}))
    png = report(rows, a.out)
    how = f"judged from {len(a.judge)} files" if a.judge else f"in {time.monotonic() - t0:.0f} s"
    print(f"{len(rows)} flights {how}; heat map {png}", file=sys.stderr)
    if a.json:
        print(json.dumps({"cells": rows}))
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT / "scripts"))
    from benchmarks import robustness

    sys.exit(robustness.main())
