"""Samples as the live link and the log readers yield them, and the plausibility gate.

Both the live runner and the replay consume these types, so an estimate computed offline
matches what the live loop would have computed from the same messages. Times are the vehicle's
``time_boot_ms`` (the autopilot's own clock), never the wall clock.

The gate is pure: it decides from the samples alone, with no clock of its own (QUALITY.md R2,
R7, R10).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from enum import Enum

from eso_offboard.core.vec3 import Quat, Vec3


@dataclass(frozen=True, slots=True)
class PositionSample:
    """``LOCAL_POSITION_NED``: position (m) and velocity (m/s) in local NED."""

    time_boot_ms: int
    pos_ned_m: Vec3
    vel_ned_m_s: Vec3


@dataclass(frozen=True, slots=True)
class AttitudeSample:
    """``ATTITUDE_QUATERNION`` (or ``ATTITUDE`` converted): rotation local NED -> body FRD."""

    time_boot_ms: int
    q_wxyz: Quat


@dataclass(frozen=True, slots=True)
class ThrustSample:
    """A thrust/attitude command seen on the link (``ATTITUDE_TARGET`` / ``SET_ATTITUDE_TARGET``).

    ``thrust`` is the normalized value as sent (its meaning depends on the autopilot, see
    DESIGN.md section 2); ``q_wxyz`` is the commanded attitude, or None where ignored.
    """

    time_boot_ms: int
    thrust: float
    q_wxyz: Quat | None


@dataclass(frozen=True, slots=True)
class ModeSample:
    """The vehicle's HEARTBEAT as seen at ``time_boot_ms`` of the latest vehicle message."""

    time_boot_ms: int
    autopilot: int
    base_mode: int
    custom_mode: int
    system_status: int

    @property
    def armed(self) -> bool:
        return bool(self.base_mode & 128)


class Verdict(Enum):
    ACCEPT = "accept"
    FIRST = "first"  # accepted, first sample (or first after a reset): start the observer here
    GAP = "gap"  # accepted, but after a gap longer than the reset threshold: restart the observer
    REBOOT = "reboot"  # accepted, time_boot_ms went back by more than the reboot threshold
    NON_FINITE = "non_finite"  # rejected
    OUT_OF_BOUNDS = "out_of_bounds"  # rejected: |position| or |velocity| beyond the limits
    DUPLICATE = "duplicate"  # rejected: same time_boot_ms as the last accepted sample
    OUT_OF_ORDER = "out_of_order"  # rejected: older than the last accepted sample (not a reboot)
    JUMP = "jump"  # rejected: position moved further than the velocities allow

    @property
    def accepted(self) -> bool:
        return self in (Verdict.ACCEPT, Verdict.FIRST, Verdict.GAP, Verdict.REBOOT)

    @property
    def restarts(self) -> bool:
        """The observer must be (re)initialised from this sample."""
        return self in (Verdict.FIRST, Verdict.GAP, Verdict.REBOOT)


@dataclass(frozen=True, slots=True)
class GateLimits:
    """Plausibility limits for position samples (see :class:`SampleGate`)."""

    max_abs_pos_m: float = 10_000.0
    max_abs_vel_m_s: float = 100.0
    max_accel_m_s2: float = 50.0  # bounds the position jump allowed between two samples
    jump_margin_m: float = 0.5
    gap_reset_s: float = 1.0  # a longer gap restarts the observer
    reboot_back_s: float = 2.0  # time going back by more than this is a reboot, not reordering


@dataclass(slots=True)
class SampleGate:
    """Decides whether a :class:`PositionSample` may reach the observer.

    Accepted samples have finite, bounded values, strictly increasing ``time_boot_ms`` (within
    one boot) and a position consistent with the previous sample's: the displacement may not
    exceed ``|v| dt + a_max dt^2 / 2 + margin`` with ``|v|`` the larger of the two speeds. A
    rejected sample leaves the gate's state untouched, so one bad sample cannot poison the next.
    """

    limits: GateLimits = field(default_factory=GateLimits)
    counts: Counter[Verdict] = field(default_factory=Counter)
    last: PositionSample | None = None

    def reset(self) -> None:
        """Forget the last sample: the next accepted one is FIRST (counts are kept)."""
        self.last = None

    @property
    def rejected(self) -> int:
        return sum(n for v, n in self.counts.items() if not v.accepted)

    def check(self, s: PositionSample) -> Verdict:
        verdict = self._classify(s)
        self.counts[verdict] += 1
        if verdict.accepted:
            self.last = s
        return verdict

    def _classify(self, s: PositionSample) -> Verdict:
        lim = self.limits
        values = (*s.pos_ned_m, *s.vel_ned_m_s)
        if not all(math.isfinite(v) for v in values):
            return Verdict.NON_FINITE
        if max(abs(v) for v in s.pos_ned_m) > lim.max_abs_pos_m or max(
            abs(v) for v in s.vel_ned_m_s
        ) > lim.max_abs_vel_m_s:
            return Verdict.OUT_OF_BOUNDS
        last = self.last
        if last is None:
            return Verdict.FIRST
        dt_s = (s.time_boot_ms - last.time_boot_ms) * 1e-3
        if dt_s == 0.0:
            return Verdict.DUPLICATE
        if dt_s < 0.0:
            return Verdict.REBOOT if -dt_s > lim.reboot_back_s else Verdict.OUT_OF_ORDER
        if dt_s > lim.gap_reset_s:
            return Verdict.GAP
        speed = max(_norm(s.vel_ned_m_s), _norm(last.vel_ned_m_s))
        allowed = speed * dt_s + 0.5 * lim.max_accel_m_s2 * dt_s * dt_s + lim.jump_margin_m
        if _norm(_sub(s.pos_ned_m, last.pos_ned_m)) > allowed:
            return Verdict.JUMP
        return Verdict.ACCEPT


def _sub(a: Vec3, b: Vec3) -> Vec3:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _norm(a: Vec3) -> float:
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
