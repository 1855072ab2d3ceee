"""A planner's SET_POSITION_TARGET_LOCAL_NED as a local-NED reference target, the way the
identified autopilot would read it. Pure.

Type mask (MAVLink ``POSITION_TARGET_TYPEMASK``): bits 0-2 ignore x/y/z, 3-5 vx/vy/vz, 6-8
ax/ay/az, 9 "force", 10 yaw, 11 yaw rate. A group with every bit set is absent; a group with
some bits set takes the ignored axes from the current reference (position) or as zero (velocity,
acceleration). A force setpoint is refused (PX4 refuses it too). A yaw rate is used when the
yaw is ignored (the reference yaw turns at that rate while targets come,
:class:`~eso_offboard.core.reference.ReferenceShaper`); with a yaw, the yaw wins. A yaw rate is
the same in every frame here (about the vertical).

Frames are the identified autopilot's: its module says which it takes and how
(``Autopilot.local_target``: PX4's ``mavlink_receiver.cpp``, ArduCopter's ``GCS_Mavlink.cpp``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from eso_offboard.autopilot import Autopilot, autopilot_for
from eso_offboard.autopilot.frames import (
    FORCE,
    FRAME_BODY_NED,
    FRAME_BODY_OFFSET_NED,
    FRAME_LOCAL_NED,
    FRAME_LOCAL_OFFSET_NED,
    IGNORE_ACC,
    IGNORE_POS,
    IGNORE_VEL,
    IGNORE_YAW,
    IGNORE_YAW_RATE,
    FrameError,
    LocalTarget,
)
from eso_offboard.core.vec3 import Quat, Vec3

# the MAVLink numbers, for callers of this module
__all__ = ["FORCE", "FRAME_BODY_NED", "FRAME_BODY_OFFSET_NED", "FRAME_LOCAL_NED", "FRAME_LOCAL_OFFSET_NED",
           "IGNORE_ACC", "IGNORE_POS", "IGNORE_VEL", "IGNORE_YAW", "IGNORE_YAW_RATE", "FrameError", "Target",
           "target_from"]  # fmt: skip


class Target(NamedTuple):
    """A reference target in local NED (None: absent)."""

    pos_ned_m: Vec3 | None
    vel_ned_m_s: Vec3 | None
    acc_ned_m_s2: Vec3 | None
    yaw_rad: float | None
    yaw_rate_rad_s: float | None = None


def _group(mask: int, shift: int, values: Vec3, fallback: Vec3) -> Vec3 | None:
    bits = (mask >> shift) & 0b111
    if bits == 0b111:
        return None
    return tuple(fallback[i] if bits & (1 << i) else float(values[i]) for i in range(3))  # type: ignore[return-value]


def target_from(
    autopilot: Autopilot | str,
    frame: int,
    type_mask: int,
    pos: Vec3,
    vel: Vec3,
    acc: Vec3,
    yaw_rad: float,
    *,
    vehicle_pos_ned_m: Vec3,
    vehicle_q_wxyz: Quat,
    vehicle_yaw_rad: float,
    ref_pos_ned_m: Vec3,
    yaw_rate_rad_s: float = 0.0,
) -> Target:
    """The target ``autopilot`` (its module, or its name) would fly (module docstring), or
    :class:`FrameError`. Non-finite values in a used field are refused; an autopilot that is
    not registered raises :class:`~eso_offboard.autopilot.UnsupportedAutopilot`."""
    ap = autopilot_for(autopilot) if isinstance(autopilot, str) else autopilot
    m = type_mask
    if m & FORCE and (m & IGNORE_ACC) != IGNORE_ACC:
        raise FrameError("force setpoints (type_mask bit 9) are not supported")
    zero = (0.0, 0.0, 0.0)
    p = _group(m, 0, pos, ref_pos_ned_m)
    v = _group(m, 3, vel, zero)
    a = _group(m, 6, acc, zero)
    yaw = None if m & IGNORE_YAW else float(yaw_rad)
    rate = None if m & IGNORE_YAW_RATE or yaw is not None else float(yaw_rate_rad_s)
    p, v, a, yaw = ap.local_target(
        frame,
        m,
        pos,
        LocalTarget(p, v, a, yaw),
        vehicle_pos_ned_m=vehicle_pos_ned_m,
        vehicle_q_wxyz=vehicle_q_wxyz,
        vehicle_yaw_rad=vehicle_yaw_rad,
    )
    for name, vec in (("position", p), ("velocity", v), ("acceleration", a)):
        if vec is not None and not all(math.isfinite(c) for c in vec):
            raise FrameError(f"non-finite {name} {vec}")
    if yaw is not None and not math.isfinite(yaw):
        raise FrameError(f"non-finite yaw {yaw}")
    if rate is not None and not math.isfinite(rate):
        raise FrameError(f"non-finite yaw rate {rate}")
    if p is None and v is None and a is None and yaw is None and rate is None:
        raise FrameError(f"type_mask {m:#06x} ignores everything")
    return Target(p, v, a, yaw, rate)  # type: ignore[arg-type]
