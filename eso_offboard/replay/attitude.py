"""Attitude helpers for the readers: Euler angles to quaternions, in the convention of MAVLink.

``q_wxyz`` rotates local NED to body FRD (as ``ATTITUDE_QUATERNION`` and ``SET_ATTITUDE_TARGET``);
Euler angles are the aerospace ZYX sequence (yaw, then pitch, then roll), in radians.
"""

from __future__ import annotations

import math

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


def normalized(q: tuple[float, float, float, float]) -> Quat | None:
    """``q`` scaled to unit length, or None if it is not finite or (near) zero."""
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if not math.isfinite(n) or n < 1e-6:
        return None
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def body_z_down_component(q: Quat) -> float:
    """``cos(tilt)``: the NED z component of the body z axis (1 when level, 0 at 90 deg)."""
    w, x, y, z = q
    return 1.0 - 2.0 * (x * x + y * y)


def thrust_dir_ned(q: Quat) -> tuple[float, float, float]:
    """Unit vector of the thrust direction (body -z) in NED for attitude ``q`` (NED -> FRD)."""
    w, x, y, z = q
    # third column of R(q) (body z in NED), negated
    return (-2.0 * (x * z + w * y), -2.0 * (y * z - w * x), -(1.0 - 2.0 * (x * x + y * y)))
