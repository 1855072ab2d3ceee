"""Thrust and tilt limits on a desired force, with vertical priority (as PX4 does).

A multirotor produces force only along its body ``-z``, with a magnitude in
``[min_thrust_n, max_thrust_n]`` and, by policy, a tilt from the vertical of at most
``max_tilt_rad``. :func:`saturate_force` maps any desired force (N, NED) into that set the way
PX4's ``PositionControl`` does: the vertical (upward) component is kept first, clamped to
``[min_thrust_n, max_thrust_n]``; the horizontal component then gets what is left, limited by
both the tilt (``|F_h| <= F_up tan(max_tilt)``) and the thrust margin
(``|F_h| <= sqrt(max^2 - F_up^2)``), keeping its direction.

Edge cases (documented behaviour, covered by tests):
- a force pointing down or horizontal (``F_up <= min_thrust_n``): the vertical part becomes
  ``min_thrust_n``; the horizontal direction is kept within the tilt limit at that thrust;
- any non-finite component (or components whose sum overflows): the safe fallback
  ``(0, 0, -hover_thrust_n)`` (level, hover thrust clamped to the range), so no NaN or inf
  ever reaches a setpoint;
- a thrust below 1e-12 of ``max_thrust_n`` gets no horizontal part (it has no usable direction).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from eso_offboard.core.fence import FenceConfig
from eso_offboard.core.params import ParamError, bounded, check_params
from eso_offboard.core.setpoint import ThrustModel
from eso_offboard.core.vec3 import Vec3


@dataclass(frozen=True, slots=True)
class ForceLimits:
    """Thrust range (N) and tilt limit (rad). ``hover_thrust_n``: fallback for non-finite input
    (None: the midpoint of the thrust range)."""

    max_thrust_n: float = bounded(gt=0.0)
    min_thrust_n: float = bounded(0.0, ge=0.0)
    max_tilt_rad: float = bounded(math.radians(35.0), ge=0.0, lt=math.pi / 2)
    hover_thrust_n: float | None = bounded(None, gt=0.0)

    def __post_init__(self) -> None:
        check_params(self)
        if not self.min_thrust_n < self.max_thrust_n:
            raise ParamError(
                "min_thrust_n",
                f"must be below max_thrust_n ({self.max_thrust_n:g}), got {self.min_thrust_n:g}",
            )

    @property
    def fallback_force_ned_n(self) -> Vec3:
        h = (
            self.hover_thrust_n
            if self.hover_thrust_n is not None
            else 0.5 * (self.min_thrust_n + self.max_thrust_n)
        )
        return (0.0, 0.0, -min(max(h, self.min_thrust_n), self.max_thrust_n))


@dataclass(frozen=True)
class LimitsConfig:
    """The ``limits`` config section: what the controller may ask for and what the last-line
    guard lets out (both built from here). Thrust range in N; ``null`` derives it from the
    vehicle's ``thrust_min`` / ``thrust_max``."""

    max_tilt_deg: float = bounded(35.0, ge=0.0, lt=90.0)
    max_thrust_n: float | None = bounded(None, gt=0.0)
    min_thrust_n: float | None = bounded(None, ge=0.0)
    fence: FenceConfig = field(default_factory=FenceConfig)

    def force_limits(self, model: ThrustModel) -> ForceLimits:
        """The saturation stage's limits for ``model``."""
        fmax = self.max_thrust_n if self.max_thrust_n is not None else model.force_n(model.thrust_max)
        fmin = self.min_thrust_n if self.min_thrust_n is not None else model.force_n(model.thrust_min)
        return ForceLimits(
            max_thrust_n=fmax,
            min_thrust_n=fmin,
            max_tilt_rad=math.radians(self.max_tilt_deg),
            hover_thrust_n=model.mass_kg * model.gravity_m_s2,
        )


def saturate_force(force_ned_n: Sequence[float], limits: ForceLimits) -> Vec3:
    """The force the vehicle can and may produce closest (vertical first) to ``force_ned_n``."""
    fx, fy, fz = force_ned_n[0], force_ned_n[1], force_ned_n[2]
    chk = fx + fy + fz
    if chk - chk != 0.0:
        return limits.fallback_force_ned_n
    fmax = limits.max_thrust_n
    up = -fz
    if up < limits.min_thrust_n:
        up = limits.min_thrust_n
    elif up > fmax:
        up = fmax
    # below 1e-12 of the range a thrust has no usable direction (and tan * subnormal loses precision)
    hmax = up * math.tan(limits.max_tilt_rad) if up > 1e-12 * fmax else 0.0
    margin2 = fmax * fmax - up * up
    if margin2 < hmax * hmax:
        hmax = math.sqrt(margin2) if margin2 > 0.0 else 0.0
    hn = math.hypot(fx, fy)  # no under/overflow, unlike fx*fx + fy*fy
    if hn > hmax:
        f = hmax / hn
        fx *= f
        fy *= f
    return (fx, fy, -up)
