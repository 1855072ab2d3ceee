"""The class configs are what the gain rule gives for their vehicle profile; the profiles load.
``ardusitl3kg`` (the recorded ArduCopter SITL vehicle) follows the same rule; its linear ESO takes
the 2 kg class's factor, having no sweep of its own."""

from __future__ import annotations

from pathlib import Path

import pytest

from eso_offboard.config import load_config
from eso_offboard.core.linear_eso import LINEAR_BETA, linear_gains_for_loop
from eso_offboard.core.observer import ESOParams, ball_for_noise, gains_for_loop
from eso_offboard.core.velocity_blend import crossover_for_noise
from eso_offboard_sitl.profile import load_profile

ROOT = Path(__file__).resolve().parents[2]
CLASSES = ("micro", "quad250", "racer", "quad2kg", "hexa8kg")
RECORDED = {"ardusitl3kg": "quad2kg"}  # a config made from a recorded vehicle -> its linear factor's class


def test_default_is_the_2kg_class() -> None:
    assert load_config("default") == load_config("quad2kg")


@pytest.mark.parametrize("name", CLASSES + tuple(RECORDED))
def test_class_config_follows_the_gain_rule_from_its_profile(name: str) -> None:
    prof = load_profile(name)
    cfg = load_config(name)
    h = cfg.observer.holder
    # the mean age at arrival: before the stamp and, stamped at the send, after it (the send
    # jitter's or the io runs' mean wait: half of either)
    sensor = prof.sensor
    latency = sensor.latency_s + 0.5 * (sensor.latency_jitter_s + sensor.send_jitter_s + sensor.io_period_s)
    rule = gains_for_loop(
        prof.thrust_time_constant_s,
        latency,
        1.0 / prof.sensor.rate_hz,
        base=ESOParams(alpha=h.alpha, kappa=h.kappa, k1=5.0, k2=15.0, k3=50.0),
        ball_m=ball_for_noise(h.kappa, prof.sensor.pos_noise_m, prof.sensor.vel_noise_m_s),
    )
    for key in ("k1", "k2", "k3", "ball_m", "input_lag_s", "input_delay_s"):
        assert getattr(h, key) == pytest.approx(getattr(rule, key), rel=1e-3), key
    # the linear ESO: its swept factor on the same lag budget, the same input model
    lin = linear_gains_for_loop(
        prof.thrust_time_constant_s, latency, 1.0 / prof.sensor.rate_hz, LINEAR_BETA[RECORDED.get(name, name)]
    )
    for key in ("bandwidth_rad_s", "input_lag_s", "input_delay_s"):
        assert getattr(cfg.observer.linear, key) == pytest.approx(getattr(lin, key), rel=1e-3), key
    assert cfg.loop.sample_latency_s == pytest.approx(latency)
    blend = crossover_for_noise(prof.sensor.pos_noise_m, prof.sensor.vel_noise_m_s)
    assert cfg.loop.velocity_blend_rad_s == pytest.approx(blend)
    assert cfg.vehicle.mass_kg == pytest.approx(prof.mass_kg)
    assert cfg.vehicle.hover_thrust == pytest.approx(1.0 / prof.thrust_to_weight, rel=1e-3)
    assert cfg.limits.max_tilt_deg <= prof.tilt_limit_deg


@pytest.mark.parametrize("name", CLASSES + tuple(RECORDED))
def test_profile_states_its_sources(name: str) -> None:
    text = (ROOT / "sitl" / "eso_offboard_sitl" / "profiles" / f"{name}.yaml").read_text(encoding="utf-8")
    assert "Sources" in text.split("\n\n")[0] or "Source" in text[:600]


def test_gain_rule_scales_frequencies_and_keeps_the_shape() -> None:
    base = ESOParams(k1=5.0, k2=15.0, k3=50.0)
    fast, slow = gains_for_loop(0.02, 0.0, 0.02, base=base), gains_for_loop(0.09, 0.02, 0.02, base=base)
    # k1 : k2 fixed, k3 ~ c^2: the ratio k3 / k1^2 is the base's
    for p in (fast, slow):
        assert p.k2 / p.k1 == pytest.approx(3.0)
        assert p.k3 / p.k1**2 == pytest.approx(50.0 / 25.0)
    # the bandwidth inside the ball is beta / tau_u
    w = slow.k3**0.5 * slow.kappa**0.5 * slow.ball_m ** (slow.alpha - 1.0)
    assert w == pytest.approx(1.5 / (0.09 + 0.02 + 0.02 + 0.01))
    assert fast.k1 > slow.k1


def test_linear_rule_shares_the_lag_budget_of_the_holder_rule() -> None:
    holder = gains_for_loop(0.05, 0.025, 0.02, base=ESOParams(k1=5.0, k2=15.0, k3=50.0), ball_m=0.45)
    lin = linear_gains_for_loop(0.05, 0.025, 0.02, beta=1.5)
    w = holder.k3**0.5 * holder.kappa**0.5 * holder.ball_m ** (holder.alpha - 1.0)
    assert lin.bandwidth_rad_s == pytest.approx(w)  # equal factors: equal bandwidths
    assert (lin.input_lag_s, lin.input_delay_s) == (holder.input_lag_s, holder.input_delay_s)
    assert set(LINEAR_BETA) == set(CLASSES)
