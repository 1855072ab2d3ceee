"""Position targets flown at a cruise speed, and the mission (waypoint list) the vehicle executes.

Both autopilots fly a goto (PX4 ``navigator/`` reposition and mission items, ArduPilot
``AC_WPNav`` in GUIDED / AUTO) along a straight line with a speed limit. The mock moves a
"carrot" from where the leg started towards the target with a trapezoidal speed profile (accelerate
at ``ACCEL_M_S2`` to the cruise speed, brake to stop at the target; the carrot waits while the
vehicle lags more than a leash) and gives the PX4-style position cascade (:mod:`.cascade`) the
carrot as position and its velocity as feed-forward. A simplification: no jerk limit, no corner
cutting or S-curves (PX4 ``FlightTaskAuto`` / ArduPilot ``AC_WPNav`` SCurves).

Mission items follow the MAVLink mission protocol's ``MISSION_ITEM_INT`` fields; the executed
subset (the rest is skipped as done): NAV_WAYPOINT (16, param1 hold time, param2 acceptance
radius), NAV_LOITER_UNLIM (17, holds), NAV_RETURN_TO_LAUNCH (20), NAV_LAND (21), NAV_TAKEOFF (22)
and DO_CHANGE_SPEED (178, param2 m/s). Like PX4's ``navigator/mission.cpp``, a waypoint started on
the ground is preceded by a vertical climb to its altitude.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .cascade import NAN, CascadeSetpoint

Vec3 = tuple[float, float, float]

MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_LOITER_UNLIM, MAV_CMD_NAV_RETURN_TO_LAUNCH = 16, 17, 20
MAV_CMD_NAV_LAND, MAV_CMD_NAV_TAKEOFF, MAV_CMD_DO_CHANGE_SPEED = 21, 22, 178
NAV_COMMANDS = (
    MAV_CMD_NAV_WAYPOINT,
    MAV_CMD_NAV_LOITER_UNLIM,
    MAV_CMD_NAV_RETURN_TO_LAUNCH,
    MAV_CMD_NAV_LAND,
    MAV_CMD_NAV_TAKEOFF,
)
ACCEL_M_S2 = 2.5  # ArduPilot WPNAV_ACCEL 250 cm/s^2 (PX4 MPC_ACC_HOR 3 m/s^2)
LEASH_M = 1.0  # the carrot waits while the vehicle trails it by more
DEFAULT_ACCEPT_RADIUS_M = 1.0  # horizontal; PX4 NAV_ACC_RAD is 10 m, ArduPilot WPNAV_RADIUS 2 m
ACCEPT_VERTICAL_M = 0.5


@dataclass
class MissionItem:
    """One stored item; ``x``/``y`` are degrees for global frames, metres for local ones."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: float
    y: float
    z: float
    mission_type: int = 0


class Navigator:
    """The carrot of the current leg, and the mission with its current item."""

    def __init__(self) -> None:
        self.target: Vec3 | None = None
        self.carrot: Vec3 = (0.0, 0.0, 0.0)
        self.speed_m_s = 5.0
        self.yaw_rad = 0.0
        self.items: list[MissionItem] = []
        self.current = 0
        self.events: list[tuple[str, int]] = []  # ("reached" | "current", seq) for the server to send
        self._hold_until: float | None = None
        self._climb_first: Vec3 | None = None  # the vertical leg before a waypoint started landed
        self._v = 0.0  # carrot speed

    # ---- legs ----------------------------------------------------------------------------
    def go(self, start_ned_m: Vec3, target_ned_m: Vec3, speed_m_s: float, yaw_rad: float) -> None:
        """Fly from ``start`` (where the vehicle is, or the previous carrot) to ``target``."""
        self.carrot = self.carrot if self.target is not None and self._near(start_ned_m, 5.0) else start_ned_m
        self.target = target_ned_m
        self.speed_m_s = max(0.1, speed_m_s)
        self.yaw_rad = yaw_rad
        if self.carrot == start_ned_m:
            self._v = 0.0

    def _near(self, pos: Vec3, dist_m: float) -> bool:
        return math.dist(pos, self.carrot) < dist_m

    def setpoint(self, dt_s: float, pos_ned_m: Vec3) -> CascadeSetpoint:
        """Advance the carrot by one estimate interval; the position cascade follows it."""
        if self.target is None:
            return CascadeSetpoint(pos_ned_m=self.carrot, yaw_rad=self.yaw_rad)
        d = tuple(t - c for t, c in zip(self.target, self.carrot, strict=True))
        dist = math.sqrt(sum(v * v for v in d))
        dt = max(dt_s, 0.0)
        lag = math.dist(pos_ned_m, self.carrot)
        # brake for the target as seen from the vehicle too (it trails the carrot)
        to_go = min(dist, math.dist(pos_ned_m, self.target))
        v_max = min(self.speed_m_s, math.sqrt(2.0 * ACCEL_M_S2 * to_go))
        self._v = (
            min(self._v + ACCEL_M_S2 * dt, v_max) if lag < LEASH_M else max(0.0, self._v - ACCEL_M_S2 * dt)
        )
        step = self._v * dt
        if dist <= step or dist < 1e-6:
            self.carrot, self._v = self.target, 0.0
            vel: Vec3 = (NAN, NAN, NAN)
        else:
            u = tuple(v / dist for v in d)
            self.carrot = tuple(c + step * k for c, k in zip(self.carrot, u, strict=True))  # type: ignore[assignment]
            vel = tuple(self._v * k for k in u)  # type: ignore[assignment]
        return CascadeSetpoint(pos_ned_m=self.carrot, vel_ned_m_s=vel, yaw_rad=self.yaw_rad)

    def arrived(self, pos_ned_m: Vec3, radius_m: float = DEFAULT_ACCEPT_RADIUS_M) -> bool:
        if self.target is None:
            return True
        t = self.target
        return (
            math.hypot(pos_ned_m[0] - t[0], pos_ned_m[1] - t[1]) < radius_m
            and abs(pos_ned_m[2] - t[2]) < ACCEPT_VERTICAL_M
        )

    # ---- mission -------------------------------------------------------------------------
    def set_current(self, seq: int) -> None:
        self.current = seq
        self._hold_until = None
        self._climb_first = None
        self.events.append(("current", seq))

    def next_nav_item(self, speed_changes: list[float]) -> MissionItem | None:
        """Skip (and report as reached) non-navigation items from ``current``; DO_CHANGE_SPEED
        speeds go to ``speed_changes``. None when the mission is over."""
        while self.current < len(self.items):
            it = self.items[self.current]
            if it.command in NAV_COMMANDS:
                return it
            if it.command == MAV_CMD_DO_CHANGE_SPEED and it.param2 > 0 and math.isfinite(it.param2):
                speed_changes.append(float(it.param2))
            self.events.append(("reached", it.seq))
            self.set_current(self.current + 1)
        return None

    def begin_waypoint(
        self, pos_ned_m: Vec3, target: Vec3, on_ground: bool, speed: float, yaw: float
    ) -> None:
        if on_ground:
            self._climb_first = (pos_ned_m[0], pos_ned_m[1], target[2])
            self.go(pos_ned_m, self._climb_first, speed, yaw)
            self.target_after_climb = target
        else:
            self.go(pos_ned_m, target, speed, yaw)

    def waypoint_progress(self, pos_ned_m: Vec3, item: MissionItem, now_s: float, speed: float) -> bool:
        """True once the current waypoint is reached and its hold time is over."""
        if self._climb_first is not None:
            if self.arrived(pos_ned_m):
                self._climb_first = None
                self.go(pos_ned_m, self.target_after_climb, speed, self.yaw_rad)
            return False
        radius = item.param2 if item.param2 > 0 and math.isfinite(item.param2) else DEFAULT_ACCEPT_RADIUS_M
        if not self.arrived(pos_ned_m, radius):
            return False
        if self._hold_until is None:
            hold = item.param1 if item.param1 > 0 and math.isfinite(item.param1) else 0.0
            self._hold_until = now_s + hold
        return now_s >= self._hold_until
