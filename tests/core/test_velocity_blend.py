"""The velocity blend: exact on consistent measurements, quieter at low frequency on noisy ones."""

from __future__ import annotations

import math
import random

import pytest

from eso_offboard.core.params import ParamError
from eso_offboard.core.velocity_blend import VelocityBlend, crossover_for_noise


def test_crossover_is_the_noise_ratio() -> None:
    assert crossover_for_noise(0.01, 0.05) == pytest.approx(5.0)
    assert crossover_for_noise(0.0, 0.05) == 0.0
    with pytest.raises(ParamError):
        crossover_for_noise(-1.0, 0.05)
    with pytest.raises(ParamError):
        VelocityBlend(math.nan)


def test_constant_acceleration_passes_unchanged() -> None:
    blend, dt, acc = VelocityBlend(5.0), 0.02, (1.5, -2.0, 0.7)
    for k in range(200):
        t = k * dt
        pos = tuple(0.3 + 0.5 * a * t * t for a in acc)
        vel = tuple(a * t for a in acc)
        out = blend.blend(0.0 if k == 0 else dt, pos, vel)  # type: ignore[arg-type]
        assert out == pytest.approx(vel, abs=1e-9)


def test_no_crossover_is_the_measurement() -> None:
    blend = VelocityBlend(0.0)
    v = (1.0, 2.0, 3.0)
    blend.blend(0.0, (0.0, 0.0, 0.0), v)
    assert blend.blend(0.02, (5.0, 5.0, 5.0), v) is v


def _drift_rms(series: list[float], dt: float) -> float:
    """RMS of the running integral: how far a velocity error moves a position (its low band)."""
    acc, sq = 0.0, 0.0
    for x in series:
        acc += x * dt
        sq += acc * acc
    return math.sqrt(sq / len(series))


def test_white_velocity_noise_is_removed_below_the_crossover() -> None:
    """Hovering with 1 cm / 5 cm/s white noise for 300 s: the integral of the measured
    velocity's error wanders off (a random walk), the blended one's stays near the position
    noise, because below the 5 rad/s crossover the blend is the position's derivative."""
    rng, dt = random.Random(3), 0.02
    blend = VelocityBlend(crossover_for_noise(0.01, 0.05))
    raw, fused, restarts = [], [], 0
    for k in range(15_000):
        p = (rng.gauss(0.0, 0.01), 0.0, 0.0)
        v = (rng.gauss(0.0, 0.05), 0.0, 0.0)
        out = blend.blend(0.0 if k == 0 else dt, p, v)
        restarts += k > 0 and out is v
        raw.append(v[0])
        fused.append(out[0])
    assert restarts == 0  # the noise never looks like a position step
    assert _drift_rms(fused, dt) < 0.3 * _drift_rms(raw, dt)
    # and the total stays of the order of the measurement's (no amplification)
    assert math.sqrt(sum(x * x for x in fused) / len(fused)) < 1.5 * 0.05


def test_a_position_step_restarts_the_blend_instead_of_a_velocity_spike() -> None:
    """An estimator reset moves the position 0.3 m between two samples at rest: the velocity
    stays the measured one (0), not a spike of ~1.4 m/s, and the blend carries on from there."""
    blend, dt = VelocityBlend(5.0), 0.02
    blend.blend(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    for _ in range(10):
        blend.blend(dt, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert blend.blend(dt, (0.3, 0.0, 0.0), (0.0, 0.0, 0.0)) == (0.0, 0.0, 0.0)
    assert blend.blend(dt, (0.3, 0.0, 0.0), (0.0, 0.0, 0.0)) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    # a fast but consistent motion is not a step: 5 m/s moves 10 cm a sample
    moving = VelocityBlend(5.0)
    moving.blend(0.0, (0.0, 0.0, 0.0), (5.0, 0.0, 0.0))
    assert moving.blend(dt, (0.1, 0.0, 0.0), (5.0, 0.0, 0.0)) == pytest.approx((5.0, 0.0, 0.0))
