"""Position targets flown at a cruise speed, and the mission (waypoint list) the vehicle executes.

Both autopilots fly a goto (PX4 ``navigator/`` reposition and mission items, ArduPilot
``AC_WPNav`` in GUIDED / AUTO) along a straight line with a speed limit. The mock gives the
PX4-style cascade (:mod:`.cascade`) a velocity set-point pointing at the target with a trapezoidal
speed (accelerate at ``ACCEL_M_S2`` to the cruise speed, brake at ``BRAKE_M_S2`` to stop there),
then holds the target as a position set-point. A simplification: no jerk limit, no cross-track
control (the direction is re-aimed from where the vehicle is), no corner cutting or S-curves
(PX4 ``FlightTaskAuto``, ArduPilot ``AC_WPNav`` SCurves).

Mission items follow the MAVLink mission protocol's ``MISSION_ITEM_INT`` fields; the executed
subset (the rest is skipped as done): NAV_WAYPOINT (16, param1 hold time, param2 acceptance
radius), NAV_LOITER_UNLIM (17, holds), NAV_RETURN_TO_LAUNCH (20), NAV_LAND (21), NAV_TAKEOFF (22)
and DO_CHANGE_SPEED (178, param2 m/s). Like PX4's ``navigator/mission.cpp``, a waypoint started on
the ground is preceded by a vertical climb to its altitude.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .cascade import CascadeSetpoint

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
BRAKE_M_S2 = 1.5  # planned braking, below ACCEL_M_S2: the velocity loop lags (no jerk limit)
CAPTURE_M = 0.3  # from here on the target is held as a position set-point
VEL_LAG_S = 0.5  # the mock cascade's velocity response time (tilt dynamics + velocity PI)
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
    """The current leg (``carrot``: where the position set-point is, or the vehicle while it
    flies the leg on velocity), and the mission with its current item."""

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
        self._v = 0.0  # speed of the leg's velocity set-point
        self._captured = False  # within CAPTURE_M of the target: holding it

    # ---- legs ----------------------------------------------------------------------------
    def go(self, start_ned_m: Vec3, target_ned_m: Vec3, speed_m_s: float, yaw_rad: float) -> None:
        """Fly from ``start`` (where the vehicle is) to ``target``; a new leg in flight keeps the
        current speed set-point, a first one starts from rest."""
        if self.target is None:
            self._v = 0.0
        self.carrot = start_ned_m
        self.target = target_ned_m
        self.speed_m_s = max(0.1, speed_m_s)
        self.yaw_rad = yaw_rad
        self._captured = False

    def setpoint(self, dt_s: float, pos_ned_m: Vec3) -> CascadeSetpoint:
        """One estimate interval of the leg: a velocity towards the target, ramped up at
        ``ACCEL_M_S2`` to the cruise speed and braking so as to stop there (from the vehicle's
        own distance); within ``CAPTURE_M`` the target becomes a position set-point and stays so
        until the next leg."""
        if self.target is None:
            return CascadeSetpoint(pos_ned_m=self.carrot, yaw_rad=self.yaw_rad)
        d = tuple(t - p for t, p in zip(self.target, pos_ned_m, strict=True))
        dist = math.sqrt(sum(v * v for v in d))
        if self._captured or dist < CAPTURE_M:
            self._captured, self.carrot, self._v = True, self.target, 0.0
            return CascadeSetpoint(pos_ned_m=self.target, yaw_rad=self.yaw_rad)
        # brake early by the velocity loop's lag: the vehicle's speed trails the set-point
        v_brake = math.sqrt(2.0 * BRAKE_M_S2 * max(0.0, dist - CAPTURE_M - self._v * VEL_LAG_S))
        self._v = min(self._v + ACCEL_M_S2 * max(dt_s, 0.0), self.speed_m_s, v_brake)
        u = tuple(v / dist for v in d)
        self.carrot = pos_ned_m
        vel = tuple(self._v * k for k in u)
        return CascadeSetpoint(vel_ned_m_s=vel, yaw_rad=self.yaw_rad)  # type: ignore[arg-type]

    @property
    def captured(self) -> bool:
        """The leg's target is reached (within ``CAPTURE_M``) and held."""
        return self._captured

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
