"""ArduPilot (Copter first): modes, engage / hand-back / take-off, parameter checks, hover
prior, position-target frames and geodesy, log names and thrust.

HEARTBEAT ``custom_mode`` is the vehicle's mode number, whose meaning depends on the vehicle
(ArduCopter ``mode.h``, ArduSub ``mode.h``, ArduPlane ``mode.h``, Rover ``mode.h``).

Position targets as ArduCopter reads them (``ArduCopter/GCS_Mavlink.cpp``,
``SET_POSITION_TARGET_LOCAL_NED``): ``MAV_FRAME_LOCAL_NED`` (1) as is;
``MAV_FRAME_LOCAL_OFFSET_NED`` (7): position relative to the current position;
``MAV_FRAME_BODY_NED`` (8) and ``MAV_FRAME_BODY_OFFSET_NED`` (9): position rotated by the
heading and relative to the current position, velocity and acceleration rotated by the heading,
yaw relative to the current heading; any other frame refused. A global target
(``SET_POSITION_TARGET_GLOBAL_INT``) is placed from the EKF origin by
``Location::get_distance_NE`` (``AP_Common/Location.cpp``: latitude and longitude differences
scaled by ``LOCATION_SCALING_FACTOR``, longitude by the cosine of the mean latitude).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from eso_offboard.autopilot.base import (
    CMD_COMPONENT_ARM_DISARM,
    CMD_DO_SET_MODE,
    CMD_NAV_TAKEOFF,
    MAV_STATE_ACTIVE,
    MAV_STATE_STANDBY,
    RC_FRESH_S,
    RC_UNKNOWN_RSSI,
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
    FRAME_BODY_OFFSET_NED,
    FRAME_LOCAL_NED,
    FRAME_LOCAL_OFFSET_NED,
    FrameError,
    LocalTarget,
    rotate_yaw,
)
from eso_offboard.core.attitude_shaping import ARDUPILOT_PARAMS as SHAPING_PARAMS
from eso_offboard.core.attitude_shaping import ShapingParams
from eso_offboard.core.vec3 import Quat, Vec3
from eso_offboard.samples import ModeSample

MAV_AUTOPILOT_ARDUPILOTMEGA = 3
GUIDED, LOITER, LAND, BRAKE, GUIDED_NOGPS = 4, 5, 9, 17, 20
RC_THROTTLE_INDEX = 2  # channel 3 (RCMAP_THROTTLE's default)
# LOITER holds its altitude only with the throttle stick in the mid deadband: THR_DZ (default
# 100 of the stick's 0..1000) around 500 (Attitude.cpp get_pilot_desired_climb_rate), on a
# 1000-2000 us channel 1400-1600 us
RC_THROTTLE_HOLD_US = (1400, 1600)
GUID_OPTIONS_SET_ATTITUDE_TARGET_THROTTLE = 8  # bit 3: SET_ATTITUDE_TARGET thrust is throttle

MODES = {
    "copter": {0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 5: "LOITER", 6: "RTL",
               7: "CIRCLE", 9: "LAND", 11: "DRIFT", 13: "SPORT", 14: "FLIP", 15: "AUTOTUNE", 16: "POSHOLD",
               17: "BRAKE", 18: "THROW", 19: "AVOID_ADSB", 20: "GUIDED_NOGPS", 21: "SMART_RTL",
               22: "FLOWHOLD", 23: "FOLLOW", 24: "ZIGZAG", 25: "SYSTEMID", 26: "AUTOROTATE",
               27: "AUTO_RTL", 28: "TURTLE"},
    "sub": {0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 7: "CIRCLE", 9: "SURFACE",
            16: "POSHOLD", 19: "MANUAL", 20: "MOTOR_DETECT", 21: "SURFTRAK"},
    "plane": {0: "MANUAL", 1: "CIRCLE", 2: "STABILIZE", 3: "TRAINING", 4: "ACRO", 5: "FBWA", 6: "FBWB",
              7: "CRUISE", 8: "AUTOTUNE", 10: "AUTO", 11: "RTL", 12: "LOITER", 13: "TAKEOFF",
              14: "AVOID_ADSB", 15: "GUIDED", 17: "QSTABILIZE", 18: "QHOVER", 19: "QLOITER", 20: "QLAND",
              21: "QRTL", 22: "QAUTOTUNE", 23: "QACRO", 24: "THERMAL"},
    "rover": {0: "MANUAL", 1: "ACRO", 3: "STEERING", 4: "HOLD", 5: "LOITER", 6: "FOLLOW", 7: "SIMPLE",
              8: "DOCK", 9: "CIRCLE", 10: "AUTO", 11: "RTL", 12: "SMART_RTL", 15: "GUIDED"},
}  # fmt: skip

# HEARTBEAT type (MAV_TYPE) -> the firmware whose mode table applies
# (MAV_TYPE_VTOL_* 19-25 run ArduPlane: a QuadPlane uses the plane's mode numbers)
_MAV_TYPE_VEHICLE = {1: "plane", 10: "rover", 11: "rover", 12: "sub"} | {t: "plane" for t in range(19, 26)}
# the firmware's name in a DataFlash log's first MSG texts -> its mode table and MAV_TYPE
FIRMWARE_NAMES = (
    ("ArduSub", "sub", 12),
    ("ArduPlane", "plane", 1),
    ("Rover", "rover", 10),
    ("ArduCopter", "copter", 2),
)
# quad, coax, heli, hexa, octo, tri, dodeca, deca
MULTIROTOR_MAV_TYPES = frozenset({2, 3, 4, 13, 14, 15, 29, 35})
_CLIMB_RATE_NOTE = (
    "attitude targets ignored as thrust: GUID_OPTIONS bit 3 not set (or not in the log), "
    "so ArduPilot read their thrust as a climb-rate demand"
)
# AP_Common/Location.h: metres per 1e-7 degree (a sphere of 6378.1 km)
LOCATION_SCALING_FACTOR = 0.011131884502145034


def distance_ne(
    origin_lat_deg: float, origin_lon_deg: float, lat_deg: float, lon_deg: float
) -> tuple[float, float]:
    """``Location::get_distance_NE`` from the origin (``Location::diff_longitude`` wraps)."""
    dlat_e7 = (lat_deg - origin_lat_deg) * 1e7
    dlon_deg = (lon_deg - origin_lon_deg + 180.0) % 360.0 - 180.0
    scale = max(0.01, math.cos(math.radians((lat_deg + origin_lat_deg) / 2.0)))
    return dlat_e7 * LOCATION_SCALING_FACTOR, dlon_deg * 1e7 * LOCATION_SCALING_FACTOR * scale


def pilot_at_sticks(rc: RcState | None, now_s: float) -> tuple[bool, str]:
    """Whether ArduCopter's LOITER would hold with the pilot's RC as the vehicle reports it, and
    why (the one place the hold mode is chosen: :meth:`ArduPilot.handback_command`).

    LOITER follows the sticks: its climb rate is the throttle stick's (``mode_loiter.cpp`` run:
    ``get_pilot_desired_climb_rate(channel_throttle->get_control_in())``), so with no pilot, or
    the stick at the bottom, it descends to the ground (recorded on a real SITL, issue 24).
    BRAKE holds without one: ``ArduCopter/mode_brake.cpp`` run sets the
    desired horizontal velocity to zero and the altitude target from a zero climb rate
    (``set_alt_target_from_climb_rate_ff(0.0f, ...)``), reading no stick; it leaves only on a
    mode change (the pilot's switch, a GCS) or a failsafe. So LOITER only when all of: SYS_STATUS
    reports the RC receiver present and healthy (not in radio failsafe), RC_CHANNELS is fresh
    with channels and a signal (``rssi`` not 0), and the throttle channel sits in LOITER's
    hold band; otherwise (nothing reported included) BRAKE."""
    if rc is None or (rc.receiver_present is None and rc.channel_count is None):
        return False, "the vehicle reports no RC state: BRAKE holds without a pilot"
    if now_s - rc.status_s <= RC_FRESH_S and rc.receiver_present is not None:
        if not rc.receiver_present:
            return False, "no RC receiver (SYS_STATUS): BRAKE holds without a pilot"
        if not rc.receiver_healthy:
            return False, "RC receiver in failsafe (SYS_STATUS): BRAKE holds without a pilot"
    if rc.channel_count is None or now_s - rc.channels_s > RC_FRESH_S:
        return False, "no recent RC_CHANNELS: the throttle stick is unknown, BRAKE holds without a pilot"
    if rc.channel_count <= RC_THROTTLE_INDEX or len(rc.channels_us) <= RC_THROTTLE_INDEX:
        return False, f"RC_CHANNELS reports {rc.channel_count} channels: no throttle, BRAKE holds"
    if rc.rssi == 0:
        return False, "RC signal lost (RC_CHANNELS rssi 0): BRAKE holds without a pilot"
    thr = rc.channels_us[RC_THROTTLE_INDEX]
    lo, hi = RC_THROTTLE_HOLD_US
    if not lo <= thr <= hi:
        return False, (
            f"throttle stick at {thr} us, outside LOITER's hold band {lo}-{hi} us "
            f"(LOITER would {'descend' if thr < lo else 'climb'}): BRAKE"
        )
    sig = "" if rc.rssi in (None, RC_UNKNOWN_RSSI) else f", rssi {rc.rssi}"
    return True, f"a pilot's RC is live (throttle {thr} us{sig}): LOITER, the sticks fly it"


class ArduPilot:
    name = "ardupilot"
    display_name = "ArduPilot"
    mav_autopilot = MAV_AUTOPILOT_ARDUPILOTMEGA
    engaged_mode_name = "GUIDED"
    needs_prestream = False
    # ArduCopter takes off from NAV_TAKEOFF in GUIDED only (``Mode::do_user_takeoff``)
    takeoff_in_engaged_mode = True
    # AC_WPNav's speeds and acceleration (cm/s, cm/s/s), which GUIDED's position targets fly with
    speed_param_names = ("WPNAV_SPEED", "WPNAV_SPEED_UP", "WPNAV_SPEED_DN", "WPNAV_ACCEL")
    # AC_AttitudeControl's input shaping, which the loop predicts over (core/attitude_shaping.py)
    param_names = ("GUID_OPTIONS", "GUID_TIMEOUT", "MOT_THST_HOVER", "ATC_ANGLE_BOOST")
    param_names += (*speed_param_names, *SHAPING_PARAMS)
    required_params = {"GUID_OPTIONS": float(GUID_OPTIONS_SET_ATTITUDE_TARGET_THROTTLE)}
    # THR_MID: ArduCopter 3.3's hover throttle (0..1000), before MOT_THST_HOVER
    log_param_names = ("MOT_THST_HOVER", "ATC_ANGLE_BOOST", "GUID_OPTIONS", "THR_MID")
    mass_param_names: tuple[str, ...] = ()
    rc_report_rate_hz = 2.0  # RC_CHANNELS and SYS_STATUS, for the hand-back's choice (pilot_at_sticks)
    local_frames = (FRAME_LOCAL_NED, FRAME_LOCAL_OFFSET_NED, FRAME_BODY_NED, FRAME_BODY_OFFSET_NED)

    def is_engaged(self, mode: ModeSample) -> bool:
        return mode.custom_mode in (GUIDED, GUIDED_NOGPS)

    heartbeat_landed_vehicles = frozenset({"copter"})

    def landed(
        self, mode: ModeSample | None, landed_state: int | None, vehicle: str = "copter"
    ) -> bool | None:
        """ArduCopter's HEARTBEAT: ``system_status`` STANDBY while ``land_complete``, ACTIVE
        otherwise, CRITICAL in a failsafe (not known) (``ArduCopter/GCS_MAVLink_Copter.cpp``
        ``vehicle_system_status``); its default streams carry no EXTENDED_SYS_STATE, which it
        sends only when asked (``GCS_Common.cpp`` ``send_extended_sys_state``), and then counts
        first. The other firmwares' ``system_status`` means something else."""
        state = landed_from_state(landed_state)
        if state is not None or mode is None or (vehicle or "copter") not in self.heartbeat_landed_vehicles:
            return state
        return {MAV_STATE_STANDBY: True, MAV_STATE_ACTIVE: False}.get(mode.system_status)

    def mode_name(self, custom_mode: int, vehicle: str = "copter") -> str:
        table = MODES.get(vehicle or "copter")
        if table is None:
            return f"MODE_{custom_mode}"
        return table.get(custom_mode, f"MODE_{custom_mode}")

    def mode_number(self, name: str, vehicle: str = "copter") -> int | None:
        table = MODES.get(vehicle or "copter", {})
        return next((number for number, n in table.items() if n == name), None)

    def describe_mode(self, vehicle: str, mode: ModeSample | None) -> str:
        return describe(self.mode_name(mode.custom_mode, vehicle) if mode else "", mode)

    def vehicle_name(self, mav_type: int | None) -> str:
        return _MAV_TYPE_VEHICLE.get(mav_type if mav_type is not None else -1, "copter")

    def is_multirotor(self, vehicle: str) -> bool:
        return vehicle == "copter"

    def decode_param(self, value: float, param_type: int) -> float:
        return value  # ArduPilot casts every value to the float (GCS_Param.cpp)

    def hover_prior(self, values: Mapping[str, float | None]) -> HoverPrior:
        """``MOT_THST_HOVER``; in an older log, ``THR_MID`` (0..1000) / 1000."""
        return hover_prior_from(values, (("MOT_THST_HOVER", 1.0), ("THR_MID", 1000.0)))

    def log_thrust(self, params: Mapping[str, float], mav_type: int | None) -> LogThrust:
        """Attitude targets are thrust only with ``GUID_OPTIONS`` bit 3 (else ArduPilot reads
        their thrust as a climb rate), divided by ``cos(tilt)`` unless ``ATC_ANGLE_BOOST`` is 0;
        a multirotor's ``VFR_HUD.throttle`` is its motor throttle."""
        guided_throttle = int(params.get("GUID_OPTIONS", 0)) & GUID_OPTIONS_SET_ATTITUDE_TARGET_THROTTLE != 0
        return LogThrust(
            attitude_targets=guided_throttle,
            motor_throttle=mav_type in MULTIROTOR_MAV_TYPES,
            angle_boost=params.get("ATC_ANGLE_BOOST", 1.0) != 0.0,
            note="" if guided_throttle else _CLIMB_RATE_NOTE,
        )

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
        m = type_mask
        p, v, a, yaw = target
        if frame == FRAME_LOCAL_NED:
            return target
        if frame == FRAME_LOCAL_OFFSET_NED:
            if p is not None:
                p = tuple(
                    vehicle_pos_ned_m[i] + float(given_pos[i]) if not m & (1 << i) else p[i] for i in range(3)
                )  # type: ignore[assignment]
            return LocalTarget(p, v, a, yaw)
        if frame in (FRAME_BODY_NED, FRAME_BODY_OFFSET_NED):
            hdg = vehicle_yaw_rad
            if p is not None:
                off = tuple(0.0 if m & (1 << i) else float(given_pos[i]) for i in range(3))
                d = rotate_yaw(hdg, off)  # type: ignore[arg-type]
                p = tuple(vehicle_pos_ned_m[i] + d[i] if not m & (1 << i) else p[i] for i in range(3))  # type: ignore[assignment]
            return LocalTarget(
                p,
                None if v is None else rotate_yaw(hdg, v),
                None if a is None else rotate_yaw(hdg, a),
                None if yaw is None else hdg + yaw,
            )
        raise FrameError(
            f"coordinate frame {frame} unsupported (ArduPilot takes 1 LOCAL_NED, 7 LOCAL_OFFSET_NED, "
            "8 BODY_NED, 9 BODY_OFFSET_NED)"
        )

    def local_ne(
        self, origin_lat_deg: float, origin_lon_deg: float, lat_deg: float, lon_deg: float
    ) -> tuple[float, float]:
        return distance_ne(origin_lat_deg, origin_lon_deg, lat_deg, lon_deg)

    def takeoff_complete(self, mode: ModeSample) -> bool:
        return False  # ArduPilot stays in GUIDED: judged from the altitude alone

    def engage_command(self) -> Command:
        return CMD_DO_SET_MODE, (1.0, float(GUIDED))

    def handback_command(self, kind: str, rc: RcState | None = None, now_s: float = 0.0) -> Command:
        if kind == "land":
            return CMD_DO_SET_MODE, (1.0, float(LAND))
        return CMD_DO_SET_MODE, (1.0, float(LOITER if pilot_at_sticks(rc, now_s)[0] else BRAKE))

    def handback_choice(self, kind: str, rc: RcState | None = None, now_s: float = 0.0) -> tuple[str, str]:
        if kind == "land":
            return "LAND", "asked to land"
        pilot, why = pilot_at_sticks(rc, now_s)
        return ("LOITER" if pilot else "BRAKE"), why

    def handback_fallback(self) -> str | None:
        """LAND: BRAKE and LOITER need a position (``requires_GPS``; ``Copter::set_mode``
        refuses them without one, "requires position"), LAND does not, and it is what
        ArduCopter's own EKF failsafe does by default (``ekf_check.cpp``, ``FS_EKF_ACTION`` 1);
        a pilot can still take it in any mode."""
        return "land"

    def takeoff_commands(self, altitude_m: float) -> list[Command]:
        return [
            (CMD_DO_SET_MODE, (1.0, float(GUIDED))),
            (CMD_COMPONENT_ARM_DISARM, (1.0,)),
            (CMD_NAV_TAKEOFF, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, float(altitude_m))),
        ]

    def check_params(self, values: dict[str, float | None]) -> ParamCheck:
        problems: list[str] = []
        notes: list[str] = []
        opts = values.get("GUID_OPTIONS")
        bit = GUID_OPTIONS_SET_ATTITUDE_TARGET_THROTTLE
        if opts is None:
            problems.append("could not read GUID_OPTIONS: the meaning of thrust is unknown")
        elif not int(opts) & bit:
            problems.append(
                f"GUID_OPTIONS = {int(opts)}: bit 3 (value 8) is not set, so ArduPilot reads thrust as a "
                f"climb rate; set GUID_OPTIONS = {int(opts) | bit}"
            )
        boost = values.get("ATC_ANGLE_BOOST")
        if boost is None:
            problems.append("could not read ATC_ANGLE_BOOST: throttle scaling with tilt is unknown")
        timeout = values.get("GUID_TIMEOUT")
        if timeout is not None:
            notes.append(f"GUID_TIMEOUT = {timeout:g} s")
        hover = self.hover_prior(values)
        if hover.problem is not None:
            problems.append(hover.problem)
        speeds = SpeedLimits.from_params(values, self.speed_param_names, 0.01)
        shaping = ShapingParams.from_ardupilot(values)
        return ParamCheck(tuple(problems), hover.value, None, bool(boost), tuple(notes), speeds, shaping)
