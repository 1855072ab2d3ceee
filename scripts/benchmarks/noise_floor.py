"""Where the noise floor of a hover comes from: position vs velocity noise, per observer, offline.

The point mass of ``pointmass.py`` with each vehicle class's motor lag, attitude lag, mean sample
age and sensor noise (``eso_offboard_sitl/profiles/<class>.yaml``), hovering with no disturbance, flown with
the class config (``configs/<class>.yaml``) and four observers: none (the controller alone), the
linear ESO, the Hölder ESO with the measured velocity, and the Hölder ESO with the velocity blend
(``loop.velocity_blend_rad_s``, the class default). Noise cases: position only, velocity only,
both, and both with the realised thrust 0.8x the modelled (``hover_lo``). RMS |position error|
over [8, 16] s, mean of two seeds.

    .venv/bin/python scripts/benchmarks/noise_floor.py                 # the table (~15 s)
    .venv/bin/python scripts/benchmarks/noise_floor.py --sweep 2,5,12  # Hölder RMS per crossover
    .venv/bin/python scripts/benchmarks/noise_floor.py --reset 0.3     # a 0.3 m position reset
"""

import statistics
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
for p in (ROOT, ROOT / "scripts" / "benchmarks"):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))

from pointmass import PointMass, config, fly  # noqa: E402

from eso_offboard.samples import PositionSample  # noqa: E402
from eso_offboard_sitl.profile import load_profile  # noqa: E402

CLASSES = ("micro", "quad250", "quad2kg", "hexa8kg")
VARIANTS: dict[str, tuple[str, dict[str, Any]]] = {
    "none": ("none", {}),
    "linear": ("linear", {}),
    "holder_measured_vel": ("holder", {"loop.velocity_blend_rad_s": 0.0}),
    "holder": ("holder", {}),
}
CASES = ("pos", "vel", "both", "both_hover_lo")


def plant(name: str, case: str, seed: int, thrust_error: float = 1.0) -> PointMass:
    """The class's point mass with the noise of ``case``; the realised thrust ``thrust_error``
    times the modelled (0.8 for ``both_hover_lo``)."""
    prof = load_profile(name)
    s = prof.sensor
    age = s.latency_s + 0.5 * s.latency_jitter_s
    return PointMass(
        tau_m_s=prof.thrust_time_constant_s,
        tau_att_s=prof.attitude_time_constant_s,
        delay_samples=age * s.rate_hz,
        tw=prof.thrust_to_weight * (0.8 if case == "both_hover_lo" else thrust_error),
        sample_hz=s.rate_hz,
        pos_noise_m=0.0 if case == "vel" else s.pos_noise_m,
        vel_noise_m_s=0.0 if case == "pos" else s.vel_noise_m_s,
        seed=seed,
    )


def rms_cm(name: str, case: str, variant: str, seeds: tuple[int, ...]) -> float:
    kind, over = VARIANTS[variant]
    cfg = config(kind, over, path=ROOT / "configs" / f"{name}.yaml")
    vals = [fly(cfg, plant(name, case, seed), duration_s=16.0).rms(8.0, 16.0) for seed in seeds]
    return 100.0 * statistics.mean(vals)


def run(quick: bool) -> dict[str, float]:
    seeds = (0,) if quick else (0, 1)
    figures: dict[str, float] = {}
    for name in CLASSES:
        for case in CASES:
            for variant in VARIANTS:
                figures[f"nf_{name}_{case}_{variant}_rms_cm"] = round(rms_cm(name, case, variant, seeds), 3)
    return figures


def sweep(crossovers_rad_s: list[float]) -> None:
    """The Hölder ESO's RMS with each blend crossover, noisy hover (``both``, ``both_hover_lo``)."""
    print("| class | noise | " + " | ".join(f"{w:g} rad/s" for w in crossovers_rad_s) + " |")
    print("|---" * (len(crossovers_rad_s) + 2) + "|")
    for name in CLASSES:
        for case in ("both", "both_hover_lo"):
            cells = []
            for w in crossovers_rad_s:
                VARIANTS["sweep"] = ("holder", {"loop.velocity_blend_rad_s": w})
                cells.append(f"{rms_cm(name, case, 'sweep', (0, 1)):.3f}")
            print(f"| {name} | {case} | " + " | ".join(cells) + " |")


def position_reset(step_m: float) -> None:
    """Saturated ticks after the measured position steps by ``step_m`` (an estimator reset) at
    8 s in a noise-free 2 kg hover, per observer."""
    import pointmass

    def stepped(time_boot_ms: int, pos: Any, vel: Any) -> PositionSample:
        if time_boot_ms >= 8000:
            pos = (pos[0] + step_m, pos[1], pos[2])
        return PositionSample(time_boot_ms, pos, vel)

    pointmass.PositionSample = stepped  # type: ignore[assignment,misc]
    try:
        for variant, (kind, over) in VARIANTS.items():
            cfg = config(kind, over, path=ROOT / "configs" / "quad2kg.yaml")
            f = fly(cfg, PointMass(tau_m_s=0.05, tau_att_s=0.1, delay_samples=1.25), duration_s=14.0)
            print(f"{variant}: {f.saturated} saturated ticks of {f.ticks}")
    finally:
        pointmass.PositionSample = PositionSample  # type: ignore[misc]


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--reset":
        position_reset(float(sys.argv[2]))
        sys.exit(0)
    if len(sys.argv) == 3 and sys.argv[1] == "--sweep":
        sweep([float(x) for x in sys.argv[2].split(",")])
        sys.exit(0)
    fig = run(quick=False)
    print("| class | noise | " + " | ".join(VARIANTS) + " |")
    print("|---" * (len(VARIANTS) + 2) + "|")
    for name in CLASSES:
        for case in CASES:
            row = " | ".join(f"{fig[f'nf_{name}_{case}_{v}_rms_cm']:.2f}" for v in VARIANTS)
            print(f"| {name} | {case} | {row} |")
