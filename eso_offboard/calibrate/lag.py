"""The thrust and attitude response lags (pure: a :class:`~.series.FlightSeries` in, an
:class:`~.base.Estimate` out).

- **Thrust lag**: the first-order time constant ``tau`` that best maps the commanded vertical
  acceleration ``g (T cos / h - 1)`` onto the measured one (the velocity's derivative), both
  twice integrated against the measured height, with a gain, acceleration offset and drift,
  velocity and position of its own per 1.5 s window (:func:`fit_lag_position`); least squares over a
  grid of ``tau``.
- **Attitude lag**: the same fit from the commanded to the measured tilt (body z's north and
  east components).
"""

from __future__ import annotations

import math

import numpy as np

from eso_offboard.calibrate.base import GRID_HZ, Estimate, _airborne_span, _grid, _hold, body_z_ned
from eso_offboard.calibrate.series import FlightSeries


def _first_order(u: np.ndarray, tau_s: float) -> np.ndarray:
    """``u`` through ``1 / (tau s + 1)`` on the grid, starting at rest on ``u[0]``:
    ``y[n] = a y[n-1] + (1 - a) u[n]``, ``a = exp(-1 / (rate tau))``, evaluated in blocks of
    ``_BLOCK`` samples in closed form (``a^-k`` stays finite within a block)."""
    if tau_s <= 0.0:
        return u.copy()
    a = math.exp(-1.0 / (GRID_HZ * tau_s))
    y = np.empty_like(u)
    k = np.arange(1, _BLOCK + 1)
    up, down = a ** (-k.astype(float)), a ** k.astype(float)
    prev = u[0]
    for start in range(0, u.size, _BLOCK):
        seg = u[start : start + _BLOCK]
        m = seg.size
        acc = np.cumsum((1.0 - a) * seg * up[:m])
        y[start : start + m] = down[:m] * (prev + acc)
        prev = y[start + m - 1]
    return y


_BLOCK = 40  # a^-40 for the shortest lag of the grid (2.5 ms at 200 Hz: a = e^-2) is e^80


def fit_lag(
    u: np.ndarray,
    y: np.ndarray,
    max_tau_s: float = 0.4,
    step_s: float = 0.0025,
    mask: np.ndarray | None = None,
) -> tuple[float, float, float]:
    """``(tau, sse, explained)`` of the first-order lag ``y ~ k lag(u) + c`` per column (the
    same ``tau`` for all; a gain ``k`` and offset ``c`` of their own, so neither a hover-thrust
    error nor a steady disturbance biases ``tau``), least squares over a grid of ``tau``;
    ``explained`` the share of the variance of ``y`` the best fit explains; ``mask``: the
    samples the fit is judged on (the lag runs over all of them)."""
    taus = np.arange(0.0, max_tau_s + step_s / 2, step_s)
    if mask is not None:
        y = y[mask]
    yc = y - np.mean(y, axis=0)
    var = float(np.sum(yc * yc))
    best = (math.nan, math.inf)
    for tau in taus:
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
        if sse < best[1]:
            best = (float(tau), sse)
    return best[0], best[1], 1.0 - best[1] / var if var > 0 else 0.0


def fit_lag_position(
    t: np.ndarray,
    u: np.ndarray,
    ts: np.ndarray,
    ys: np.ndarray,
    window_s: float = 1.5,
    max_tau_s: float = 0.4,
    step_s: float = 0.0025,
    parity: int | None = None,
    drift: bool = True,
) -> tuple[float, float]:
    """``(tau, explained)``: the first-order lag of the acceleration ``u`` (on the grid ``t``)
    that best explains the measured positions ``ys`` at ``ts``, integrated twice, with a gain,
    an acceleration offset and its drift (hover-thrust error, drag, a disturbance varying
    slowly: without the drift the mock's paper disturbance took a 50 ms lag to 330 ms),
    velocity and position of its own per ``window_s`` window (``parity`` 0 / 1: only the even
    / odd windows). In a closed loop the command reacts to the measurement's noise, which
    biases a fit on the measured acceleration (the velocity's derivative, all noise) towards
    short lags; twice integrated the command is far above the position noise."""
    taus = np.arange(0.0, max_tau_s + step_s / 2, step_s)
    dt = 1.0 / GRID_HZ
    win = np.floor((ts - ts[0]) / window_s).astype(int)
    groups = [
        g for g in (np.flatnonzero(win == w) for w in np.unique(win) if parity is None or w % 2 == parity)
        if g.size >= 8
    ]  # fmt: skip
    total = sum(float(np.sum((ys[g] - np.mean(ys[g])) ** 2)) for g in groups)
    best = (math.nan, math.inf)
    for tau in taus:
        xs = np.interp(ts, t, np.cumsum(np.cumsum(_first_order(u, tau)) * dt) * dt)
        sse = 0.0
        for g in groups:
            tt = ts[g] - ts[g][0]
            cols = [xs[g], np.ones(g.size), tt, tt * tt] + ([tt * tt * tt] if drift else [])
            a = np.stack(cols, axis=1)
            r = a @ np.linalg.lstsq(a, ys[g], rcond=None)[0] - ys[g]
            sse += float(np.dot(r, r))
        if sse < best[1]:
            best = (float(tau), sse)
    return best[0], 1.0 - best[1] / total if total > 0 else 0.0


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


HALVES_S = 0.075
HALF_BLOCK_S = 1.5  # the interleaved blocks of the attitude fit's two halves


def _lag_estimate(
    name: str, t: np.ndarray, u: np.ndarray, y: np.ndarray, what: str, min_excitation: float
) -> Estimate:
    ok = np.all(np.isfinite(u), axis=1) & np.all(np.isfinite(y), axis=1)
    t, u, y = t[ok], u[ok], y[ok]
    if t.size < GRID_HZ * 4:
        return Estimate.refuse(name, "s", f"under 4 s of {what} with both command and response")
    spread = float(np.max(np.std(u, axis=0)))
    if spread < min_excitation:
        return Estimate.refuse(
            name, "s", f"the {what} command barely moved (std {spread:.3g}): fly a few steps to excite it"
        )
    tau, _, explained = fit_lag(u, y)
    even = (np.floor((t - t[0]) / HALF_BLOCK_S) % 2) == 0
    halves = [fit_lag(u, y, mask=even)[0], fit_lag(u, y, mask=~even)[0]]
    if (bad := _halves_disagree(name, tau, *halves)) is not None:
        return bad
    unc = max(abs(halves[0] - halves[1]) / 2.0, 0.0025)
    return Estimate(
        name, tau, unc, "s",
        f"first-order fit of {t.size / GRID_HZ:.1f} s of commanded vs measured {what}, "
        f"{100 * explained:.0f} % of the variance explained, "
        f"interleaved halves {halves[0]:.3f} / {halves[1]:.3f} s",
    )  # fmt: skip


DRIFT_F = 3.0  # the F statistic above which the disturbance drift is fitted (about p = 0.001)


def _choose_drift(t: np.ndarray, u: np.ndarray, ts: np.ndarray, ys: np.ndarray) -> tuple[bool, float, float]:
    """``(drift, tau, explained)``: the fit with a drift of the acceleration offset per window
    only where the flight needs it (an F test of the residuals: a disturbance varying within a
    window, the mock's paper disturbance or ArduPilot SITL's turbulent wind); in still air the
    extra freedom takes signal from the lag (the 8 kg hexa's 90 ms read 70 ms with it)."""
    tau0, ex0 = fit_lag_position(t, u, ts, ys, drift=False)
    tau1, ex1 = fit_lag_position(t, u, ts, ys, drift=True)
    windows = len(np.unique(np.floor((ts - ts[0]) / 1.5)))
    dof = ts.size - 6 * windows
    if dof <= 0 or ex1 >= 1.0:
        return False, tau0, ex0
    f = ((1.0 - ex0) - (1.0 - ex1)) / windows / ((1.0 - ex1) / dof)
    return (True, tau1, ex1) if f > DRIFT_F else (False, tau0, ex0)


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
    thrust, has = _hold(s.cmd_t, s.cmd_thrust, t)
    q, has_q = _hold(s.att_t, s.att_q, t)
    cos_t = body_z_ned(q)[:, 2] if s.thrust_meaning != "normalized_angle_boost" else np.ones(t.size)
    g = s.gravity_m_s2
    u = g * (thrust * cos_t / hover.value - 1.0)
    u[~(has & has_q)] = np.nan
    ok = np.isfinite(u)
    if ok.sum() < GRID_HZ * 4:
        return Estimate.refuse(name, "s", "under 4 s of vertical acceleration with both command and response")
    spread = float(np.std(u[ok]))
    if spread < 0.15:
        return Estimate.refuse(
            name,
            "s",
            f"the thrust command barely moved (std {spread:.3g} m/s^2): fly a few steps to excite it",
        )
    u = np.where(ok, u, 0.0)
    inside = (s.pos_t >= t[0]) & (s.pos_t <= t[-1])
    ts, ys = s.pos_t[inside], -s.pos[inside, 2]
    drift, tau, explained = _choose_drift(t, u, ts, ys)
    h1 = fit_lag_position(t, u, ts, ys, parity=0, drift=drift)[0]
    h2 = fit_lag_position(t, u, ts, ys, parity=1, drift=drift)[0]
    if (bad := _halves_disagree(name, tau, h1, h2)) is not None:
        return bad
    unc = max(abs(h1 - h2) / 2.0, 0.0025)
    return Estimate(
        name, tau, unc, "s",
        f"first-order fit of the commanded vertical acceleration, twice integrated, to {ts.size} heights "
        f"({'with' if drift else 'without'} a disturbance drift) "
        f"over {ts[-1] - ts[0]:.1f} s (1.5 s windows), {100 * explained:.1f} % of the variance explained, "
        f"interleaved halves {h1:.3f} / {h2:.3f} s",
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
    qm, has_m = _hold(s.att_t, s.att_q, t)
    u, y = body_z_ned(qc)[:, :2], body_z_ned(qm)[:, :2]
    u[~(has & has_m)] = np.nan
    return _lag_estimate(name, t, u, y, "tilt", 0.005)
