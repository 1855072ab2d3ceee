"""The last line before every setpoint leaves the process.

Whatever the estimator and controller computed, nothing non-finite, non-unit or beyond the
configured thrust and tilt limits goes on the wire: such a setpoint is dropped (and counted),
thrust slightly outside the range (rounding) is clamped, a quaternion within 1e-3 of unit length
is renormalised. The guard is independent of the core's saturation on purpose: it checks the
output, not the code that produced it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from eso_offboard.core.vec3 import Quat


@dataclass(slots=True)
class SetpointGuard:
    thrust_min: float = 0.0
    thrust_max: float = 1.0
    max_tilt_rad: float = math.radians(35.0)
    tilt_tolerance_rad: float = math.radians(0.5)
    rejected: int = 0
    clamped: int = 0

    def check(self, q_wxyz: Quat, thrust: float) -> tuple[Quat, float] | None:
        """Return the setpoint to send, or None (and count it) if it must not be sent."""
        if len(q_wxyz) != 4:
            self.rejected += 1
            return None
        w, x, y, z = q_wxyz
        isfinite = math.isfinite
        if not (isfinite(w) and isfinite(x) and isfinite(y) and isfinite(z) and isfinite(thrust)):
            self.rejected += 1
            return None
        n = math.sqrt(w * w + x * x + y * y + z * z)
        if abs(n - 1.0) > 1e-3:
            self.rejected += 1
            return None
        w, x, y, z = w / n, x / n, y / n, z / n
        # NED z of the body z axis: cos(tilt) = R33 = 1 - 2 (x^2 + y^2)
        cos_tilt = max(-1.0, min(1.0, 1.0 - 2.0 * (x * x + y * y)))
        if math.acos(cos_tilt) > self.max_tilt_rad + self.tilt_tolerance_rad:
            self.rejected += 1
            return None
        if thrust < self.thrust_min - 1e-3 or thrust > self.thrust_max + 1e-3:
            self.rejected += 1
            return None
        if not self.thrust_min <= thrust <= self.thrust_max:
            self.clamped += 1
            thrust = min(self.thrust_max, max(self.thrust_min, thrust))
        return (w, x, y, z), thrust


def tilt_rad(q_wxyz: Quat) -> float:
    """Angle between body z (FRD) and NED z for a NED->FRD quaternion."""
    w, x, y, z = q_wxyz
    n2 = w * w + x * x + y * y + z * z
    return math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (x * x + y * y) / n2)))
