"""What the autopilot modules' coordinate-frame and geodesy rules share: the MAVLink numbers
(``MAV_FRAME``, ``POSITION_TARGET_TYPEMASK``), the error a refused target raises, the local
target they return and the two rotations they use. Pure.

Each autopilot module says which ``SET_POSITION_TARGET_LOCAL_NED`` frames it flies and how
(``Autopilot.local_target``), and how it places a global position in its local frame
(``Autopilot.local_ne``); :mod:`eso_offboard.proxy.frames` and :mod:`eso_offboard.proxy.geo`
apply them to a planner's messages.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from eso_offboard.core.vec3 import Quat, Vec3

FRAME_LOCAL_NED, FRAME_LOCAL_OFFSET_NED, FRAME_BODY_NED, FRAME_BODY_OFFSET_NED = 1, 7, 8, 9
FRAME_GLOBAL_INT, FRAME_GLOBAL_RELATIVE_ALT_INT, FRAME_GLOBAL_TERRAIN_ALT_INT = 5, 6, 11
IGNORE_POS, IGNORE_VEL, IGNORE_ACC = 0b111, 0b111 << 3, 0b111 << 6
FORCE, IGNORE_YAW, IGNORE_YAW_RATE = 1 << 9, 1 << 10, 1 << 11


class FrameError(ValueError):
    """A target the autopilot would not fly either (the message says why)."""


class LocalTarget(NamedTuple):
    """A target's groups in local NED (None: absent), as an autopilot module returns them."""

    pos_ned_m: Vec3 | None
    vel_ned_m_s: Vec3 | None
    acc_ned_m_s2: Vec3 | None
    yaw_rad: float | None


def rotate_q(q: Quat, v: Vec3) -> Vec3:
    """``v`` from body FRD to NED by the attitude ``q`` (NED -> FRD, Hamilton)."""
    w, x, y, z = q
    r00, r01, r02 = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)
    r10, r11, r12 = 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
    r20, r21, r22 = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
    return (
        r00 * v[0] + r01 * v[1] + r02 * v[2],
        r10 * v[0] + r11 * v[1] + r12 * v[2],
        r20 * v[0] + r21 * v[1] + r22 * v[2],
    )


def rotate_yaw(yaw: float, v: Vec3) -> Vec3:
    """``v`` rotated about the vertical by ``yaw`` (heading frame -> NED)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return (c * v[0] - s * v[1], s * v[0] + c * v[1], v[2])
