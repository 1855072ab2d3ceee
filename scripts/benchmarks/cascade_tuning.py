"""The mock autopilots' own position controllers, stock and tuned, on every vehicle class.

Each flight is the ``cascade`` cell of the robustness matrix: the live runner streams the class
config's reference as SET_POSITION_TARGET_LOCAL_NED (position, velocity, acceleration) and the
mock's own controller flies it (PX4 ``PositionControl`` in OFFBOARD, ArduCopter
``AC_PosControl`` in GUIDED), scored on the mock's true state over the second half of the
trajectory, in simulated time. Rows: class x scenario/trajectory x personality x gains
(``stock``: the autopilot's defaults; ``tuned``: ``eso_offboard_sitl.tuning.tuned_params``).

Run: ``.venv/bin/python scripts/benchmarks/cascade_tuning.py`` (``--help`` for a sub-set,
``--json`` for the rows, ``--set NAME=VALUE`` to fly other gains on top of the tuned ones).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

# the classes that have a config (the racer's arrives with its own change)
CLASSES = ("micro", "quad250", "quad2kg", "hexa8kg", "racer")
VEHICLES = tuple(v for v in CLASSES if (ROOT / "configs" / f"{v}.yaml").is_file())
AUTOPILOTS = ("px4", "ardupilot")
GAINS = ("stock", "tuned")
# scenario -> (disturbance on top of the class profile, sensor noise on)
SCENARIOS: dict[str, tuple[dict[str, Any], bool]] = {
    "quiet": ({}, False),
    "gusts": (
        {"wind_ned_m_s": (2.0, -1.0, 0.0), "wind_gust_std_m_s": 1.5, "wind_gust_time_constant_s": 2.0},
        True,
    ),
    "paper": ({"paper": True}, True),
}
PAIRS = (("quiet", "hover"), ("gusts", "hover"), ("gusts", "helix"), ("paper", "helix"))
DURATION_S = {"hover": 12.0, "helix": 16.0}


@dataclasses.dataclass(frozen=True)
class Flight:
    vehicle: str
    scenario: str
    trajectory: str
    autopilot: str
    gains: str
    seed: int = 1
    extra: tuple[tuple[str, float], ...] = ()
    beta: float | None = None  # a factor on the rule's bandwidths (None: 1)
    int_ratio: float | None = None  # the rule's integrator ratio (None: its default)


def _profile(f: Flight) -> Any:
    from eso_offboard_sitl.profile import DisturbanceProfile, load_profile

    prof = load_profile(f.vehicle)
    dist, noise = SCENARIOS[f.scenario]
    dist = dict(dist)
    if dist.get("paper"):
        dist["paper_scale"] = prof.mass_kg / 2.0
    sensor = prof.sensor
    if not noise:
        sensor = dataclasses.replace(sensor, pos_noise_m=0.0, vel_noise_m_s=0.0)
    return dataclasses.replace(prof, sensor=sensor, disturbance=DisturbanceProfile(**dist))


def _config(f: Flight) -> Any:
    from eso_offboard.config import load_config

    over: dict[str, Any] = {
        "supervisor.engage": "auto",
        "supervisor.auto_arm": True,
        "supervisor.duration_s": DURATION_S[f.trajectory],
    }
    if f.trajectory == "hover":
        over["trajectory.kind"] = "hover"
    return load_config(ROOT / "configs" / f"{f.vehicle}.yaml", over)


def params_for(f: Flight) -> dict[str, float]:
    from eso_offboard_sitl.profile import load_profile
    from eso_offboard_sitl.tuning import tuned_params

    if f.gains == "stock":
        return dict(f.extra)
    kw = {k: v for k, v in (("beta", f.beta), ("int_ratio", f.int_ratio)) if v is not None}
    return {**tuned_params(f.autopilot, load_profile(f.vehicle), **kw), **dict(f.extra)}


async def fly(f: Flight) -> dict[str, Any]:
    from eso_offboard.runner.mockflight import fly_mock

    r = await fly_mock(
        _config(f),
        autopilot=f.autopilot,
        profile=_profile(f),
        disturbance=None,
        params=params_for(f),
        seed=f.seed,
        setpoint="position",
        align_paper_phase=False,
    )
    ok = r.exit_code == 0 and len(r.errors) > 50
    row = dataclasses.asdict(f)
    row.pop("extra")
    row.pop("beta")
    row.pop("int_ratio")
    row["rms_pos_err_m"] = round(r.rms_pos_err_m, 5) if ok else None
    row["max_pos_err_m"] = round(r.max_pos_err_m, 5) if ok else None
    if not ok:
        row["error"] = f"exit {r.exit_code}: {r.messages[-2:]}"
    return row


def fly_one(f: Flight) -> dict[str, Any]:
    import logging

    from eso_offboard.clock import run_simulated

    logging.basicConfig(level=logging.ERROR)
    return run_simulated(fly(f))


def table(rows: list[dict[str, Any]]) -> str:
    def cm(v: float | None) -> str:
        return "fail" if v is None else f"{100 * v:.1f}"

    keys = sorted(
        {(r["vehicle"], r["scenario"], r["trajectory"]) for r in rows},
        key=lambda k: (
            VEHICLES.index(k[0]) if k[0] in VEHICLES else 99,
            [p[:2] for p in PAIRS].index(k[1:]) if k[1:] in PAIRS else 99,
        ),
    )
    by = {(r["vehicle"], r["scenario"], r["trajectory"], r["autopilot"], r["gains"]): r for r in rows}
    cols = [(a, g) for a in AUTOPILOTS for g in GAINS if any(k[3:] == (a, g) for k in by)]
    head = "| vehicle | scenario | trajectory | " + " | ".join(f"{a} {g} (cm)" for a, g in cols) + " |"
    out = [head, "|" + "---|" * (3 + len(cols))]
    for k in keys:
        cells = [cm(by[(*k, a, g)]["rms_pos_err_m"]) if (*k, a, g) in by else "-" for a, g in cols]
        out.append(f"| {k[0]} | {k[1]} | {k[2]} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--vehicles", default=",".join(VEHICLES))
    ap.add_argument("--autopilots", default=",".join(AUTOPILOTS))
    ap.add_argument("--gains", default=",".join(GAINS))
    ap.add_argument("--pairs", default=",".join(f"{s}/{t}" for s, t in PAIRS), help="scenario/trajectory,...")
    ap.add_argument("--seeds", default="1")
    ap.add_argument("--set", action="append", default=[], help="NAME=VALUE on top of the gains")
    ap.add_argument("--beta", type=float, default=None, help="a factor on the rule's bandwidths")
    ap.add_argument("--int-ratio", type=float, default=None, help="the rule's integrator ratio")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    extra = tuple((k, float(v)) for k, v in (s.split("=", 1) for s in a.set))
    pairs = [tuple(p.split("/")) for p in a.pairs.split(",")]
    flights = [
        Flight(v, s, t, ap_, g, int(seed), extra, a.beta, a.int_ratio)
        for v in a.vehicles.split(",")
        for s, t in pairs
        for ap_ in a.autopilots.split(",")
        for g in a.gains.split(",")
        for seed in a.seeds.split(",")
    ]
    t0 = time.monotonic()
    import eso_offboard.runner.mockflight  # noqa: F401 - before the pool forks
    import eso_offboard_sitl.vehicle  # noqa: F401

    if a.jobs <= 1:
        rows = [fly_one(f) for f in flights]
    else:
        with ProcessPoolExecutor(max_workers=a.jobs) as pool:
            rows = list(pool.map(fly_one, flights))
    if len(a.seeds.split(",")) > 1:  # mean square over the seeds
        merged: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
        for r in rows:
            merged.setdefault(
                (r["vehicle"], r["scenario"], r["trajectory"], r["autopilot"], r["gains"]), []
            ).append(r)
        rows = []
        for group in merged.values():
            vals = [g["rms_pos_err_m"] for g in group]
            r = dict(group[0])
            r["rms_pos_err_m"] = None if None in vals else math.sqrt(sum(v * v for v in vals) / len(vals))
            rows.append(r)
    if a.json:
        print(json.dumps(rows))
    print(table(rows))
    print(f"\n{len(flights)} flights in {time.monotonic() - t0:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
