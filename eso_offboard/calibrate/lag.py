"""The thrust and attitude response lags (pure: a :class:`~.series.FlightSeries` in, an
:class:`~.base.Estimate` out).

Both fits run only where the logged command drove the vehicle
(:meth:`~.series.FlightSeries.commanded_at`): armed, and, where the commands are the
companion's setpoints, in the mode that flies them, from ``SETTLE_S`` after it was entered
(before the switch to OFFBOARD the companion's prestream is not flown: the autopilot's own
take-off and loiter are not a response to it).

- **Thrust lag**: the first-order time constant ``tau`` of the motors that best explains the
  measured vertical velocity from the commanded thrust ``T`` (:func:`fit_lag_velocity`):
  ``v_up ~ k int cos(tilt) lag(T) dt - int (beta + gamma |v|) v_up dt + c_w + d_w t (+ e_w t^2)``,
  the tilt measured, with a gain ``k`` (``g / h``) and a drag ``beta``, ``gamma`` for the whole flight, a
  velocity ``c_w`` and an acceleration offset ``d_w`` (gravity, a hover-thrust error, a steady
  disturbance) per ``WINDOW_S`` window, and the offset's drift ``e_w`` where an F test says a
  disturbance varies within the windows; least squares over a grid of ``tau``. The drag is a
  phase lead of ``beta / omega`` against the lag's ``omega tau``: without it a small lag reads
  short. The lag and its integral are exact for a command held over each step of the grid
  (:func:`_lag_integral`, the command averaged over each step, :func:`_interval_mean`), the
  measured attitude interpolated, the model compared with each velocity at its own time: a
  hold or a running sum shifts the response by a fraction of a step, which is a fifth of a
  25 ms lag. The measured acceleration (the velocity's derivative) is not used: in a closed
  loop the command reacts to the measurement's noise, and the derivative's noise biases the
  fit short.
- **Attitude lag**: a first-order fit from the commanded to the measured tilt (body z's north
  and east components, the measured one interpolated), a gain and offset per component
  (:func:`fit_lag`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from eso_offboard.calibrate.base import GRID_HZ, Estimate, _airborne_span, _grid, _hold, _interp, body_z_ned
from eso_offboard.calibrate.series import FlightSeries

DT = 1.0 / GRID_HZ
FINE_S = 0.00025  # the lag fits' fine grid, around the best of the 2.5 ms one
SETTLE_S = 1.0  # the response still follows what drove it before, this long after the command took over
HALVES_S = 0.075
HALF_BLOCK_S = 1.5  # the interleaved blocks of the attitude fit's two halves
WINDOW_S = 3.0  # the thrust-lag fit's windows
MIN_RUN_S = 2.0  # a shorter stretch of commanded flight is left out of the lag fits
MAX_TAU_S = 0.4  # the lag fits' range: a best lag at its end is not determined by the flight
DRIFT_F = 3.0  # the F statistic above which the disturbance drift is fitted (about p = 0.001)


def _first_order(u: np.ndarray, tau_s: float) -> np.ndarray:
    """``u`` through ``1 / (tau s + 1)`` on the grid, starting at rest on ``u[0]``:
    ``y[n] = a y[n-1] + (1 - a) u[n]``, ``a = exp(-1 / (rate tau))``, evaluated in blocks in
    closed form, each short enough that ``a^-k`` stays below ``e^80``."""
    if tau_s <= 0.0:
        return u.copy()
    a = math.exp(-1.0 / (GRID_HZ * tau_s))
    block = max(1, min(_BLOCK, int(80.0 * GRID_HZ * tau_s)))
    y = np.empty_like(u)
    k = np.arange(1, block + 1)
    up, down = a ** (-k.astype(float)), a ** k.astype(float)
    prev = u[0]
    for start in range(0, u.size, block):
        seg = u[start : start + block]
        m = seg.size
        acc = np.cumsum((1.0 - a) * seg * up[:m])
        y[start : start + m] = down[:m] * (prev + acc)
        prev = y[start + m - 1]
    return y


_BLOCK = 40


def _lag_integral(u: np.ndarray, tau_s: float, scale: np.ndarray | None = None) -> np.ndarray:
    """The integral of ``scale * lag(u)`` at the grid's points (one more than ``u``: ``u[n]``
    and ``scale[n]`` hold over ``[t_n, t_n+1)``; ``lag`` is ``1 / (tau s + 1)`` at rest on
    ``u[0]``), exact for an input constant over each interval: the lag at ``t_n`` is ``y_n``,
    and over the interval it integrates to ``u_n dt + (y_n - u_n) tau (1 - a)``. A running sum
    of the lag at the points instead leads the integral by half a step (2.5 ms at 200 Hz), and
    a lag taken the same way by a step more."""
    if tau_s <= 0.0:
        inc = u * DT
    else:
        a = math.exp(-DT / tau_s)
        z = _first_order(u, tau_s)  # z[n]: the lag at the end of interval n
        y = np.concatenate([u[:1], z[:-1]])
        inc = u * DT + (y - u) * tau_s * (1.0 - a)
    if scale is not None:
        inc = inc * scale
    return np.concatenate([[0.0], np.cumsum(inc)])


def _interval_mean(t_src: np.ndarray, values: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """A logged command (held from each of its times ``t_src``; its first value before them)
    averaged over each interval of ``edges``: a hold at the grid's points dates each command
    up to one step (5 ms) late."""
    dt = np.diff(t_src)
    cum = np.concatenate([[0.0], np.cumsum(values[:-1] * dt)])  # the integral up to each t_src

    def integral(x: np.ndarray) -> np.ndarray:
        k = np.clip(np.searchsorted(t_src, x, side="right") - 1, 0, None)
        return cum[k] + values[k] * (x - t_src[k])

    return np.diff(integral(edges)) / np.diff(edges)


def _search(
    sse_of: Callable[[float], tuple[float, Any]], max_tau_s: float, step_s: float
) -> tuple[float, float, Any]:
    """``(tau, sse, extra)`` of the least ``sse_of(tau)``: over a grid of ``step_s``, then of
    ``FINE_S`` around its best (a 25 ms lag is six steps of the 2.5 ms grid: quantised, it read
    15 ms as 12.5 or 17.5)."""
    best = (math.nan, math.inf, None)
    for tau in np.arange(0.0, max_tau_s + step_s / 2, step_s):
        sse, extra = sse_of(float(tau))
        if sse < best[1]:
            best = (float(tau), sse, extra)
    if not math.isfinite(best[1]):
        return best
    lo, hi = max(0.0, best[0] - step_s), min(max_tau_s, best[0] + step_s)
    for tau in np.arange(lo, hi + FINE_S / 2, FINE_S):
        sse, extra = sse_of(float(tau))
        if sse < best[1]:
            best = (float(tau), sse, extra)
    return best


def fit_lag(
    u: np.ndarray,
    y: np.ndarray,
    max_tau_s: float = MAX_TAU_S,
    step_s: float = 0.0025,
    mask: np.ndarray | None = None,
) -> tuple[float, float, float]:
    """``(tau, sse, explained)`` of the first-order lag ``y ~ k lag(u) + c`` per column (the
    same ``tau`` for all; a gain ``k`` and offset ``c`` of their own, so neither a hover-thrust
    error nor a steady disturbance biases ``tau``), least squares over a grid of ``tau``;
    ``explained`` the share of the variance of ``y`` the best fit explains; ``mask``: the
    samples the fit is judged on (the lag runs over all of them)."""
    if mask is not None:
        y = y[mask]
    yc = y - np.mean(y, axis=0)
    var = float(np.sum(yc * yc))

    def sse_of(tau: float) -> tuple[float, None]:
        sse = 0.0
        for j in range(u.shape[1]):
            x = _first_order(u[:, j], tau)
            if mask is not None:
                x = x[mask]
            x = x - np.mean(x)
            xx = float(np.dot(x, x))
            k = float(np.dot(x, yc[:, j])) / xx if xx > 0 else 0.0
            r = yc[:, j] - k * x
            sse += float(np.dot(r, r))
        return sse, None

    tau, sse, _ = _search(sse_of, max_tau_s, step_s)
    return tau, sse, 1.0 - sse / var if var > 0 else 0.0


def _halves_disagree(name: str, tau: float, h1: float, h2: float) -> Estimate | None:
    """A refusal where the two halves of the flight (interleaved blocks, so each half holds a
    share of every manoeuvre) give lags further apart than ``max(HALVES_S, tau)``: the flight
    does not determine the lag."""
    if abs(h1 - h2) > max(HALVES_S, tau):
        return Estimate.refuse(
            name,
            "s",
            f"the flight's two halves disagree ({h1:.3f} / {h2:.3f} s): it does not determine the lag",
        )
    return None


def _at_the_edge(name: str, tau: float, *halves: float) -> Estimate | None:
    """A refusal where the best lag, or either half's, is the largest the fit tries: the flight
    does not bound it (under a disturbance the fit cannot tell from the command, both halves
    of a 2 kg quad's flight with 50 ms motors went there while the whole read 104 ms)."""
    if max(tau, *halves) >= MAX_TAU_S - FINE_S / 2:
        return Estimate.refuse(
            name,
            "s",
            f"the best lag (whole {tau:.3f} s, halves {', '.join(f'{h:.3f}' for h in halves)} s) reaches "
            f"the fit's largest ({MAX_TAU_S} s): the flight does not determine it",
        )
    return None


def _uncertainty(tau: float, h1: float, h2: float) -> float:
    """Half the halves' spread, or the whole's distance from their mean where that is larger (a
    flat fit's whole can lie outside both halves), and at least the 2.5 ms step of the grid."""
    return max(abs(h1 - h2) / 2.0, abs(tau - 0.5 * (h1 + h2)), 0.0025)


def _runs(ok: np.ndarray, settle: int, min_len: int) -> list[slice]:
    """The stretches of ``ok`` on the grid, each less its first ``settle`` samples unless it
    starts the grid (the response still follows what drove it before), at least ``min_len``
    long."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], ok.astype(np.int8), [0]])))
    out = []
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        a = a if a == 0 else a + settle
        if b - a >= min_len:
            out.append(slice(int(a), int(b)))
    return out


def _settled(ok: np.ndarray) -> np.ndarray:
    mask = np.zeros(ok.size, dtype=bool)
    for r in _runs(ok, int(SETTLE_S * GRID_HZ), int(MIN_RUN_S * GRID_HZ)):
        mask[r] = True
    return mask


def _lag_estimate(
    name: str, t: np.ndarray, u: np.ndarray, y: np.ndarray, ok: np.ndarray, what: str, min_excitation: float
) -> Estimate:
    """``fit_lag`` judged on the settled samples where ``ok``; elsewhere the lag runs on the
    response itself, so that it enters each stretch where the vehicle was."""
    ok = ok & np.all(np.isfinite(u), axis=1) & np.all(np.isfinite(y), axis=1)
    use = _settled(ok)
    if use.sum() < GRID_HZ * 4:
        return Estimate.refuse(name, "s", f"under 4 s of {what} with both command and response")
    spread = float(np.max(np.std(u[use], axis=0)))
    if spread < min_excitation:
        return Estimate.refuse(
            name, "s", f"the {what} command barely moved (std {spread:.3g}): fly a few steps to excite it"
        )
    u = np.where(ok[:, None], u, np.nan_to_num(y))
    tau, _, explained = fit_lag(u, y, mask=use)
    even = (np.floor((t - t[0]) / HALF_BLOCK_S) % 2) == 0
    halves = [fit_lag(u, y, mask=use & even)[0], fit_lag(u, y, mask=use & ~even)[0]]
    if (edge := _at_the_edge(name, tau, *halves)) is not None:
        return edge
    if (bad := _halves_disagree(name, tau, *halves)) is not None:
        return bad
    unc = _uncertainty(tau, *halves)
    return Estimate(
        name, tau, unc, "s",
        f"first-order fit of {use.sum() / GRID_HZ:.1f} s of commanded vs measured {what}, "
        f"{100 * explained:.0f} % of the variance explained, "
        f"interleaved halves {halves[0]:.3f} / {halves[1]:.3f} s",
    )  # fmt: skip


@dataclass(frozen=True)
class LagSegment:
    """One stretch of flight for :func:`fit_lag_velocity`: the motors' command ``u`` (the
    thrust) and ``scale`` the share of it that is vertical (``cos(tilt)``, measured) over each
    interval of the grid's points ``t`` (one more than ``u``), the measured vertical velocity
    ``vs`` at the measurement times ``ts`` inside it, and ``drag`` the drag's regressors there
    (n x 2: the measured vertical velocity and its product with the speed, integrated)."""

    t: np.ndarray
    u: np.ndarray
    scale: np.ndarray
    ts: np.ndarray
    vs: np.ndarray
    drag: np.ndarray

    @staticmethod
    def make(
        t: np.ndarray, u: np.ndarray, scale: np.ndarray, ts: np.ndarray, vs: np.ndarray, speed: np.ndarray
    ) -> LagSegment:
        """With the drag's regressors from the measured velocities themselves (``v_up`` and
        ``|v| v_up``, ``speed`` the measured speed), each velocity's own noise left out of its
        own regressor (the trapezoid rule up to the sample before, that sample's velocity held
        to this one), so that a sample's noise is not on both sides of the fit."""
        cols = []
        for x in (vs, speed * vs):
            trap = np.concatenate([[0.0], np.cumsum(0.5 * (x[1:] + x[:-1]) * np.diff(ts))])
            cols.append(np.concatenate([[0.0], trap[:-1] + x[:-1] * np.diff(ts)]))
        return LagSegment(t, u, scale, ts, vs, np.stack(cols, axis=1))


def _window_groups(
    segments: list[LagSegment], window_s: float, parity: int | None, drift: bool
) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """``(segment, sample indices, orthonormal basis of the window's own terms)`` per window of
    at least 8 samples (``parity``: only the even / odd windows, counted over the flight)."""
    out = []
    base = 0
    for k, seg in enumerate(segments):
        win = np.floor((seg.ts - seg.ts[0]) / window_s).astype(int)
        for w in np.unique(win):
            idx = np.flatnonzero(win == w)
            if idx.size < 8 or (parity is not None and (base + w) % 2 != parity):
                continue
            tt = seg.ts[idx] - seg.ts[idx[0]]
            cols = [np.ones(idx.size), tt] + ([tt * tt] if drift else [])
            out.append((k, idx, np.linalg.qr(np.stack(cols, axis=1))[0]))
        base += int(win.max()) + 1
    return out


def fit_lag_velocity(
    segments: list[LagSegment],
    window_s: float = WINDOW_S,
    max_tau_s: float = MAX_TAU_S,
    step_s: float = 0.0025,
    parity: int | None = None,
    drift: bool = False,
) -> tuple[float, float, float]:
    """``(tau, explained, beta)``: the first-order lag of the commanded acceleration that,
    integrated, best explains the measured vertical velocity (module docstring; ``drift``: the
    window's acceleration offset drifts linearly), ``explained`` the share of the velocity's
    variance within the windows the fit explains, ``beta`` the drag (1/s). The window's own
    terms are projected out first (they do not depend on ``tau``), the gain and drag then
    solved for each ``tau`` of the grid."""
    groups = _window_groups(segments, window_s, parity, drift)
    if not groups:
        return math.nan, 0.0, math.nan

    def residual(cols: list[np.ndarray]) -> np.ndarray:
        return np.concatenate([cols[k][i] - q @ (q.T @ cols[k][i]) for k, i, q in groups])

    yr = residual([seg.vs for seg in segments])
    dr = np.stack([residual([seg.drag[:, j] for seg in segments]) for j in range(2)], axis=1)
    total = sum(float(np.sum((segments[k].vs[i] - np.mean(segments[k].vs[i])) ** 2)) for k, i, _ in groups)

    def sse_of(tau: float) -> tuple[float, float]:
        regs = [np.interp(seg.ts, seg.t, _lag_integral(seg.u, tau, seg.scale)) for seg in segments]
        a = np.column_stack([residual(regs), dr])
        coef = np.linalg.lstsq(a, yr, rcond=None)[0]
        r = yr - a @ coef
        return float(np.dot(r, r)), float(-coef[1])

    tau, sse, beta = _search(sse_of, max_tau_s, step_s)
    return tau, 1.0 - sse / total if total > 0 else 0.0, beta


def _choose_drift(segments: list[LagSegment]) -> tuple[bool, float, float, float]:
    """``(drift, tau, explained, beta)``: the fit with a drift of the acceleration offset per
    window only where the flight needs it (an F test of the residuals: a disturbance varying
    within a window, the mock's paper disturbance or ArduPilot SITL's turbulent wind); in still
    air the extra freedom takes signal from the lag."""
    tau0, ex0, b0 = fit_lag_velocity(segments, drift=False)
    tau1, ex1, b1 = fit_lag_velocity(segments, drift=True)
    windows = len(_window_groups(segments, WINDOW_S, None, False))
    dof = sum(seg.ts.size for seg in segments) - 3 * windows - 2
    if dof <= 0 or ex1 >= 1.0 or not math.isfinite(tau1):
        return False, tau0, ex0, b0
    f = ((1.0 - ex0) - (1.0 - ex1)) / windows / ((1.0 - ex1) / dof)
    return (True, tau1, ex1, b1) if f > DRIFT_F else (False, tau0, ex0, b0)


def thrust_lag(s: FlightSeries, hover: Estimate) -> Estimate:
    """The thrust response lag (module docstring); needs the hover thrust and the attitude."""
    name = "thrust_lag"
    if s.cmd_t.size == 0:
        return Estimate.refuse(name, "s", "no thrust in the log")
    if not hover.ok:
        return Estimate.refuse(name, "s", f"needs the hover thrust ({hover.refused})")
    if s.att_t.size == 0:
        return Estimate.refuse(name, "s", "no attitude in the log")
    span = _airborne_span(s)
    if span is None or span[1] - span[0] < 4.0:
        return Estimate.refuse(name, "s", "under 4 s airborne")
    t = _grid(*span)
    mid = t[:-1] + 0.5 * DT  # u[n] acts over [t_n, t_n+1)
    thrust = _interval_mean(s.cmd_t, s.cmd_thrust, t)
    bz, has_q = _interp(s.att_t, body_z_ned(s.att_q), mid)
    cos_t = bz[:, 2]
    if s.thrust_meaning == "normalized_angle_boost":  # the autopilot gives the motors T / cos
        thrust = thrust / np.maximum(cos_t, 0.1)
    g = s.gravity_m_s2
    u = g * (thrust * cos_t / hover.value - 1.0)  # the commanded vertical acceleration
    ok = (t[:-1] >= s.cmd_t[0]) & has_q & s.commanded_at(mid) & np.isfinite(u)
    runs = _runs(ok, int(SETTLE_S * GRID_HZ), int(MIN_RUN_S * GRID_HZ))
    n = sum(r.stop - r.start for r in runs)
    if n < GRID_HZ * 4:
        return Estimate.refuse(
            name, "s", "under 4 s of vertical acceleration with both command and response, the command flown"
        )
    spread = float(np.std(np.concatenate([u[r] for r in runs])))
    if spread < 0.15:
        return Estimate.refuse(
            name,
            "s",
            f"the thrust command barely moved (std {spread:.3g} m/s^2): fly a few steps to excite it",
        )
    segments = []
    for r in runs:
        pts = slice(r.start, r.stop + 1)  # the points around the intervals
        tr = t[pts]
        inside = (s.pos_t >= tr[0]) & (s.pos_t <= tr[-1])
        if inside.sum() >= 8:
            vel = s.vel[inside]
            segments.append(
                LagSegment.make(
                    tr, thrust[r], cos_t[r], s.pos_t[inside], -vel[:, 2], np.linalg.norm(vel, axis=1)
                )
            )
    drift, tau, explained, beta = _choose_drift(segments)
    h1 = fit_lag_velocity(segments, parity=0, drift=drift)[0]
    h2 = fit_lag_velocity(segments, parity=1, drift=drift)[0]
    if not (math.isfinite(h1) and math.isfinite(h2)):
        return Estimate.refuse(name, "s", "too few velocities in the commanded flight for two halves")
    if (edge := _at_the_edge(name, tau, h1, h2)) is not None:
        return edge
    if (bad := _halves_disagree(name, tau, h1, h2)) is not None:
        return bad
    unc = _uncertainty(tau, h1, h2)
    nv = sum(seg.ts.size for seg in segments)
    return Estimate(
        name, tau, unc, "s",
        f"first-order fit of the commanded vertical acceleration, integrated, to {nv} vertical velocities "
        f"over {n / GRID_HZ:.1f} s of commanded flight ({WINDOW_S} s windows, a drag of {beta:.3g} 1/s, "
        f"{'with' if drift else 'without'} a disturbance drift), {100 * explained:.1f} % of the variance "
        f"explained, interleaved halves {h1:.3f} / {h2:.3f} s",
    )  # fmt: skip


def attitude_lag(s: FlightSeries) -> Estimate:
    """The attitude response lag (module docstring)."""
    name = "attitude_lag"
    if s.att_t.size == 0:
        return Estimate.refuse(name, "s", "no attitude in the log")
    has_cmd_q = s.cmd_q.size > 0 and np.isfinite(s.cmd_q).all(axis=1)
    if s.cmd_t.size == 0 or not np.any(has_cmd_q):
        return Estimate.refuse(name, "s", "no commanded attitude in the log")
    span = _airborne_span(s)
    if span is None or span[1] - span[0] < 4.0:
        return Estimate.refuse(name, "s", "under 4 s airborne")
    t = _grid(*span)
    qc, has = _hold(s.cmd_t[has_cmd_q], s.cmd_q[has_cmd_q], t)
    bz, has_m = _interp(s.att_t, body_z_ned(s.att_q)[:, :2], t)
    u, y = body_z_ned(qc)[:, :2], bz
    return _lag_estimate(name, t, u, y, has & has_m & s.commanded_at(t), "tilt", 0.005)
