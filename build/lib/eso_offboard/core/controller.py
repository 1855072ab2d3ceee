"""The finite-time tracking controller (23) of Wang & Sanyal (after Warier, Sanyal et al.).

With ``e = eta - eta_d``, ``e_mu = mu - mu_d``, ``a = 1 - 1/p`` (``1 < p < 2``)::

    E_eta  = e / (e^T e)^a
    E_eta' = e_mu (e^T e)^(-a) - 2a (e^T e)^(-a-1) (e^T e_mu) e
    s      = e_mu + lambda E_eta
    tau    = -M (sigma^ + g - mu_d' + lambda E_eta' + lambda e) - lambda M P s / (s^T P s)^a

``use_disturbance_estimate=False`` is the paper's baseline (Fig. 1, ``sigma^ = 0``).

Regularisation. ``E_eta'`` grows like ``|e|^(-2a)`` as ``e -> 0`` and ``P s / (s^T P s)^a`` has an
unbounded gain as ``s -> 0``. Both are regularised by adding a square to the norm::

    e^T e   -> e^T e + eps_e^2          (E_eta and E_eta' together: E_eta' stays the exact
                                          time derivative of the regularised E_eta)
    s^T P s -> s^T P s + eps_s^2

Outside ``|e| >> eps_e`` (``s^T P s >> eps_s^2``) the law is (23); inside, it becomes linear
with gains ``eps_e^(-2a)`` and ``eps_s^(-2a)``: convergence into that ball is finite-time,
inside it exponential. Consequences: every output is finite for finite input, ``e = 0`` gives
``E_eta = 0`` and ``s = 0`` gives a zero last term exactly. The defaults (1 mm, 1e-3) keep the
linear gains moderate (10 on ``e``, ~216 1/s on ``s`` with the paper's ``lambda, P``).

Sampled loops: inside the ``eps_s`` ball the last term acts on the velocity error with the rate
``lambda max(P) eps_s^(-2a)``; a loop of period ``dt`` chatters once that rate times ``dt``
approaches 2. :func:`eps_s_for_period` gives ``eps_s = (lambda max(P) dt)^(1/(2a))`` (rate x dt
= 1): 6.4e-4 at 250 Hz, 0.08 at 50 Hz for the paper's gains. Measured on the paper's plant at
50 Hz: RMS velocity error 4.9e-3 m/s with ``eps_s = 1e-3``, 3.6e-4 m/s with 0.08.

Non-finite input (which a healthy loop never passes) yields the hover force ``(0, 0, -M g)``;
:func:`eso_offboard.core.saturation.saturate_force` guards once more downstream.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from eso_offboard.core.params import ParamError, bounded, check_params
from eso_offboard.core.trajectories import TrajectorySample
from eso_offboard.core.vec3 import Vec3


@dataclass(frozen=True, slots=True)
class ControllerParams:
    """Gains of (23). Paper Section V: p 1.2, P diag(12, 12, 12), lambda 1.8."""

    p: float = bounded(1.2, gt=1.0, lt=2.0, doc="exponent p; a = 1 - 1/p")
    p_diag: tuple[float, float, float] = bounded((12.0, 12.0, 12.0), gt=0.0, doc="diagonal of P")
    lam: float = bounded(1.8, gt=0.0, doc="lambda")
    eps_e_m: float = bounded(1e-3, gt=0.0, doc="regularisation of e^T e (m)")
    eps_s: float = bounded(1e-3, gt=0.0, doc="regularisation of s^T P s (sqrt of its units)")
    use_disturbance_estimate: bool = True  # False: (23) with sigma^ = 0, the paper's baseline

    def __post_init__(self) -> None:
        if len(self.p_diag) != 3:
            raise ParamError("p_diag", f"expected 3 values, got {len(self.p_diag)}")
        object.__setattr__(self, "p_diag", tuple(float(x) for x in self.p_diag))
        check_params(self)


def eps_s_for_period(params: ControllerParams, dt_s: float) -> float:
    """The smallest ``eps_s`` whose linear rate inside the ball, times ``dt_s``, is 1 (see above)."""
    if not dt_s > 0.0:
        raise ValueError(f"dt_s must be > 0, got {dt_s!r}")
    a = 1.0 - 1.0 / params.p
    return (params.lam * max(params.p_diag) * dt_s) ** (1.0 / (2.0 * a))


class FiniteTimeController:
    """Eq. (23): ``force_ned_n(pos, vel, ref, sigma) -> tau`` (N, NED), regularised, finite."""

    __slots__ = ("params", "mass_kg", "use_disturbance_estimate", "gravity_m_s2", "_a", "_consts")

    def __init__(
        self,
        params: ControllerParams | None = None,
        mass_kg: float = 1.0,
        use_disturbance_estimate: bool | None = None,
        gravity_m_s2: float = 9.8,
    ) -> None:
        self.params = params if params is not None else ControllerParams()
        if not (math.isfinite(mass_kg) and mass_kg > 0.0):
            raise ParamError("mass_kg", f"must be > 0, got {mass_kg!r}")
        if not (math.isfinite(gravity_m_s2) and gravity_m_s2 >= 0.0):
            raise ParamError("gravity_m_s2", f"must be finite and >= 0, got {gravity_m_s2!r}")
        self.mass_kg = float(mass_kg)
        use = use_disturbance_estimate
        if use is None:
            use = self.params.use_disturbance_estimate
        self.use_disturbance_estimate = bool(use)
        self.gravity_m_s2 = float(gravity_m_s2)
        p = self.params
        self._a = 1.0 - 1.0 / p.p
        px, py, pz = p.p_diag
        self._consts = (self._a, p.lam, p.eps_e_m**2, p.eps_s**2, px, py, pz, self.mass_kg, self.gravity_m_s2)

    def force_ned_n(
        self,
        pos_ned_m: Sequence[float],
        vel_ned_m_s: Sequence[float],
        ref: TrajectorySample,
        sigma_m_s2: Sequence[float],
    ) -> Vec3:
        """The control force tau (N, NED) of (23) for the measured state and the reference."""
        a, lam, ee2, es2, px, py, pz, m, g = self._consts
        rp, rv, ra = ref[0], ref[1], ref[2]
        ex = pos_ned_m[0] - rp[0]
        ey = pos_ned_m[1] - rp[1]
        ez = pos_ned_m[2] - rp[2]
        vx = vel_ned_m_s[0] - rv[0]
        vy = vel_ned_m_s[1] - rv[1]
        vz = vel_ned_m_s[2] - rv[2]
        r2 = ex * ex + ey * ey + ez * ez + ee2
        q = r2**-a  # (e^T e + eps_e^2)^(-a)
        k = 2.0 * a * q * (ex * vx + ey * vy + ez * vz) / r2
        # lambda E_eta' + lambda e
        dx = lam * (q * vx - k * ex + ex)
        dy = lam * (q * vy - k * ey + ey)
        dz = lam * (q * vz - k * ez + ez)
        lq = lam * q
        sx = vx + lq * ex
        sy = vy + lq * ey
        sz = vz + lq * ez
        w = lam * (px * sx * sx + py * sy * sy + pz * sz * sz + es2) ** -a
        if self.use_disturbance_estimate:
            ox, oy, oz = sigma_m_s2[0], sigma_m_s2[1], sigma_m_s2[2]
        else:
            ox = oy = oz = 0.0
        fx = -m * (ox - ra[0] + dx + w * px * sx)
        fy = -m * (oy - ra[1] + dy + w * py * sy)
        fz = -m * (oz + g - ra[2] + dz + w * pz * sz)
        chk = fx + fy + fz
        if chk - chk != 0.0:  # NaN or inf somewhere in the input
            return (0.0, 0.0, -m * g)
        return (fx, fy, fz)
