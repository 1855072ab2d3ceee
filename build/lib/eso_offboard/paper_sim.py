"""Section V of Wang & Sanyal, simulated: plant (6) under controller (23), with and without the ESO.

Plant (6): ``eta' = mu``, ``M mu' = -C mu + M g + tau_d(t) + tau`` with ``M = 2``,
``C = diag(0.01)``, ``tau_d = (6 sin t, 4 cos t, 8 sin t cos t)`` N, the force ``tau`` applied
exactly (no saturation, no attitude loop: the ideal plant of the paper).

Integrator: the controller and the ESO run at a fixed control period ``dt_s`` (1 ms by
default) and ``tau`` is held over it (zero-order hold); the plant is integrated with classical
RK4 over each period with ``tau_d(t)`` evaluated inside the RK4 stages. The ESO is updated at
every period with the exact plant state as its measurement and ``tau / M`` as its input (the
force applied over the period just ended), with its own sub-stepping (``max_substep_s``).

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
from eso_offboard.core.observer import HolderESO
from eso_offboard.core.vec3 import Vec3
from eso_offboard.factory import build_controller, build_observer, build_trajectory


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
        cfg, controller=dataclasses.replace(cfg.controller, use_disturbance_estimate=use_eso)
    )
    observer = build_observer(cfg)
    if observer is None:
        observer = HolderESO(cfg.observer.holder, gravity_m_s2=cfg.vehicle.gravity_m_s2)
    controller = build_controller(cfg)
    traj = build_trajectory(cfg)
    m_kg = cfg.vehicle.mass_kg
    g = cfg.vehicle.gravity_m_s2
    cx, cy, cz = setup.drag_diag
    dt = setup.dt_s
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
    observer.initialize(pos, vel)
    rows: list[tuple[float, ...]] = []
    f_prev: Vec3 = (0.0, 0.0, 0.0)
    for k in range(n + 1):
        t = k * dt
        if k > 0:
            observer.update(dt, pos, vel, (f_prev[0] / m_kg, f_prev[1] / m_kg, f_prev[2] / m_kg))
        ref = traj.sample(t)
        sig = observer.sigma_m_s2
        f = controller.force_ned_n(pos, vel, ref, sig)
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
        f_prev = f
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
