"""``eso-offboard calibrate`` where the truth is known, and on the real logs.

Default: every log under ``/work/shared/data/logs`` (or the folders given) calibrated one at a
time; prints per log what each estimate found (value +- uncertainty) or why it was refused.
The ArduCopter SITL logs (``ardupilot_sitl/``) have a known vehicle: 3 kg quad, hover throttle
about 0.364 observed in a level hover (their README).

``--mock``: logs flown on the mock in simulated time with profiles whose numbers are known
(:data:`PROFILES`: several classes and a 2 kg quad with non-default lag, latency, noise and
mass), a hover and a few steps each (:func:`record`), calibrated, each estimate against the
profile's truth (hover thrust 2 %, lag and latency 20 %, noise 25 %), then the helix flown on
that profile with the calibrated config and with the config the rule makes from the profile
itself (:func:`truth_config`): RMS error (cm) and their ratio (bar: within 10 %).

    .venv/bin/python scripts/benchmarks/calibrate_real_logs.py [DIR ...]
    .venv/bin/python scripts/benchmarks/calibrate_real_logs.py --mock [--profiles a,b]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import tempfile
from importlib import resources
from pathlib import Path
from typing import Any

from eso_offboard.calibrate.estimate import Calibration, calibrate
from eso_offboard.calibrate.rule import RuleInputs, rule_inputs, vehicle_mapping
from eso_offboard.commands.calibrate import load_series
from eso_offboard.config import BUNDLED, Config, load_config, yaml_load

LOGS = Path("/work/shared/data/logs")
TOLERANCE = {"hover_thrust": 0.02, "thrust_lag": 0.20, "attitude_lag": 0.20, "latency": 0.20,
             "pos_noise": 0.25, "vel_noise": 0.25}  # fmt: skip
STEPS = {
    "trajectory.kind": "waypoints",
    # a 4.5 s hover, then up, down, and three steps (the vertical ones excite the thrust lag)
    "trajectory.points_ned_m": [
        [0, 0, 0],
        [0, 0, 0],
        [0, 0, 0],
        [0, 0, -1],
        [0, 0, 0],
        [1.5, 0, -1],
        [1.5, 1.5, 0],
        [0, 0, -1],
        [0, 0, 0],
    ],
    "trajectory.hold_s": 1.5,
    "trajectory.max_speed_m_s": 2.0,
    "trajectory.max_accel_m_s2": 4.0,
}
FLY = {"supervisor.engage": "auto", "supervisor.auto_arm": True}


def _profiles() -> dict[str, tuple[str, Any]]:
    """name -> (class config it starts from, the mock profile)."""
    from eso_offboard_sitl.profile import load_profile

    q = load_profile("quad2kg")
    odd = dataclasses.replace(
        q,
        name="quad2kg_odd",
        mass_kg=2.6,  # 30 % heavier on the same motors
        thrust_to_weight=q.thrust_to_weight / 1.3,
        thrust_time_constant_s=0.1,
        attitude_time_constant_s=0.15,
        sensor=dataclasses.replace(q.sensor, latency_s=0.04, latency_jitter_s=0.01, pos_noise_m=0.015,
                                   vel_noise_m_s=0.08),
    )  # fmt: skip
    return {
        "quad2kg": ("quad2kg", q),
        "hexa8kg": ("hexa8kg", load_profile("hexa8kg")),
        "quad250": ("quad250", load_profile("quad250")),
        "micro": ("micro", load_profile("micro")),
        "quad2kg_odd": ("quad2kg", odd),
    }


PROFILES = tuple(_profiles())


def truth(prof: Any) -> dict[str, float]:
    """The numbers the estimates are judged against (the mean age: latency + jitter / 2)."""
    return {
        "hover_thrust": 1.0 / prof.thrust_to_weight,
        "thrust_lag": prof.thrust_time_constant_s,
        "attitude_lag": prof.attitude_time_constant_s,
        "latency": prof.sensor.latency_s + 0.5 * prof.sensor.latency_jitter_s,
        "pos_noise": prof.sensor.pos_noise_m,
        "vel_noise": prof.sensor.vel_noise_m_s,
        "mass": prof.mass_kg,
    }


def _class_yaml(name: str) -> dict[str, Any]:
    return yaml_load((resources.files(BUNDLED) / f"{name}.yaml").read_text(encoding="utf-8"))


def _config(mapping: dict[str, Any], over: dict[str, Any] | None = None) -> Config:
    """The config a YAML mapping stands for, with dotted ``over`` rides on top (as loaded from a
    file: the calibrated file is what the runner loads)."""
    import yaml

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "vehicle.yaml"
        path.write_text(yaml.safe_dump(mapping), encoding="utf-8")
        return load_config(path, over)


def truth_config(class_name: str, prof: Any) -> dict[str, Any]:
    """The config the rule makes from the profile's own numbers (the class config of that
    profile)."""
    t = truth(prof)
    inputs = RuleInputs(
        motor_lag_s=(t["thrust_lag"], "profile"), latency_s=(t["latency"], "profile"),
        period_s=(1.0 / prof.sensor.rate_hz, "profile"), pos_noise_m=(t["pos_noise"], "profile"),
        vel_noise_m_s=(t["vel_noise"], "profile"), attitude_lag_s=(t["attitude_lag"], "profile"),
        hover_thrust=(t["hover_thrust"], "profile"), mass_kg=(t["mass"], "profile"),
    )  # fmt: skip
    return vehicle_mapping(_class_yaml(class_name), load_config(class_name), inputs, class_name)


def calibrated_config(class_name: str, cal: Calibration, mass_kg: float) -> dict[str, Any]:
    """The calibrated config (the mass given: the mock's logs carry no mass parameter)."""
    base = load_config(class_name)
    inputs = dataclasses.replace(rule_inputs(cal, base), mass_kg=(mass_kg, "given"))
    return vehicle_mapping(_class_yaml(class_name), base, inputs, class_name)


def record(
    cfg: dict[str, Any],
    prof: Any,
    out: Path,
    seed: int = 1,
    duration_s: float = 22.0,
    disturbance: Any = "none",
) -> Path:
    """A hover and a few steps flown on the mock in simulated time (in still air unless
    ``disturbance`` says otherwise, as ``fly_mock`` takes it); the runner's flight.tlog."""
    from eso_offboard.clock import run_simulated
    from eso_offboard.runner.mockflight import fly_mock

    c = _config(cfg, {**STEPS, **FLY, "supervisor.duration_s": duration_s})
    r = run_simulated(fly_mock(c, profile=prof, disturbance=disturbance, record_dir=out, seed=seed,
                               align_paper_phase=False))  # fmt: skip
    if r.exit_code != 0:
        raise RuntimeError(f"recording flight on {prof.name} ended with {r.exit_code}: {r.messages[-3:]}")
    return out / "flight.tlog"


def fly_rms(cfg: dict[str, Any], prof: Any, seed: int = 2, duration_s: float = 16.0) -> float:
    """RMS error (m) of the helix on ``prof`` under a constant force and gusts scaled by mass."""
    from eso_offboard.clock import run_simulated
    from eso_offboard.runner.mockflight import fly_mock

    m = prof.mass_kg
    dist = {"constant_n": [1.0 * m, -0.7 * m, 0.0], "gust_std_n": 0.5 * m}
    c = _config(cfg, {**FLY, "trajectory.kind": "helix", "supervisor.duration_s": duration_s})
    r = run_simulated(fly_mock(c, profile=prof, disturbance=dist, seed=seed, align_paper_phase=False))
    return r.rms_pos_err_m


def validate(name: str, workdir: Path) -> dict[str, Any]:
    """One row of the ``--mock`` table."""
    class_name, prof = _profiles()[name]
    tcfg = truth_config(class_name, prof)
    tlog = record(tcfg, prof, workdir / name)
    cal = calibrate(load_series(tlog))
    t = truth(prof)
    row: dict[str, Any] = {"profile": name}
    for key, tol in TOLERANCE.items():
        e = getattr(cal, key)
        err = (e.value - t[key]) / t[key] if e.ok else math.nan
        row[key] = (e.value, t[key], err, abs(err) <= tol)
    ccfg = calibrated_config(class_name, cal, prof.mass_kg)
    row["rms_cal"], row["rms_truth"] = fly_rms(ccfg, prof), fly_rms(tcfg, prof)
    return row


def _mock(names: list[str]) -> int:
    bad = 0
    with tempfile.TemporaryDirectory() as tmp:
        print("profile       " + "  ".join(f"{k:>22}" for k in TOLERANCE) + "   helix cm cal/truth")
        for name in names:
            row = validate(name, Path(tmp))
            cells = []
            for key in TOLERANCE:
                v, tv, err, ok = row[key]
                bad += not ok
                cells.append(f"{v:.4g}/{tv:.4g} {100 * err:+.0f}%{'' if ok else '!'}".rjust(22))
            ratio = row["rms_cal"] / row["rms_truth"]
            bad += not ratio <= 1.10
            print(f"{name:<13} " + "  ".join(cells)
                  + f"   {100 * row['rms_cal']:.2f}/{100 * row['rms_truth']:.2f} ({ratio:.2f})")  # fmt: skip
    return 1 if bad else 0


COLUMNS = ("hover_thrust", "thrust_lag", "attitude_lag", "latency", "latency_jitter", "rate", "pos_noise",
           "vel_noise", "mass")  # fmt: skip


def _real(dirs: list[Path]) -> int:
    """One row per log: each estimate (value +- uncertainty) or a footnote with the refusal."""
    logs = sorted(p for d in dirs for p in d.rglob("*") if p.suffix.lower() in (".tlog", ".bin", ".ulg"))
    reasons: dict[str, int] = {}
    rows = []
    for path in logs:
        name = str(path.relative_to(dirs[0])) if path.is_relative_to(dirs[0]) else str(path)
        try:
            cal = calibrate(load_series(path))
        except Exception as err:  # noqa: BLE001 - a table of what each log gives
            rows.append([name] + [f"unreadable: {err}"])
            continue
        cells = [name]
        for key in COLUMNS:
            e = getattr(cal, key)
            if e.ok:
                cells.append(f"{e.value:.4g}+-{e.uncertainty:.2g}")
            else:
                n = reasons.setdefault(e.refused, len(reasons) + 1)
                cells.append(f"refused [{n}]")
        rows.append(cells)
    widths = [
        max(len(r[i]) if i < len(r) else 0 for r in rows + [["log", *COLUMNS]])
        for i in range(len(COLUMNS) + 1)
    ]
    for r in [["log", *COLUMNS], *rows]:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=False)))
    for text, n in reasons.items():
        print(f"[{n}] {text}")
    print("known: ardupilot_sitl/ is a 3 kg quad (no mass parameter in its logs), hover throttle ~0.364 "
          "observed, no motor lag in SITL's motor model (a 7 ms slew limit)")  # fmt: skip
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dirs", nargs="*", type=Path, default=[LOGS])
    ap.add_argument("--mock", action="store_true", help="the truth-known mock flights instead")
    ap.add_argument("--profiles", default=",".join(PROFILES))
    args = ap.parse_args(argv)
    if args.mock:
        return _mock(args.profiles.split(","))
    return _real(args.dirs)


if __name__ == "__main__":
    sys.exit(main())
