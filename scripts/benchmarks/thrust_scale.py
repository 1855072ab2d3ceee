"""What learning the thrust scale does (``loop.hover_thrust_tau_s``), offline, per vehicle class.

The point mass of ``noise_floor.py`` (each class's lags, mean sample age and noise) with the
realised thrust 1.0x, 0.8x and 1.2x the modelled (the mock's ``hover_lo`` / ``hover_hi``),
flown with the class config and the scale's time constant 0 (off), 2 s (the class configs) and
5 s. Two figures per case, RMS cm: the noisy hover over [8, 16] s (two seeds) and a noise-free
2 m/s^2 side-force step at 8 s over [8, 12] s.

    .venv/bin/python scripts/benchmarks/thrust_scale.py    # the table (~15 s)
"""

import dataclasses
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
for p in (ROOT, ROOT / "scripts" / "benchmarks"):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))

from noise_floor import CLASSES, plant  # noqa: E402
from pointmass import config, fly  # noqa: E402

ERRORS = (1.0, 0.8, 1.2)
TAUS_S = (0.0, 2.0, 5.0)


def _step(t: float, vel: object) -> tuple[float, float, float]:
    return (2.0, 0.0, 0.0) if t > 8.0 else (0.0, 0.0, 0.0)


def figures(name: str, tau_s: float) -> tuple[list[float], list[float]]:
    """(noisy-hover RMS per thrust error, step RMS per thrust error), cm."""
    cfg = config("holder", {"loop.hover_thrust_tau_s": tau_s}, path=ROOT / "configs" / f"{name}.yaml")
    hover, step = [], []
    for err in ERRORS:
        runs = [fly(cfg, plant(name, "both", seed, err), duration_s=16.0).rms(8.0, 16.0) for seed in (1, 2)]
        hover.append(100.0 * statistics.mean(runs))
        quiet = dataclasses.replace(plant(name, "both", 1, err), pos_noise_m=0.0, vel_noise_m_s=0.0)
        step.append(100.0 * fly(cfg, quiet, duration_s=12.0, sigma=_step).rms(8.0, 12.0))
    return hover, step


if __name__ == "__main__":
    cols = " | ".join(f"{e:g}x" for e in ERRORS)
    print(f"| class | tau | hover {cols} | step {cols} |")
    print("|---" * (2 + 2 * len(ERRORS)) + "|")
    for name in CLASSES:
        for tau in TAUS_S:
            hover, step = figures(name, tau)
            cells = " | ".join(f"{x:.2f}" for x in hover + step)
            print(f"| {name} | {tau:g} s | {cells} |", flush=True)
