"""The estimators (pure: arrays in, :class:`Estimate` out; no files, no clocks).

Each estimate carries its uncertainty (one standard deviation, or the spread between the two
halves of the evidence where that is larger) and a sentence saying what it was taken from; an
estimate the flight cannot support is *refused* with the reason (no thrust in the log, too
short a hover, no attitude, no clock exchange), never guessed.

- **Hover thrust**: in each hover (armed, the command flown, above the lowest height of the log by
  ``min_height_m``, speed averaged over 0.5 s below ``hover_speed_m_s`` for at least
  ``min_hover_s``), the
  commanded thrust that balances gravity: ``h = T cos(tilt) / (1 + a_up / g)`` per position
  sample (``T`` the latest command, the tilt measured, ``a_up`` from the velocity), without
  ``cos(tilt)`` where the autopilot applies an angle boost itself. Its drift is the slope over
  the flight of 1 s block means against the battery voltage where the log has it (a tlog's
  ``SYS_STATUS``) and it moves by 0.1 V or more, else against time.
- **Thrust and attitude lags**: :mod:`eso_offboard.calibrate.lag`.
- **Latency**: the mean age of a position at its arrival (TIMESYNC in a ``.tlog``), its jitter
  the standard deviation; the rate from the median interval of the measurement times.
- **Noise**: white noise per axis from second differences, ``sigma = 1.4826 MAD(d2 x) / sqrt(6)``
  (the motion's share at 50 Hz is below a millimetre), over the hovers, mean of the three axes.
  Refused below 1 mm / 5 mm/s: an EKF's output is smooth between updates, so its second
  differences see almost nothing, and its real (coloured) noise is not measured this way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from eso_offboard.calibrate.base import Estimate, _hold, body_z_ned
from eso_offboard.calibrate.lag import attitude_lag, thrust_lag
from eso_offboard.calibrate.series import FlightSeries

__all__ = ["Calibration", "Estimate", "HoverSettings", "calibrate", "combine", "hover_thrust", "noise"]

WHITE_NOISE_FLOOR = {"pos_noise": 1e-3, "vel_noise": 5e-3}  # m, m/s: below, a filtered signal
MIN_VOLT_SPAN_V = 0.1  # a battery voltage spanning less says nothing about the drift
SMOOTH_S = 0.2  # the span of the velocity difference a hover's acceleration is taken over


@dataclass(frozen=True)
class HoverSettings:
    """What counts as a hover (speed, height above the log's lowest point, duration)."""

    hover_speed_m_s: float = 0.3
    min_height_m: float = 0.5
    min_hover_s: float = 3.0


def _accel(s: FlightSeries) -> np.ndarray:
    """Acceleration at each position sample from the velocity, a central difference over
    +-``SMOOTH_S / 2`` (n x 3; NaN at the ends)."""
    t, v = s.pos_t, s.vel
    half = SMOOTH_S / 2.0
    hi = np.searchsorted(t, t + half)
    lo = np.searchsorted(t, t - half) - 1
    out = np.full(v.shape, np.nan)
    ok = (lo >= 0) & (hi < t.size)
    dt = t[hi[ok]] - t[lo[ok]]
    out[ok] = (v[hi[ok]] - v[lo[ok]]) / dt[:, None]
    return out


def hover_mask(s: FlightSeries, cfg: HoverSettings, commanded: bool = False) -> np.ndarray:
    """Position samples inside a hover (module docstring); ``commanded``: only where the logged
    command drove the vehicle (:meth:`~.series.FlightSeries.commanded_at`)."""
    t = s.pos_t
    if t.size == 0:
        return np.zeros(0, dtype=bool)
    height = -s.pos[:, 2]
    # the speed averaged over +-0.25 s: one noisy velocity sample does not end a hover
    c = np.vstack([np.zeros((1, 3)), np.cumsum(s.vel, axis=0)])
    lo, hi = np.searchsorted(t, t - 0.25), np.searchsorted(t, t + 0.25, side="right")
    mean_v = (c[hi] - c[lo]) / (hi - lo)[:, None]
    calm = (np.linalg.norm(mean_v, axis=1) < cfg.hover_speed_m_s) & (
        s.commanded_at(t) if commanded else s.armed_at(t)
    )
    calm &= height > np.min(height) + cfg.min_height_m
    mask = np.zeros(t.size, dtype=bool)
    start = None
    for i in range(t.size + 1):
        on = i < t.size and calm[i]
        if on and start is None:
            start = i
        elif not on and start is not None:
            if t[i - 1] - t[start] >= cfg.min_hover_s:
                mask[start:i] = True
            start = None
    return mask


def hover_seconds(s: FlightSeries, mask: np.ndarray) -> float:
    if not mask.any():
        return 0.0
    dt = np.diff(s.pos_t, prepend=s.pos_t[0])
    return float(np.sum(dt[mask]))


def hover_thrust(s: FlightSeries, cfg: HoverSettings = HoverSettings()) -> tuple[Estimate, Estimate]:
    """The hover thrust and its drift (per minute), or their refusals."""
    unit, dunit = "", "1/min"
    if s.cmd_t.size == 0:
        why = "no thrust in the log (no attitude target, no logged throttle)"
        return Estimate.refuse("hover_thrust", unit, why), Estimate.refuse("hover_thrust_drift", dunit, why)
    mask = hover_mask(s, cfg, commanded=True)
    secs = hover_seconds(s, mask)
    if secs < cfg.min_hover_s:
        why = (
            f"too short a hover: {secs:.1f} s of armed hover, the command flown (mean speed "
            f"< {cfg.hover_speed_m_s} m/s, > {cfg.min_height_m} m above the lowest point, "
            f"{cfg.min_hover_s} s at a time), needs {cfg.min_hover_s} s"
        )
        return Estimate.refuse("hover_thrust", unit, why), Estimate.refuse("hover_thrust_drift", dunit, why)
    t = s.pos_t
    thrust, has_thr = _hold(s.cmd_t, s.cmd_thrust, t)
    cos_t = np.ones(t.size)
    if s.thrust_meaning != "normalized_angle_boost":
        if s.att_t.size == 0:
            why = "no attitude in the log: the thrust's vertical part is unknown"
            return Estimate.refuse("hover_thrust", unit, why), Estimate.refuse(
                "hover_thrust_drift", dunit, why
            )
        q, has_att = _hold(s.att_t, s.att_q, t)
        cos_t = body_z_ned(q)[:, 2]
        has_thr &= has_att
    a_up = -_accel(s)[:, 2]
    h = thrust * cos_t / (1.0 + a_up / s.gravity_m_s2)
    use = mask & has_thr & np.isfinite(h)
    if use.sum() < 10:
        why = "no thrust command during the hovers"
        return Estimate.refuse("hover_thrust", unit, why), Estimate.refuse("hover_thrust_drift", dunit, why)
    tu, hu = t[use], h[use]
    blocks = np.floor((tu - tu[0]) / 1.0).astype(int)
    means = np.array([np.mean(hu[blocks == b]) for b in np.unique(blocks)])
    times = np.array([np.mean(tu[blocks == b]) for b in np.unique(blocks)])
    value = float(np.median(means))
    unc = float(np.std(means, ddof=1) / math.sqrt(means.size)) if means.size > 1 else abs(value) * 0.05
    evidence = (
        f"{secs:.1f} s of hover, {means.size} one-second blocks, thrust from {s.thrust_source or 'the log'}"
        + (", angle boost applied by the autopilot" if s.thrust_meaning == "normalized_angle_boost" else "")
    )
    est = Estimate("hover_thrust", value, unc, unit, evidence)
    drift = Estimate.refuse("hover_thrust_drift", dunit, "hovers span less than 5 s")
    if means.size >= 3 and times[-1] - times[0] > 5.0:
        x, what, unit_x = times / 60.0, f"time over {times[-1] - times[0]:.0f} s", dunit
        if s.volt_t.size >= 3:
            volts, has_v = _hold(s.volt_t, s.volt, times)
            if has_v.all() and np.ptp(volts) >= MIN_VOLT_SPAN_V:
                x, what, unit_x = volts, f"battery voltage over {np.ptp(volts):.2f} V", "1/V"
        slope, icpt = np.polyfit(x, means, 1)
        resid = means - np.polyval([slope, icpt], x)
        sx = np.sqrt(np.sum((x - np.mean(x)) ** 2))
        sunc = float(np.std(resid, ddof=2) / sx) if means.size > 2 and sx > 0 else math.nan
        note = (
            ""
            if unit_x == "1/V"
            else " (against time: the battery voltage is not in the log or barely moved)"
        )
        drift = Estimate(
            "hover_thrust_drift", float(slope), sunc, unit_x,
            f"slope of the {means.size} block means against {what}{note}",
        )  # fmt: skip
    return est, drift


def latency(s: FlightSeries) -> tuple[Estimate, Estimate, Estimate]:
    """``(latency, jitter, rate)`` of the position samples."""
    if s.pos_t.size < 10:
        why = "fewer than 10 position samples"
        return (Estimate.refuse("latency", "s", why), Estimate.refuse("latency_jitter", "s", why),
                Estimate.refuse("rate", "Hz", why))  # fmt: skip
    dt = np.diff(s.pos_t)
    dt = dt[dt > 0]
    period = float(np.median(dt))
    rate = Estimate(
        "rate", 1.0 / period, float(np.std(dt[dt < 5 * period]) / period**2 / math.sqrt(dt.size)), "Hz",
        f"median of {dt.size} intervals of the measurement times",
    )  # fmt: skip
    ages = s.latency_s
    if ages.size >= 10:
        mean, std = float(np.mean(ages)), float(np.std(ages))
        n = ages.size
        lat = Estimate(
            "latency",
            mean,
            std / math.sqrt(n),
            "s",
            f"{n} positions dated by the vehicle clock (TIMESYNC) against their arrival",
        )
        jit = Estimate(
            "latency_jitter", std, std / math.sqrt(2 * n), "s", "standard deviation of the same ages"
        )
        return lat, jit, rate
    why = "no clock exchange (TIMESYNC) in the log: a position's age at arrival is unknown"
    if s.arrival_excess_s.size >= 10:
        std = float(np.std(s.arrival_excess_s))
        jit = Estimate(
            "latency_jitter",
            std,
            std / math.sqrt(2 * s.arrival_excess_s.size),
            "s",
            "standard deviation of arrival minus measurement time",
        )
        return Estimate.refuse("latency", "s", why), jit, rate
    return Estimate.refuse("latency", "s", why), Estimate.refuse("latency_jitter", "s", why), rate


def _white_sigma(x: np.ndarray) -> tuple[float, float]:
    """Per-axis white-noise sigma of a regularly sampled signal from its second differences:
    the mean over the axes and their spread."""
    d2 = x[2:] - 2.0 * x[1:-1] + x[:-2]
    med = np.median(d2, axis=0)
    sig = 1.4826 * np.median(np.abs(d2 - med), axis=0) / math.sqrt(6.0)
    return float(np.mean(sig)), float(np.std(sig))


def noise(s: FlightSeries, cfg: HoverSettings = HoverSettings()) -> tuple[Estimate, Estimate]:
    """``(position noise, velocity noise)`` per axis, over the hovers (or the whole flight
    without one)."""
    mask = hover_mask(s, cfg)
    where = "the hovers"
    if mask.sum() < 50:
        mask = np.ones(s.pos_t.size, dtype=bool)
        where = "the whole log (no hover of its own)"
    if mask.sum() < 50:
        why = "fewer than 50 position samples"
        return Estimate.refuse("pos_noise", "m", why), Estimate.refuse("vel_noise", "m/s", why)
    out = []
    idx = np.flatnonzero(mask)
    breaks = np.flatnonzero(np.diff(idx) > 1)
    runs = np.split(idx, breaks + 1)
    for name, arr, unit in (("pos_noise", s.pos, "m"), ("vel_noise", s.vel, "m/s")):
        d2 = [arr[r][2:] - 2.0 * arr[r][1:-1] + arr[r][:-2] for r in runs if r.size >= 3]
        d2a = np.concatenate(d2)
        n = d2a.shape[0]
        med = np.median(d2a, axis=0)
        sig = 1.4826 * np.median(np.abs(d2a - med), axis=0) / math.sqrt(6.0)
        value = float(np.mean(sig))
        unc = max(float(np.std(sig)) / math.sqrt(3.0), value / math.sqrt(n))
        floor = WHITE_NOISE_FLOOR[name]
        if value < floor:
            why = (
                f"white noise {value:.2g} {unit} is below {floor} {unit}: the log's samples are an "
                "estimator's filtered output, their noise is not white and this is not its size"
            )
            out.append(Estimate.refuse(name, unit, why))
            continue
        out.append(Estimate(name, value, unc, unit,
                            f"white noise from second differences of {n} samples over {where} "
                            f"(axes {', '.join(f'{x:.3g}' for x in sig)})"))  # fmt: skip
    return out[0], out[1]


def mass(s: FlightSeries) -> Estimate:
    if s.mass_kg is None:
        return Estimate.refuse(
            "mass", "kg", "no mass parameter in the log (flight logs carry none as a rule)"
        )
    return Estimate("mass", s.mass_kg, 0.0, "kg", f"log parameter {s.mass_source}")


@dataclass(frozen=True)
class Calibration:
    """Every estimate of one or more logs of one vehicle."""

    hover_thrust: Estimate
    hover_thrust_drift: Estimate
    mass: Estimate
    thrust_lag: Estimate
    attitude_lag: Estimate
    latency: Estimate
    latency_jitter: Estimate
    rate: Estimate
    pos_noise: Estimate
    vel_noise: Estimate

    def all(self) -> list[Estimate]:
        return [getattr(self, f) for f in self.__dataclass_fields__]


def calibrate(s: FlightSeries, cfg: HoverSettings = HoverSettings()) -> Calibration:
    """Every estimate of one log."""
    h, drift = hover_thrust(s, cfg)
    lat, jit, rate = latency(s)
    pn, vn = noise(s, cfg)
    return Calibration(h, drift, mass(s), thrust_lag(s, h), attitude_lag(s), lat, jit, rate, pn, vn)


LINK_FIELDS = ("rate", "latency", "latency_jitter")  # properties of the link a log was recorded on


def _link_log(parts: list[Calibration]) -> int:
    """The log the link's numbers come from: the first with a measured latency (a TIMESYNC
    exchange: the companion's own record), else the first with a rate."""
    for want in ("latency", "rate"):
        for i, p in enumerate(parts):
            if getattr(p, want).ok:
                return i
    return 0


def combine(parts: list[Calibration]) -> Calibration:
    """Several logs of one vehicle: each estimate the inverse-variance mean of the logs that
    support it (the refusals joined where none does). The rate, latency and jitter belong to
    the link a log was recorded on (a ground station's 50 Hz stream, the companion's 100 Hz),
    not to the vehicle: all three are taken from one log (:func:`_link_log`), not averaged. Logs that
    disagree beyond three of their uncertainties are said to."""
    fields = list(Calibration.__dataclass_fields__)
    link = _link_log(parts)
    out = {}
    for f in fields:
        ests = [getattr(p, f) for p in parts]
        good = [e for e in ests if e.ok]
        if not good:
            out[f] = Estimate.refuse(ests[0].name, ests[0].unit, "; ".join(sorted({e.refused for e in ests})))
            continue
        if len(good) == 1:
            out[f] = good[0]
            continue
        v = np.array([e.value for e in good])
        u = np.array([max(e.uncertainty, 1e-9) if math.isfinite(e.uncertainty) else 1e9 for e in good])
        spread = ", ".join(f"{x:.4g}" for x in v)
        disagree = bool(np.ptp(v) > 3.0 * math.sqrt(float(np.max(u)) ** 2 + float(np.min(u)) ** 2))
        note = f"; the logs disagree ({spread})" if disagree else ""
        if f in LINK_FIELDS:
            best = getattr(parts[link], f)
            out[f] = replace(best, evidence=f"{best.evidence}; from log {link + 1} of {len(parts)}{note}")
            continue
        w = 1.0 / u**2
        value = float(np.sum(w * v) / np.sum(w))
        unc = float(max(1.0 / math.sqrt(np.sum(w)), np.std(v) / math.sqrt(v.size)))
        out[f] = Estimate(
            good[0].name, value, unc, good[0].unit, f"mean of {len(good)} logs ({spread}){note}"
        )
    return Calibration(**out)
