"""The pure estimators on synthetic flights: what they find, and what they refuse and why."""

from __future__ import annotations

import numpy as np
import pytest

from eso_offboard.calibrate.estimate import calibrate, hover_thrust, noise
from eso_offboard.calibrate.lag import _first_order, fit_lag_position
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


def test_the_lag_fit_finds_a_known_lag_from_positions() -> None:
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 16.0, 1.0 / 200.0)
    u = np.where((t % 2.0) < 1.0, 1.0, -1.0) * 2.0  # steps of the commanded acceleration
    a = _first_order(u, 0.06)
    y = np.cumsum(np.cumsum(a) / 200.0) / 200.0
    ts = t[::4]
    ys = y[::4] + rng.normal(0, 0.005, ts.size)
    tau, explained = fit_lag_position(t, u, ts, ys)
    assert tau == pytest.approx(0.06, abs=0.006)
    assert explained > 0.9


def test_the_hover_thrust_drift_is_against_the_battery_voltage_where_the_log_has_it() -> None:
    s = _hover(60.0)
    volts = 12.4 - 1.0 * s.pos_t / 60.0  # a 1 V sag over the minute
    s.cmd_thrust = 0.4 + 0.05 * (12.4 - volts)  # more throttle as the voltage falls
    s.volt_t, s.volt = s.pos_t.copy(), volts
    _, drift = hover_thrust(s)
    assert drift.unit == "1/V" and "battery voltage" in drift.evidence
    assert drift.value == pytest.approx(-0.05, rel=0.05)
    s.volt_t, s.volt = np.zeros(0), np.zeros(0)
    _, drift = hover_thrust(s)
    assert drift.unit == "1/min" and "against time" in drift.evidence


def test_logs_of_two_links_keep_one_link_s_rate_and_latency() -> None:
    from dataclasses import replace

    from eso_offboard.calibrate.estimate import Estimate, combine

    a = calibrate(_hover(20.0))  # no clock exchange: no latency
    b = calibrate(_hover(20.0, seed=1))
    b = replace(
        b,
        rate=Estimate("rate", 100.0, 0.01, "Hz", "b"),
        latency=Estimate("latency", 0.02, 0.001, "s", "b"),
        latency_jitter=Estimate("latency_jitter", 0.003, 0.0001, "s", "b"),
    )
    c = combine([a, b])
    assert (c.rate.value, c.latency.value, c.latency_jitter.value) == (100.0, 0.02, 0.003)
    assert "from log 2 of 2" in c.rate.evidence and "disagree" in c.rate.evidence
    assert (
        c.hover_thrust.value == pytest.approx(0.4, rel=0.01) and "mean of 2 logs" in c.hover_thrust.evidence
    )
