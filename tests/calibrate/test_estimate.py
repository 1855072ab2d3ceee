"""The pure estimators on synthetic flights: what they find, and what they refuse and why."""

from __future__ import annotations

import numpy as np
import pytest

from eso_offboard.calibrate.base import Estimate
from eso_offboard.calibrate.estimate import calibrate, hover_thrust, noise
from eso_offboard.calibrate.lag import _interval_mean, _lag_integral, thrust_lag
from eso_offboard.calibrate.series import FlightSeries

RATE = 50.0


def _hover(
    seconds: float, thrust: float = 0.4, pos_noise: float = 0.01, vel_noise: float = 0.05, seed: int = 0
):
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, seconds, 1.0 / RATE)
    n = t.size
    pos = np.column_stack([np.zeros(n), np.zeros(n), np.full(n, -2.0)]) + rng.normal(0, pos_noise, (n, 3))
    pos[:25, 2] = 0.0  # on the ground first: the lowest point
    vel = rng.normal(0, vel_noise, (n, 3))
    q = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    return FlightSeries(
        name="synthetic", fmt="tlog", pos_t=t, pos=pos, vel=vel, att_t=t, att_q=q,
        cmd_t=t, cmd_thrust=np.full(n, thrust), cmd_q=q,
    )  # fmt: skip


def test_a_level_hover_gives_its_thrust_and_noise() -> None:
    s = _hover(20.0)
    h, _ = hover_thrust(s)
    assert h.value == pytest.approx(0.4, rel=0.01) and "hover" in h.evidence
    pn, vn = noise(s)
    assert pn.value == pytest.approx(0.01, rel=0.1)
    assert vn.value == pytest.approx(0.05, rel=0.1)


def test_too_short_a_hover_no_thrust_and_no_attitude_are_refused_with_the_reason() -> None:
    assert "too short a hover" in hover_thrust(_hover(2.5))[0].refused
    s = _hover(20.0)
    s.cmd_t, s.cmd_thrust = np.zeros(0), np.zeros(0)
    cal = calibrate(s)
    assert "no thrust in the log" in cal.hover_thrust.refused
    assert "no thrust" in cal.thrust_lag.refused
    s = _hover(20.0)
    s.att_t, s.att_q = np.zeros(0), np.zeros((0, 4))
    assert "no attitude" in hover_thrust(s)[0].refused
    assert "no attitude" in calibrate(s).attitude_lag.refused


def _vertical_flight(tau: float, drag: float, engage_s: float = 0.0, seed: int = 4) -> FlightSeries:
    """A vertical flight simulated at 1 kHz: motors lagging the thrust by ``tau``, a linear
    drag, a square wave of thrust commands at 100 Hz (at times off the estimators' grid) from
    ``engage_s`` on; before it the autopilot flies a thrust of its own while the companion's
    prestream holds the hover thrust."""
    rng = np.random.default_rng(seed)
    dt, g, hover = 0.001, 9.80665, 0.5
    t = np.arange(0.0, 24.0, dt)
    kc = np.arange(7, t.size, 10)  # 100 Hz commands, each flown until the next
    switches = np.cumsum(rng.uniform(0.3, 1.5, 40))  # up and down for random spells
    cmd = hover + 0.08 * np.where(np.searchsorted(switches, t[kc]) % 2 == 0, 1.0, -1.0)
    held = cmd[np.clip(np.searchsorted(kc, np.arange(t.size), side="right") - 1, 0, None)]
    own = hover + 0.1 * np.sin(2 * np.pi * 0.7 * t)
    flown = np.where(t < engage_s, own, held)
    force = np.empty_like(t)  # the motors' normalised thrust
    f, v, z = hover, 0.0, 2.0
    vel, height = np.empty_like(t), np.empty_like(t)
    for i, x in enumerate(flown):  # the state at t[i], then the step to t[i + 1] on the command at t[i]
        force[i], vel[i], height[i] = f, v, z
        f_next = x + (f - x) * np.exp(-dt / tau)
        a0, a1 = g * (f / hover - 1.0) - drag * v, g * (f_next / hover - 1.0) - drag * v
        z += v * dt + (2.0 * a0 + a1) * dt * dt / 6.0
        v += 0.5 * (a0 + a1) * dt
        f = f_next
    k = np.arange(3, t.size, 20)  # 50 Hz measurements
    n = k.size
    pos = np.column_stack([np.zeros(n), np.zeros(n), -height[k] + rng.normal(0, 0.005, n)])
    pos[:25, 2] = 0.0  # on the ground first: the lowest point
    vz = -vel[k] + rng.normal(0, 0.03, n)
    vel3 = np.column_stack([rng.normal(0, 0.03, n), rng.normal(0, 0.03, n), vz])
    prestream = np.where(t[kc] < engage_s, hover, cmd)
    q = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    return FlightSeries(
        name="vertical", fmt="tlog", pos_t=t[k], pos=pos, vel=vel3, att_t=t[k], att_q=q,
        cmd_t=t[kc], cmd_thrust=prestream, cmd_q=np.tile([1.0, 0.0, 0.0, 0.0], (kc.size, 1)),
        engaged_t=np.array([0.0, engage_s]), engaged=np.array([False, True]), cmd_engaged_only=True,
    )  # fmt: skip


@pytest.mark.parametrize("tau", [0.015, 0.025, 0.06])
def test_the_thrust_lag_of_small_motors_is_found_through_the_drag(tau: float) -> None:
    """A 0.3 1/s drag is a phase lead the size of a small lag: the fit carries a drag term."""
    s = _vertical_flight(tau, drag=0.3)
    hover = Estimate("hover_thrust", 0.5, 0.001, "", "given")
    e = thrust_lag(s, hover)
    assert e.ok, e.refused
    assert e.value == pytest.approx(tau, rel=0.15), e.evidence
    drag = float(e.evidence.split("a drag of ")[1].split(" ")[0])
    assert drag == pytest.approx(0.3, abs=0.03), e.evidence


def test_the_prestream_before_the_switch_is_not_taken_for_the_response() -> None:
    """Before OFFBOARD the autopilot flies its own thrust; the companion's prestream it ignores
    is not the command the response followed."""
    s = _vertical_flight(0.025, drag=0.3, engage_s=8.0)
    hover = Estimate("hover_thrust", 0.5, 0.001, "", "given")
    e = thrust_lag(s, hover)
    assert e.value == pytest.approx(0.025, rel=0.15), e.evidence
    assert "over 14.0 s of commanded flight" in e.evidence  # from 1 s after the switch at 8 s
    s.cmd_engaged_only = False  # as if the log's commands were the autopilot's own
    wrong = thrust_lag(s, hover)
    assert "over 21.5 s of commanded flight" in wrong.evidence
    assert abs(wrong.value - 0.025) > 5 * abs(e.value - 0.025), (wrong.value, e.value)


def test_the_lag_integral_is_exact_for_a_held_command_and_nearly_so_between_points() -> None:
    """A unit step of the command through a 20 ms lag, integrated: exact where the step falls
    on a point of the grid; between two points, the command averaged over the step is within
    0.2 ms of the closed form where a hold at the points is 2.9 ms late."""
    edges = np.arange(0.0, 1.0 + 1e-9, 0.005)

    def closed_form(t0: float) -> np.ndarray:
        x = np.clip(edges - t0, 0.0, None)
        return x - 0.02 * (1.0 - np.exp(-x / 0.02))

    on = _interval_mean(np.array([0.0, 0.3]), np.array([0.0, 1.0]), edges)
    assert np.max(np.abs(_lag_integral(on, 0.02) - closed_form(0.3))) < 1e-9
    between = _interval_mean(np.array([0.0, 0.3021]), np.array([0.0, 1.0]), edges)
    assert np.max(np.abs(_lag_integral(between, 0.02) - closed_form(0.3021))) < 2e-4  # m/s per m/s^2: ~0.2 ms
    held = (edges[:-1] >= 0.3021).astype(float)
    assert np.max(np.abs(_lag_integral(held, 0.02) - closed_form(0.3021))) > 2.5e-3
