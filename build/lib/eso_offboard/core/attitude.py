"""Quaternion and Euler-angle helpers in MAVLink's convention.

``q_wxyz`` rotates local NED to body FRD (as ``ATTITUDE_QUATERNION`` and ``SET_ATTITUDE_TARGET``);
Euler angles are the aerospace ZYX sequence (yaw, then pitch, then roll), in radians. The body z
axis and the thrust direction are in :mod:`eso_offboard.core.setpoint` (``body_z_ned``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from eso_offboard.core.vec3 import Quat


def quat_from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> Quat:
    """ZYX Euler angles (rad) -> unit quaternion ``(w, x, y, z)``, NED -> FRD."""
    cr, sr = math.cos(0.5 * roll_rad), math.sin(0.5 * roll_rad)
    cp, sp = math.cos(0.5 * pitch_rad), math.sin(0.5 * pitch_rad)
    cy, sy = math.cos(0.5 * yaw_rad), math.sin(0.5 * yaw_rad)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def euler_from_quat(q_wxyz: Sequence[float]) -> tuple[float, float, float]:
    """Roll, pitch, yaw (rad, ZYX) of a unit NED -> FRD quaternion."""
    w, x, y, z = q_wxyz[0], q_wxyz[1], q_wxyz[2], q_wxyz[3]
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    return roll, pitch, yaw_from_quat(q_wxyz)


def yaw_from_quat(q_wxyz: Sequence[float]) -> float:
    """Heading (rad, ZYX yaw) of a unit NED -> FRD quaternion."""
    w, x, y, z = q_wxyz[0], q_wxyz[1], q_wxyz[2], q_wxyz[3]
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def normalized(q: Sequence[float]) -> Quat | None:
    """``q`` scaled to unit length, or None if it is not finite or (near) zero."""
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if not math.isfinite(n) or n < 1e-6:
        return None
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)
