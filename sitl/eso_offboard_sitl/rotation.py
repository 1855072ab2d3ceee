"""Quaternion helpers for the mock vehicle (own implementation, independent of eso_offboard).

Convention (as MAVLink / PX4): ``q_wxyz`` is a Hamilton quaternion whose rotation matrix maps
body FRD vectors to local NED, ``v_ned = R(q) v_frd``. Thrust acts along body ``-z``.
Plain floats: these run every physics step (1 kHz), where tuple arithmetic beats numpy.
"""

from __future__ import annotations

import math

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

IDENTITY: Quat = (1.0, 0.0, 0.0, 0.0)


def mul(a: Quat, b: Quat) -> Quat:
    """Hamilton product ``a * b``."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def conj(q: Quat) -> Quat:
    return (q[0], -q[1], -q[2], -q[3])


def norm(q: Quat) -> float:
    return math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])


def normalize(q: Quat) -> Quat:
    n = norm(q)
    if not n > 1e-12 or not math.isfinite(n):
        return IDENTITY
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def body_z_ned(q: Quat) -> Vec3:
    """Third column of R(q): the body z (down) axis expressed in NED."""
    w, x, y, z = q
    return (2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y))


def rotate(q: Quat, v: Vec3) -> Vec3:
    """``R(q) v`` (body FRD -> NED)."""
    w, x, y, z = q
    vx, vy, vz = v
    # t = 2 * (q_vec x v)
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (
        vx + w * tx + (y * tz - z * ty),
        vy + w * ty + (z * tx - x * tz),
        vz + w * tz + (x * ty - y * tx),
    )


def to_rotvec(q: Quat) -> Vec3:
    """Rotation vector (axis * angle, rad) of ``q``, shortest way (angle in [0, pi])."""
    w, x, y, z = q
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    if s < 1e-9:
        return (2.0 * x, 2.0 * y, 2.0 * z)
    angle = 2.0 * math.atan2(s, w)
    k = angle / s
    return (x * k, y * k, z * k)


def rotvec_between(q: Quat, target: Quat) -> Vec3:
    """``to_rotvec(mul(conj(q), target))``, the body-frame error from ``q`` to ``target``, in one
    call (the plant takes it at every physics step): the same operations, the same result."""
    aw, ax, ay, az = q[0], -q[1], -q[2], -q[3]
    bw, bx, by, bz = target
    w = aw * bw - ax * bx - ay * by - az * bz
    x = aw * bx + ax * bw + ay * bz - az * by
    y = aw * by - ax * bz + ay * bw + az * bx
    z = aw * bz + ax * by - ay * bx + az * bw
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    if s < 1e-9:
        return (2.0 * x, 2.0 * y, 2.0 * z)
    angle = 2.0 * math.atan2(s, w)
    k = angle / s
    return (x * k, y * k, z * k)


def integrate(q: Quat, rates: Vec3, dt_s: float) -> Quat:
    """``normalize(mul(q, from_rotvec(rates * dt_s)))``, ``q`` turned by body rates for ``dt_s``,
    in one call (every physics step): the same operations, the same result."""
    r0, r1, r2 = rates[0] * dt_s, rates[1] * dt_s, rates[2] * dt_s
    angle = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    if angle < 1e-12:
        bw, bx, by, bz = normalize((1.0, 0.5 * r0, 0.5 * r1, 0.5 * r2))
    else:
        sa = math.sin(0.5 * angle) / angle
        bw, bx, by, bz = math.cos(0.5 * angle), r0 * sa, r1 * sa, r2 * sa
    aw, ax, ay, az = q
    return normalize(
        (
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        )
    )


def from_rotvec(r: Vec3) -> Quat:
    angle = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
    if angle < 1e-12:
        return normalize((1.0, 0.5 * r[0], 0.5 * r[1], 0.5 * r[2]))
    s = math.sin(0.5 * angle) / angle
    return (math.cos(0.5 * angle), r[0] * s, r[1] * s, r[2] * s)


def from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> Quat:
    """ZYX (yaw, then pitch, then roll) Euler angles -> quaternion."""
    cr, sr = math.cos(0.5 * roll_rad), math.sin(0.5 * roll_rad)
    cp, sp = math.cos(0.5 * pitch_rad), math.sin(0.5 * pitch_rad)
    cy, sy = math.cos(0.5 * yaw_rad), math.sin(0.5 * yaw_rad)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def to_euler(q: Quat) -> Vec3:
    """Quaternion -> ZYX Euler angles (roll, pitch, yaw) in rad."""
    w, x, y, z = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return (roll, pitch, yaw)


def yaw_of(q: Quat) -> float:
    w, x, y, z = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def tilt_of(q: Quat) -> float:
    """Angle (rad) between body z and NED z."""
    return math.acos(max(-1.0, min(1.0, body_z_ned(q)[2])))


def from_body_z_yaw(body_z: Vec3, yaw_rad: float) -> Quat:
    """Attitude whose body z axis is ``body_z`` (unit, NED) with heading ``yaw_rad``.

    Builds R = [x_B y_B z_B] with x_B = normalize(y_C x z_B), y_C = (-sin yaw, cos yaw, 0), then
    converts the matrix to a quaternion (Shepperd's method).
    """
    zx, zy, zz = body_z
    ycx, ycy = -math.sin(yaw_rad), math.cos(yaw_rad)
    # x_B = y_C x z_B (y_C has no z component)
    xx, xy, xz = ycy * zz, -ycx * zz, ycx * zy - ycy * zx
    n = math.sqrt(xx * xx + xy * xy + xz * xz)
    if n < 1e-9:  # body z horizontal along the yaw direction: pick any orthogonal x
        xx, xy, xz, n = 0.0, 0.0, 1.0, 1.0
    xx, xy, xz = xx / n, xy / n, xz / n
    # y_B = z_B x x_B
    yx, yy, yz = zy * xz - zz * xy, zz * xx - zx * xz, zx * xy - zy * xx
    # R columns: x_B, y_B, z_B -> R[i][j]
    r00, r01, r02 = xx, yx, zx
    r10, r11, r12 = xy, yy, zy
    r20, r21, r22 = xz, yz, zz
    tr = r00 + r11 + r22
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = (0.25 * s, (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s)
    elif r00 > r11 and r00 > r22:
        s = 2.0 * math.sqrt(1.0 + r00 - r11 - r22)
        q = ((r21 - r12) / s, 0.25 * s, (r01 + r10) / s, (r02 + r20) / s)
    elif r11 > r22:
        s = 2.0 * math.sqrt(1.0 + r11 - r00 - r22)
        q = ((r02 - r20) / s, (r01 + r10) / s, 0.25 * s, (r12 + r21) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + r22 - r00 - r11)
        q = ((r10 - r01) / s, (r02 + r20) / s, (r12 + r21) / s, 0.25 * s)
    return normalize(q)


def limit_tilt(q: Quat, max_tilt_rad: float) -> Quat:
    """``q`` with its tilt reduced to ``max_tilt_rad`` (heading kept)."""
    bz = body_z_ned(q)
    tilt = math.acos(max(-1.0, min(1.0, bz[2])))
    if tilt <= max_tilt_rad:
        return q
    h = math.hypot(bz[0], bz[1])
    if h < 1e-12:
        return q
    s = math.sin(max_tilt_rad) / h
    return from_body_z_yaw((bz[0] * s, bz[1] * s, math.cos(max_tilt_rad)), yaw_of(q))
