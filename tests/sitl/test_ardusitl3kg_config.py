"""configs/ardusitl3kg.yaml is what the class gain rule gives for the mock profile ardusitl3kg
(as tests/core/test_robust_configs.py checks for the other classes; the linear ESO takes the
2 kg class's factor, this class having no sweep of its own)."""

from __future__ import annotations

import pytest

from eso_offboard.config import load_config
from eso_offboard.core.linear_eso import LINEAR_BETA, linear_gains_for_loop
from eso_offboard.core.observer import ESOParams, ball_for_noise, gains_for_loop
from eso_offboard.core.velocity_blend import crossover_for_noise
from eso_offboard_sitl.profile import PROFILE_DIR, load_profile


def test_ardusitl3kg_config_follows_the_gain_rule_from_its_profile() -> None:
    prof = load_profile("ardusitl3kg")
    cfg = load_config("ardusitl3kg")
    h = cfg.observer.holder
    # the mean age at the companion: before the stamp and, stamped at the send, after it
    latency = prof.sensor.latency_s + 0.5 * (prof.sensor.latency_jitter_s + prof.sensor.send_jitter_s)
    rule = gains_for_loop(
        prof.thrust_time_constant_s,
        latency,
        1.0 / prof.sensor.rate_hz,
        base=ESOParams(alpha=h.alpha, kappa=h.kappa, k1=5.0, k2=15.0, k3=50.0),
        ball_m=ball_for_noise(h.kappa, prof.sensor.pos_noise_m, prof.sensor.vel_noise_m_s),
    )
    for key in ("k1", "k2", "k3", "ball_m", "input_lag_s", "input_delay_s"):
        assert getattr(h, key) == pytest.approx(getattr(rule, key), rel=1e-3), key
    lin = linear_gains_for_loop(
        prof.thrust_time_constant_s, latency, 1.0 / prof.sensor.rate_hz, LINEAR_BETA["quad2kg"]
    )
    for key in ("bandwidth_rad_s", "input_lag_s", "input_delay_s"):
        assert getattr(cfg.observer.linear, key) == pytest.approx(getattr(lin, key), rel=1e-3), key
    assert cfg.loop.sample_latency_s == pytest.approx(latency)
    assert cfg.loop.velocity_blend_rad_s == pytest.approx(
        crossover_for_noise(prof.sensor.pos_noise_m, prof.sensor.vel_noise_m_s)
    )
    assert cfg.vehicle.mass_kg == pytest.approx(prof.mass_kg)
    assert cfg.vehicle.hover_thrust == pytest.approx(1.0 / prof.thrust_to_weight, rel=1e-3)
    assert cfg.limits.max_tilt_deg <= prof.tilt_limit_deg
    assert "Sources" in (PROFILE_DIR / "ardusitl3kg.yaml").read_text(encoding="utf-8")[:600]
