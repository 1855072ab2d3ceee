"""No limit cycle at any lag: the point mass with motor lag and sample delay, without the mock.

A point mass (thrust-to-weight 2) whose thrust follows the setpoint through a first-order motor
lag, sampled at 50 Hz and delivered 0-2 samples late, driven through the control loop in the
runner's call order at 250 Hz (``scripts/benchmarks/pointmass.py``). Hover from 1 cm low, no
noise, no disturbance: the RMS error over [6, 12] s must settle below 2 mm.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from benchmarks.pointmass import FORMER_DEFAULT, PointMass, config, fly

from eso_offboard.core.observer import ESOParams, gains_for_loop

ROOT = Path(__file__).resolve().parents[2]

SETTLED_M = 0.002
BASE = ESOParams(k1=5.0, k2=15.0, k3=50.0)
# the controller's bounded gain near e = 0 (see configs/<class>.yaml)
CONTROLLER = {"controller.eps_e_m": 0.05, "controller.eps_s": 0.2}


def _rule(motor_lag_s: float, delay_s: float) -> dict[str, object]:
    p = gains_for_loop(motor_lag_s, delay_s, 0.02, base=BASE, delay_margin_s=0.03)
    keys = ("k1", "k2", "k3", "ball_m", "input_lag_s", "input_delay_s")
    out: dict[str, object] = {f"observer.holder.{k}": getattr(p, k) for k in keys}
    return {**CONTROLLER, **out, "loop.sample_latency_s": delay_s}


@pytest.mark.parametrize("motor_lag_s", [0.02, 0.04, 0.07, 0.1])
@pytest.mark.parametrize("delay_samples", [0, 1, 2])
def test_holder_eso_with_the_gain_rule_settles_at_every_lag_and_delay(motor_lag_s, delay_samples):
    plant = PointMass(tau_m_s=motor_lag_s, delay_samples=delay_samples)
    flight = fly(config("holder", _rule(motor_lag_s, 0.02 * delay_samples)), plant)
    assert flight.rms(6.0, 12.0) < SETTLED_M, (motor_lag_s, delay_samples, flight.rms(6.0, 12.0))


@pytest.mark.parametrize("motor_lag_s", [0.02, 0.05, 0.1])
@pytest.mark.parametrize("delay_samples", [0, 1, 2])
def test_the_heavy_class_config_settles_over_the_whole_range(motor_lag_s, delay_samples):
    """One config (the slowest class's) across every lag and delay, none of them its own."""
    cfg = config("holder", path=ROOT / "configs" / "hexa8kg.yaml", overrides={"vehicle.hover_thrust": 0.5})
    flight = fly(cfg, PointMass(tau_m_s=motor_lag_s, delay_samples=delay_samples))
    assert flight.rms(6.0, 12.0) < SETTLED_M, flight.rms(6.0, 12.0)


def test_the_unbounded_paper_form_limit_cycles_in_the_same_harness():
    """The check has teeth: (8) unbounded, with the former default config (no ball, no input
    model), cycles at 40 ms lag and one sample delay (issue 9: 2.3 cm); the rule's config does not."""
    unbounded = config("holder", FORMER_DEFAULT)
    plant = PointMass(tau_m_s=0.04, delay_samples=1)
    rms = fly(unbounded, plant).rms(6.0, 12.0)
    assert rms > 0.01, rms
    ruled = _rule(0.04, 0.02)
    assert fly(config("holder", ruled), plant).rms(6.0, 12.0) < SETTLED_M


NOISY_2KG = PointMass(tau_m_s=0.05, tau_att_s=0.1, delay_samples=1.25, pos_noise_m=0.01, vel_noise_m_s=0.05)


def _noisy_hover_rms(kind: str, over: dict[str, object]) -> float:
    path = ROOT / "configs" / "quad2kg.yaml"
    return fly(config(kind, over, path=path), NOISY_2KG, duration_s=16.0).rms(8.0, 16.0)


def test_velocity_blend_lowers_the_noisy_hover_floor() -> None:
    """With the mock's sensor noise (1 cm, 5 cm/s white) the 2 kg class hovers closer with its
    velocity blend than with the measured velocity in the ESO."""
    assert _noisy_hover_rms("holder", {}) < 0.95 * _noisy_hover_rms(
        "holder", {"loop.velocity_blend_rad_s": 0.0}
    )


@pytest.mark.xfail(
    strict=True,
    reason="a cell the Hölder ESO loses: at the noise floor the linear ESO with the same input model "
    "and delay hovers the noisy 2 kg class quieter (1.13x here; scripts/benchmarks/noise_floor.py, "
    "docs/robustness.md 2.5)",
)
def test_at_the_noise_floor_the_holder_eso_is_within_10_percent_of_the_equal_information_linear_eso() -> None:
    """The matrix's bar (Hölder <= 1.1x the linear ESO given the same information) on the noisy hover."""
    assert _noisy_hover_rms("holder", {}) <= 1.1 * _noisy_hover_rms("linear", {})


@pytest.mark.parametrize("thrust_error", [0.8, 1.2])
def test_learned_thrust_scale_restores_the_modelled_gain(thrust_error) -> None:
    """A +-20 % hover-thrust error makes the 2 kg class's loop 0.8x / 1.2x as stiff on every
    axis; learning the scale (``loop.hover_thrust_tau_s``) finds it and brings the response to a
    2 m/s^2 side-force step back to the one on the modelled vehicle."""
    path = ROOT / "configs" / "quad2kg.yaml"

    def flight(tw: float, tau_s: float):  # type: ignore[no-untyped-def]
        plant = PointMass(tau_m_s=0.05, tau_att_s=0.1, delay_samples=1.25, tw=tw)
        step = lambda t, v: (2.0, 0.0, 0.0) if t > 8.0 else (0.0, 0.0, 0.0)  # noqa: E731
        cfg = config("holder", {"loop.hover_thrust_tau_s": tau_s}, path=path)
        return fly(cfg, plant, duration_s=12.0, sigma=step)

    nominal = flight(2.0, 2.0).rms(8.0, 12.0)
    learned = flight(2.0 * thrust_error, 2.0)
    fixed = flight(2.0 * thrust_error, 0.0)
    assert learned.thrust_scale == pytest.approx(thrust_error, rel=0.01)
    assert fixed.thrust_scale == 1.0
    assert learned.rms(8.0, 12.0) == pytest.approx(nominal, rel=0.02)
    assert abs(fixed.rms(8.0, 12.0) / nominal - 1.0) > 0.05  # what the learning removes
