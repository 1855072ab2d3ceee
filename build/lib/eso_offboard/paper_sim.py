"""Section V of Wang & Sanyal, simulated: plant (6) under controller (23), with and without the ESO.

Plant (6): ``eta' = mu``, ``M mu' = -C mu + M g + tau_d(t) + tau`` with ``M = 2``,
``C = diag(0.01)``, ``tau_d = (6 sin t, 4 cos t, 8 sin t cos t)`` N, the force ``tau`` applied
exactly (no saturation, no attitude loop: the ideal plant of the paper).

Integrator: the control loop (:class:`~eso_offboard.core.loop.ControlLoop`, the one that flies)
runs at a fixed control period ``dt_s`` (a whole number of milliseconds, 1 ms by default: samples
carry ``time_boot_ms``) and ``tau`` is held over it (zero-order hold); the plant is integrated with
classical RK4 over each period with ``tau_d(t)`` evaluated inside the RK4 stages. Every period the
loop takes the exact plant state as a sample, and ``tau / M`` of the period just ended as the
ESO's input (``eso_input = "external"``: the force applied, unsaturated), with the ESO's own
sub-stepping (``max_substep_s``).

Initial conditions (the paper gives none): the vehicle at rest at ``eta0 = (5.5, 0.5, 0.5)`` m,
i.e. 0.87 m off the start of the helix (24) ``(5, 0, 0)`` and with a 5 m/s velocity error; the
ESO initialised from the measurement with ``sigma^ = 0``. Both schemes run the ESO; in the
baseline (``use_disturbance_estimate = False``, Fig. 1) it only observes, so its estimation error
is reported for both.

Pure: no I/O; :mod:`eso_offboard.paper_plots` draws the figures, the ``paper`` command writes.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from eso_offboard.config import Config
from eso_offboard.core.loop import LoopConfig
from eso_offboard.core.vec3 import Vec3
from eso_offboard.factory import build_loop
from eso_offboard.samples import PositionSample

MAX_DT_S = 0.05
MAX_DURATION_S = 600.0


def paper_disturbance_n(t_s: float) -> Vec3:
    """tau_d of Section V (N)."""
    s, c = math.sin(t_s), math.cos(t_s)
    return (6.0 * s, 4.0 * c, 8.0 * s * c)


@dataclass(frozen=True)
class PaperSetup:
    """Everything the paper leaves open, with the values used here."""

    duration_s: float = 20.0
    dt_s: float = 0.001
    drag_diag: Vec3 = (0.01, 0.01, 0.01)
    pos0_ned_m: Vec3 = (5.5, 0.5, 0.5)
    vel0_ned_m_s: Vec3 = (0.0, 0.0, 0.0)
    window_s: tuple[float, float] = (10.0, 20.0)

    def __post_init__(self) -> None:
        dt_ms = self.dt_s * 1000.0
        if not (1.0 <= dt_ms <= MAX_DT_S * 1000.0 and abs(dt_ms - round(dt_ms)) < 1e-9):
            raise ValueError(
                f"dt_s must be a whole number of ms in [1, {MAX_DT_S * 1000:g}] ms, got {self.dt_s!r}"
            )
        if not 0.0 < self.duration_s <= MAX_DURATION_S:
            raise ValueError(f"duration_s must be in (0, {MAX_DURATION_S:g}] s, got {self.duration_s!r}")


@dataclass
class SimResult:
    """Time series of one run (arrays of shape (N,) or (N, 3))."""

    t_s: np.ndarray
    pos_ned_m: np.ndarray
    vel_ned_m_s: np.ndarray
    ref_pos_ned_m: np.ndarray
    ref_vel_ned_m_s: np.ndarray
    sigma_true_m_s2: np.ndarray
    sigma_hat_m_s2: np.ndarray
    force_ned_n: np.ndarray

    @property
    def pos_err_m(self) -> np.ndarray:
        return self.pos_ned_m - self.ref_pos_ned_m

    @property
    def vel_err_m_s(self) -> np.ndarray:
        return self.vel_ned_m_s - self.ref_vel_ned_m_s

    @property
    def sigma_err_m_s2(self) -> np.ndarray:
        return self.sigma_true_m_s2 - self.sigma_hat_m_s2


def simulate(
    cfg: Config,
    use_eso: bool,
    setup: PaperSetup | None = None,
    disturbance_n: Callable[[float], Vec3] = paper_disturbance_n,
) -> SimResult:
    """One run of Section V: ``use_eso`` selects (23) with ``sigma^`` (Fig. 2) or without (Fig. 1)."""
    setup = setup or PaperSetup()
    cfg = dataclasses.replace(
        cfg,
        controller=dataclasses.replace(cfg.controller, use_disturbance_estimate=use_eso),
        loop=LoopConfig(eso_input="external", predict=False, ref_lead_s=0.0, stale_s=2.0),
    )
    loop = build_loop(cfg, observe=True)  # the baseline observes without using the estimate
    m_kg = cfg.vehicle.mass_kg
    g = cfg.vehicle.gravity_m_s2
    cx, cy, cz = setup.drag_diag
    dt = setup.dt_s
    dt_ms = round(dt * 1000.0)
    n = int(round(setup.duration_s / dt))

    def accel(t: float, v: Vec3, f: Vec3) -> Vec3:
        d = disturbance_n(t)
        return (
            (-cx * v[0] + d[0] + f[0]) / m_kg,
            (-cy * v[1] + d[1] + f[1]) / m_kg,
            (-cz * v[2] + m_kg * g + d[2] + f[2]) / m_kg,
        )

    def sigma_true(t: float, v: Vec3) -> Vec3:
        d = disturbance_n(t)
        return ((d[0] - cx * v[0]) / m_kg, (d[1] - cy * v[1]) / m_kg, (d[2] - cz * v[2]) / m_kg)

    pos, vel = setup.pos0_ned_m, setup.vel0_ned_m_s
    rows: list[tuple[float, ...]] = []
    for k in range(n + 1):
        t = k * dt
        sp = loop.on_sample(PositionSample(k * dt_ms, pos, vel), t, restart=k == 0)
        assert sp.valid and sp.ref is not None, sp.reason
        f = sp.force_ned_n  # the ideal plant applies (23) exactly: no saturation, no attitude loop
        loop.set_input(t, (f[0] / m_kg, f[1] / m_kg, f[2] / m_kg))
        ref = sp.ref
        sig = loop.sigma_m_s2
        rows.append((t, *pos, *vel, *ref.pos_ned_m, *ref.vel_ned_m_s, *sigma_true(t, vel), *sig, *f))
        if k == n:
            break
        # RK4 over [t, t + dt] with the force held
        p0, v0 = pos, vel
        a1 = accel(t, v0, f)
        v1 = tuple(v0[i] + 0.5 * dt * a1[i] for i in range(3))
        a2 = accel(t + 0.5 * dt, v1, f)
        v2 = tuple(v0[i] + 0.5 * dt * a2[i] for i in range(3))
        a3 = accel(t + 0.5 * dt, v2, f)
        v3 = tuple(v0[i] + dt * a3[i] for i in range(3))
        a4 = accel(t + dt, v3, f)
        pos = tuple(p0[i] + dt / 6.0 * (v0[i] + 2.0 * v1[i] + 2.0 * v2[i] + v3[i]) for i in range(3))
        vel = tuple(v0[i] + dt / 6.0 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i]) for i in range(3))
    a = np.asarray(rows)
    return SimResult(
        t_s=a[:, 0],
        pos_ned_m=a[:, 1:4],
        vel_ned_m_s=a[:, 4:7],
        ref_pos_ned_m=a[:, 7:10],
        ref_vel_ned_m_s=a[:, 10:13],
        sigma_true_m_s2=a[:, 13:16],
        sigma_hat_m_s2=a[:, 16:19],
        force_ned_n=a[:, 19:22],
    )


def window_metrics(res: SimResult, window_s: tuple[float, float]) -> dict[str, float]:
    """RMS / max of the error norms over ``window_s`` (the keys of metrics.json)."""
    sel = (res.t_s >= window_s[0] - 1e-9) & (res.t_s <= window_s[1] + 1e-9)

    def norms(x: np.ndarray) -> np.ndarray:
        return np.linalg.norm(x[sel], axis=1)

    pe, ve, se = norms(res.pos_err_m), norms(res.vel_err_m_s), norms(res.sigma_err_m_s2)
    return {
        "rms_pos_err_m": float(np.sqrt(np.mean(pe**2))),
        "max_pos_err_m": float(np.max(pe)),
        "rms_vel_err_m_s": float(np.sqrt(np.mean(ve**2))),
        "rms_sigma_err_m_s2": float(np.sqrt(np.mean(se**2))),
    }


def run_paper(cfg: Config, setup: PaperSetup | None = None) -> tuple[dict[str, SimResult], dict[str, object]]:
    """Both schemes; returns the runs (``with_eso``, ``without_eso``) and metrics.json's content."""
    setup = setup or PaperSetup()
    runs = {"with_eso": simulate(cfg, True, setup), "without_eso": simulate(cfg, False, setup)}
    metrics: dict[str, object] = {"window_s": [setup.window_s[0], setup.window_s[1]]}
    for name, res in runs.items():
        metrics[name] = window_metrics(res, setup.window_s)
    return runs, metrics
