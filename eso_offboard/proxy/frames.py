"""A planner's SET_POSITION_TARGET_LOCAL_NED as a local-NED reference target, the way the
identified autopilot would read it. Pure.

Type mask (MAVLink ``POSITION_TARGET_TYPEMASK``): bits 0-2 ignore x/y/z, 3-5 vx/vy/vz, 6-8
ax/ay/az, 9 "force", 10 yaw, 11 yaw rate. A group with every bit set is absent; a group with
some bits set takes the ignored axes from the current reference (position) or as zero (velocity,
acceleration). A force setpoint is refused (PX4 refuses it too). A yaw rate is used when the
yaw is ignored (the reference yaw turns at that rate while targets come,
:class:`~eso_offboard.core.reference.ReferenceShaper`); with a yaw, the yaw wins. A yaw rate is
the same in every frame here (about the vertical).

Frames, as the autopilots' own receivers treat them:

- PX4 (``src/modules/mavlink/mavlink_receiver.cpp``,
  ``handle_message_set_position_target_local_ned``): ``MAV_FRAME_LOCAL_NED`` (1) as is;
  ``MAV_FRAME_BODY_NED`` (8): velocity and acceleration rotated from the body by the vehicle's
  attitude, position ignored; any other frame refused;
- ArduPilot Copter (``ArduCopter/GCS_Mavlink.cpp``, ``SET_POSITION_TARGET_LOCAL_NED``):
  ``MAV_FRAME_LOCAL_NED`` (1) as is; ``MAV_FRAME_LOCAL_OFFSET_NED`` (7): position relative to the
  current position; ``MAV_FRAME_BODY_NED`` (8) and ``MAV_FRAME_BODY_OFFSET_NED`` (9): position
  rotated by the heading and relative to the current position, velocity and acceleration
  rotated by the heading, yaw relative to the current heading; any other frame refused.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from eso_offboard.core.vec3 import Quat, Vec3

FRAME_LOCAL_NED, FRAME_LOCAL_OFFSET_NED, FRAME_BODY_NED, FRAME_BODY_OFFSET_NED = 1, 7, 8, 9
IGNORE_POS, IGNORE_VEL, IGNORE_ACC = 0b111, 0b111 << 3, 0b111 << 6
FORCE, IGNORE_YAW, IGNORE_YAW_RATE = 1 << 9, 1 << 10, 1 << 11


class Target(NamedTuple):
    """A reference target in local NED (None: absent)."""

    pos_ned_m: Vec3 | None
    vel_ned_m_s: Vec3 | None
    acc_ned_m_s2: Vec3 | None
    yaw_rad: float | None
    yaw_rate_rad_s: float | None = None


class FrameError(ValueError):
    """A target the autopilot would not fly either (the message says why)."""


def _group(mask: int, shift: int, values: Vec3, fallback: Vec3) -> Vec3 | None:
    bits = (mask >> shift) & 0b111
    if bits == 0b111:
        return None
    return tuple(fallback[i] if bits & (1 << i) else float(values[i]) for i in range(3))  # type: ignore[return-value]


def _rotate_q(q: Quat, v: Vec3) -> Vec3:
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


def _rotate_yaw(yaw: float, v: Vec3) -> Vec3:
    c, s = math.cos(yaw), math.sin(yaw)
    return (c * v[0] - s * v[1], s * v[0] + c * v[1], v[2])


def target_from(
    autopilot: str,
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
    """The target ``autopilot`` (``px4`` / ``ardupilot``) would fly (module docstring), or
    :class:`FrameError`. Non-finite values in a used field are refused."""
    m = type_mask
    if m & FORCE and (m & IGNORE_ACC) != IGNORE_ACC:
        raise FrameError("force setpoints (type_mask bit 9) are not supported")
    zero = (0.0, 0.0, 0.0)
    p = _group(m, 0, pos, ref_pos_ned_m)
    v = _group(m, 3, vel, zero)
    a = _group(m, 6, acc, zero)
    yaw = None if m & IGNORE_YAW else float(yaw_rad)
    rate = None if m & IGNORE_YAW_RATE or yaw is not None else float(yaw_rate_rad_s)
    if autopilot == "px4":
        if frame == FRAME_LOCAL_NED:
            pass
        elif frame == FRAME_BODY_NED:
            p = None
            v = None if v is None else _rotate_q(vehicle_q_wxyz, v)
            a = None if a is None else _rotate_q(vehicle_q_wxyz, a)
        else:
            raise FrameError(f"coordinate frame {frame} unsupported (PX4 takes 1 LOCAL_NED, 8 BODY_NED)")
    else:
        if frame == FRAME_LOCAL_NED:
            pass
        elif frame == FRAME_LOCAL_OFFSET_NED:
            if p is not None:
                p = tuple(
                    vehicle_pos_ned_m[i] + float(pos[i]) if not m & (1 << i) else p[i] for i in range(3)
                )  # type: ignore[assignment]
        elif frame in (FRAME_BODY_NED, FRAME_BODY_OFFSET_NED):
            hdg = vehicle_yaw_rad
            if p is not None:
                off = tuple(0.0 if m & (1 << i) else float(pos[i]) for i in range(3))
                d = _rotate_yaw(hdg, off)  # type: ignore[arg-type]
                p = tuple(vehicle_pos_ned_m[i] + d[i] if not m & (1 << i) else p[i] for i in range(3))  # type: ignore[assignment]
            v = None if v is None else _rotate_yaw(hdg, v)
            a = None if a is None else _rotate_yaw(hdg, a)
            if yaw is not None:
                yaw = hdg + yaw
        else:
            raise FrameError(
                f"coordinate frame {frame} unsupported (ArduPilot takes 1 LOCAL_NED, 7 LOCAL_OFFSET_NED, "
                "8 BODY_NED, 9 BODY_OFFSET_NED)"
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
