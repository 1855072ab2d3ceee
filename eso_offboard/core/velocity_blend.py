"""A velocity measurement fused with the derivative of the position measurement. Pure.

The observer (8) is driven by the residual ``psi = eta~ + kappa mu~``, and the disturbance
estimate responds to it like a derivative: at low frequency ``sigma^ ~ s psi / kappa``. White
velocity noise ``n_v`` therefore reaches ``sigma^`` with a spectrum ``omega sigma_v``, while the
same information taken from the position, ``s eta``, carries ``omega sigma_p``: below
``omega_c = sigma_v / sigma_p`` the position is the better velocity measurement, above it the
velocity. The complementary blend::

    mu_b = (omega_c s eta + s mu) / (s + omega_c)

is the low-passed derivative of the position plus the high-passed velocity. Both measure the
same signal, so for consistent measurements (``mu = eta'``) ``mu_b = mu`` exactly: the blend
adds no lag and no bias, only the noise changes.

Discrete form over a sample interval ``dt`` (``a = exp(-omega_c dt)``)::

    v_pos = (eta_k - eta_{k-1}) / dt + (mu_k - mu_{k-1}) / 2
    mu_b,k = a (mu_b,{k-1} + mu_k - mu_{k-1}) + (1 - a) v_pos

``v_pos`` is the velocity at the end of the interval from the position, exact for a constant
acceleration (the chord gives the mid-interval velocity; the half velocity increment moves it
to the end). A constant-acceleration motion is therefore passed unchanged, as in continuous
time.

A position step the velocities do not explain (``|d eta - dt (mu_k + mu_{k-1}) / 2|`` above
:data:`JUMP_M` on an axis: an estimator reset, a glitch the gate let through) would otherwise
reach the velocity as a spike of ``(1 - a) step / dt`` decaying over ``1 / omega_c``; the blend
restarts at that sample instead (the measured velocity, as without the blend). With 1 cm of
position noise the unexplained step of one interval has a standard deviation of ~1.4 cm.
"""

from __future__ import annotations

import math

from eso_offboard.core.params import ParamError
from eso_offboard.core.vec3 import Vec3

JUMP_M = 0.1  # an unexplained position step above this restarts the blend (m)


def crossover_for_noise(pos_noise_m: float, vel_noise_m_s: float) -> float:
    """``omega_c = sigma_v / sigma_p`` (rad/s): where white position noise, differentiated,
    equals white velocity noise (module docstring); 0 (no blend) without position noise."""
    if not (pos_noise_m >= 0.0 and vel_noise_m_s >= 0.0):
        raise ParamError("crossover_for_noise", "need noise levels >= 0")
    return 0.0 if pos_noise_m == 0.0 else vel_noise_m_s / pos_noise_m


class VelocityBlend:
    """The blend above with crossover ``crossover_rad_s`` (0: the measured velocity unchanged)."""

    __slots__ = ("crossover_rad_s", "_prev")

    def __init__(self, crossover_rad_s: float) -> None:
        if not (math.isfinite(crossover_rad_s) and crossover_rad_s >= 0.0):
            raise ParamError("crossover_rad_s", f"must be finite and >= 0, got {crossover_rad_s!r}")
        self.crossover_rad_s = float(crossover_rad_s)
        self._prev: tuple[Vec3, Vec3, Vec3] | None = None  # position, velocity, blended velocity

    def reset(self) -> None:
        """Forget the history: the next sample passes unchanged."""
        self._prev = None

    def blend(self, dt_s: float, pos_ned_m: Vec3, vel_ned_m_s: Vec3) -> Vec3:
        """The blended velocity for a sample ``dt_s`` after the previous one (the measured one
        for the first sample, with no crossover, for ``dt_s <= 0`` or after a position step,
        each of which restarts it)."""
        prev = self._prev
        w = self.crossover_rad_s
        if prev is None or w == 0.0 or not dt_s > 0.0:
            self._prev = (pos_ned_m, vel_ned_m_s, vel_ned_m_s)
            return vel_ned_m_s
        p0, v0, b0 = prev
        h = 0.5 * dt_s
        if any(abs(pos_ned_m[i] - p0[i] - h * (vel_ned_m_s[i] + v0[i])) > JUMP_M for i in range(3)):
            self._prev = (pos_ned_m, vel_ned_m_s, vel_ned_m_s)
            return vel_ned_m_s
        a = math.exp(-w * dt_s)
        out = tuple(
            a * (b0[i] + vel_ned_m_s[i] - v0[i])
            + (1.0 - a) * ((pos_ned_m[i] - p0[i]) / dt_s + 0.5 * (vel_ned_m_s[i] - v0[i]))
            for i in range(3)
        )
        self._prev = (pos_ned_m, vel_ned_m_s, out)  # type: ignore[assignment]
        return out  # type: ignore[return-value]
