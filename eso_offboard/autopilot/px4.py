"""PX4: modes, engage / hand-back / take-off, parameter checks and encoding, hover prior,
position-target frames and geodesy, log names.

HEARTBEAT ``custom_mode = (main << 16) | (sub << 24)`` (PX4 ``src/modules/commander/px4_custom_mode.h``);
``MAV_CMD_DO_SET_MODE`` takes param1 = 1 (custom mode enabled), param2 = main, param3 = sub.

Position targets as PX4's receiver reads them (``src/modules/mavlink/mavlink_receiver.cpp``,
``handle_message_set_position_target_local_ned``): ``MAV_FRAME_LOCAL_NED`` (1) as is;
``MAV_FRAME_BODY_NED`` (8): velocity and acceleration rotated from the body by the vehicle's
attitude, position ignored; any other frame refused. A global target
(``handle_message_set_position_target_global_int``) is projected around the local origin by
``lib/geo`` (azimuthal equidistant on a sphere of 6371 km).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping

from eso_offboard.autopilot.base import (
    CMD_COMPONENT_ARM_DISARM,
    CMD_DO_SET_MODE,
    CMD_NAV_TAKEOFF,
    Command,
    HoverPrior,
    LogThrust,
    ParamCheck,
    RcState,
    SpeedLimits,
    describe,
    hover_prior_from,
    landed_from_state,
)
from eso_offboard.autopilot.frames import (
    FRAME_BODY_NED,
    FRAME_LOCAL_NED,
    FrameError,
    LocalTarget,
    rotate_q,
)
from eso_offboard.core.vec3 import Quat, Vec3
from eso_offboard.samples import ModeSample

MAV_AUTOPILOT_PX4 = 12

MAIN_MANUAL, MAIN_ALTCTL, MAIN_POSCTL, MAIN_AUTO, MAIN_ACRO, MAIN_OFFBOARD, MAIN_STABILIZED = (
    1,
    2,
    3,
    4,
    5,
    6,
    7,
)
AUTO_TAKEOFF, AUTO_LOITER, AUTO_MISSION, AUTO_RTL, AUTO_LAND = 2, 3, 4, 5, 6

_MAIN = {1: "MANUAL", 2: "ALTCTL", 3: "POSCTL", 4: "AUTO", 5: "ACRO", 6: "OFFBOARD", 7: "STABILIZED",
         8: "RATTITUDE"}  # fmt: skip
_AUTO_SUB = {1: "READY", 2: "TAKEOFF", 3: "LOITER", 4: "MISSION", 5: "RTL", 6: "LAND", 8: "FOLLOW_TARGET",
             9: "PRECLAND", 10: "VTOL_TAKEOFF"}  # fmt: skip
_POSCTL_SUB = {0: "", 1: "ORBIT", 2: "SLOW"}

# vehicle_status.nav_state -> (main, sub), as PX4's commander reports it in HEARTBEAT
_NAV_STATE_TO_MAIN_SUB = {
    0: (1, 0), 1: (2, 0), 2: (3, 0), 3: (4, 4), 4: (4, 3), 5: (4, 5), 6: (3, 2), 10: (5, 0),
    12: (4, 6), 13: (1, 0), 14: (6, 0), 15: (7, 0), 17: (4, 2), 18: (4, 6), 19: (4, 8), 20: (4, 9),
    21: (3, 1), 22: (4, 10),
}  # fmt: skip


def custom_mode(main: int, sub: int = 0) -> int:
    return (main << 16) | (sub << 24)


def custom_mode_from_nav_state(nav_state: int) -> int | None:
    """ULog ``vehicle_status.nav_state`` -> HEARTBEAT ``custom_mode`` (None if unknown)."""
    main_sub = _NAV_STATE_TO_MAIN_SUB.get(nav_state)
    return None if main_sub is None else custom_mode(*main_sub)


OFFBOARD = custom_mode(MAIN_OFFBOARD)
EARTH_RADIUS_M = 6371000.0  # lib/geo CONSTANTS_RADIUS_OF_EARTH
# MAV_PARAM_TYPE UINT8, INT8, UINT16, INT16, UINT32, INT32: what PX4 packs bytewise into the float
_INT_PARAM_TYPES = frozenset((1, 2, 3, 4, 5, 6))


def project_ne(
    origin_lat_deg: float, origin_lon_deg: float, lat_deg: float, lon_deg: float
) -> tuple[float, float]:
    """``lib/geo`` ``map_projection_project``: azimuthal equidistant around the origin."""
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    lat0, lon0 = math.radians(origin_lat_deg), math.radians(origin_lon_deg)
    cos_dlon = math.cos(lon - lon0)
    arg = math.sin(lat0) * math.sin(lat) + math.cos(lat0) * math.cos(lat) * cos_dlon
    c = math.acos(max(-1.0, min(1.0, arg)))
    k = 1.0 if abs(c) < 1e-12 else c / math.sin(c)
    north = k * (math.cos(lat0) * math.sin(lat) - math.sin(lat0) * math.cos(lat) * cos_dlon)
    east = k * math.cos(lat) * math.sin(lon - lon0)
    return north * EARTH_RADIUS_M, east * EARTH_RADIUS_M


class Px4:
    name = "px4"
    display_name = "PX4"
    mav_autopilot = MAV_AUTOPILOT_PX4
    engaged_mode_name = "OFFBOARD"
    needs_prestream = True
    rc_report_rate_hz = 0.0  # Hold holds whatever the RC state: nothing to ask for
    takeoff_in_engaged_mode = False  # take-off is AUTO.TAKEOFF
    # the position controller's limits in OFFBOARD (mc_pos_control PositionControl: velocity
    # saturated at MPC_XY_VEL_MAX / MPC_Z_VEL_MAX_UP / _DN) and the horizontal acceleration
    speed_param_names = ("MPC_XY_VEL_MAX", "MPC_Z_VEL_MAX_UP", "MPC_Z_VEL_MAX_DN", "MPC_ACC_HOR")
    param_names = ("COM_OF_LOSS_T", "COM_OBL_RC_ACT", "MPC_THR_HOVER", "THR_MDL_FAC", *speed_param_names)
    required_params: dict[str, float] = {}
    log_param_names = ("MPC_THR_HOVER", "THR_MDL_FAC")
    mass_param_names = ("SIH_MASS",)  # the simulation-in-hardware airframe's mass
    local_frames = (FRAME_LOCAL_NED, FRAME_BODY_NED)

    def is_engaged(self, mode: ModeSample) -> bool:
        return mode.custom_mode == OFFBOARD

    heartbeat_landed_vehicles: frozenset[str] = frozenset()

    def landed(self, mode: ModeSample | None, landed_state: int | None, vehicle: str = "") -> bool | None:
        """``EXTENDED_SYS_STATE.landed_state`` (PX4 streams it: ``mavlink/streams/EXTENDED_SYS_STATE.hpp``,
        from ``vehicle_land_detected``); PX4's HEARTBEAT ``system_status`` says armed, not landed."""
        return landed_from_state(landed_state)

    def mode_name(self, custom_mode: int, vehicle: str = "") -> str:
        main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
        name = _MAIN.get(main)
        if name is None:
            return f"PX4_MODE_{custom_mode}"
        if main == MAIN_AUTO:
            return f"AUTO.{_AUTO_SUB.get(sub, str(sub))}"
        if main == MAIN_POSCTL and _POSCTL_SUB.get(sub):
            return f"POSCTL.{_POSCTL_SUB[sub]}"
        return name

    def mode_number(self, name: str, vehicle: str = "") -> int | None:
        main_name, _, sub_name = name.partition(".")
        mains = {v: k for k, v in _MAIN.items()}
        main = mains.get(main_name)
        if main is None:
            return None
        subs = {MAIN_AUTO: _AUTO_SUB, MAIN_POSCTL: _POSCTL_SUB}.get(main)
        if not sub_name:
            return custom_mode(main) if main != MAIN_AUTO else None
        if subs is None:
            return None
        sub = {v: k for k, v in subs.items() if v}.get(sub_name)
        return None if sub is None else custom_mode(main, sub)

    def describe_mode(self, vehicle: str, mode: ModeSample | None) -> str:
        return describe(self.mode_name(mode.custom_mode) if mode else "", mode)

    def vehicle_name(self, mav_type: int | None) -> str:
        return "px4"

    def is_multirotor(self, vehicle: str) -> bool:
        return True  # one mode table for every airframe: the replay takes PX4 logs as multirotors

    def decode_param(self, value: float, param_type: int) -> float:
        """PX4 sends integers bytewise inside the float (``MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE``,
        ``src/modules/mavlink/mavlink_parameters.cpp``); a plain cast is accepted too."""
        if param_type in _INT_PARAM_TYPES:
            as_int = struct.unpack("<i", struct.pack("<f", value))[0]
            if not (value.is_integer() and abs(value) < 1e6) or abs(as_int) < 1e6:
                return float(as_int)
        return value

    def hover_prior(self, values: Mapping[str, float | None]) -> HoverPrior:
        """``MPC_THR_HOVER``; in a log, the median of ``hover_thrust_estimate`` (the ULog
        topic of ``mc_hover_thrust_estimator``, stored by the reader under that name) first."""
        candidates = (("hover_thrust_estimate", 1.0), ("MPC_THR_HOVER", 1.0))
        return hover_prior_from(values, candidates, ", set it to the real hover thrust")

    def log_thrust(self, params: Mapping[str, float], mav_type: int | None) -> LogThrust:
        return LogThrust(attitude_targets=True)  # MAVLink's normalised thrust, no tilt scaling

    def local_target(
        self,
        frame: int,
        type_mask: int,
        given_pos: Vec3,
        target: LocalTarget,
        *,
        vehicle_pos_ned_m: Vec3,
        vehicle_q_wxyz: Quat,
        vehicle_yaw_rad: float,
    ) -> LocalTarget:
        if frame == FRAME_LOCAL_NED:
            return target
        if frame == FRAME_BODY_NED:
            v, a = target.vel_ned_m_s, target.acc_ned_m_s2
            return LocalTarget(
                None,
                None if v is None else rotate_q(vehicle_q_wxyz, v),
                None if a is None else rotate_q(vehicle_q_wxyz, a),
                target.yaw_rad,
            )
        raise FrameError(f"coordinate frame {frame} unsupported (PX4 takes 1 LOCAL_NED, 8 BODY_NED)")

    def local_ne(
        self, origin_lat_deg: float, origin_lon_deg: float, lat_deg: float, lon_deg: float
    ) -> tuple[float, float]:
        return project_ne(origin_lat_deg, origin_lon_deg, lat_deg, lon_deg)

    def takeoff_complete(self, mode: ModeSample) -> bool:
        """PX4 switches AUTO.TAKEOFF -> AUTO.LOITER when its take-off altitude is reached."""
        return mode.custom_mode == custom_mode(MAIN_AUTO, AUTO_LOITER)

    def engage_command(self) -> Command:
        return CMD_DO_SET_MODE, (1.0, float(MAIN_OFFBOARD), 0.0)

    def handback_command(self, kind: str, rc: RcState | None = None, now_s: float = 0.0) -> Command:
        """AUTO.LOITER (Hold) or AUTO.LAND whatever the RC state: Hold is the navigator's loiter
        (``src/modules/navigator/loiter.cpp``: ``on_activation`` -> ``set_loiter_position`` ->
        ``setLoiterItemFromCurrentPositionWithBreaking``), a position setpoint the position
        controller flies without any stick input (sticks only take over when moved, with
        ``COM_RC_OVERRIDE``)."""
        sub = {"hold": AUTO_LOITER, "land": AUTO_LAND}[kind]
        return CMD_DO_SET_MODE, (1.0, float(MAIN_AUTO), float(sub))

    def handback_choice(self, kind: str, rc: RcState | None = None, now_s: float = 0.0) -> tuple[str, str]:
        if kind == "land":
            return "AUTO.LAND", "asked to land"
        return "AUTO.LOITER", "PX4's Hold holds its position without a pilot"

    def handback_fallback(self) -> str | None:
        """None: PX4 refuses Hold without a local position and its own failsafe takes over on
        the position loss (``commander`` failsafe: ``COM_POSCTL_NAVL``, Descend or Land)."""
        return None

    def takeoff_commands(self, altitude_m: float) -> list[Command]:
        # Arm, then AUTO.TAKEOFF via NAV_TAKEOFF (param7 is AMSL in PX4; NaN: MIS_TAKEOFF_ALT).
        return [
            (CMD_COMPONENT_ARM_DISARM, (1.0,)),
            (CMD_NAV_TAKEOFF, (0.0, 0.0, 0.0, math.nan, math.nan, math.nan, math.nan)),
        ]

    def check_params(self, values: dict[str, float | None]) -> ParamCheck:
        problems: list[str] = []
        notes: list[str] = []
        loss = values.get("COM_OF_LOSS_T")
        if loss is None:
            problems.append("could not read COM_OF_LOSS_T: the offboard-loss timeout is unknown")
        elif not 0.0 < loss <= 2.0:
            problems.append(
                f"COM_OF_LOSS_T = {loss:g} s: set it within (0, 2] s (PX4 default 1.0) so a dead companion "
                "is caught quickly"
            )
        act = values.get("COM_OBL_RC_ACT")
        if act is not None:
            notes.append(f"COM_OBL_RC_ACT = {act:g} (offboard-loss action)")
        hover = self.hover_prior(values)
        if hover.problem is not None:
            problems.append(hover.problem)
        speeds = SpeedLimits.from_params(values, self.speed_param_names)
        return ParamCheck(tuple(problems), hover.value, values.get("THR_MDL_FAC"), None, tuple(notes), speeds)
