"""ArduPilot Copter personality: GUIDED targets and thrust meaning, GUID_TIMEOUT, AUTO, RTL (ArduCopter/)."""

from __future__ import annotations

import math

from . import rotation as rot
from .ac_attitude import DEFAULT_PARAMS as ATC_DEFAULTS
from .ac_attitude import ACAttitudeControl
from .ac_poscontrol import DEFAULT_PARAMS as PSC_DEFAULTS
from .ac_poscontrol import ACPosControl
from .autopilot import (
    ATT_IGNORE_THRUST,
    MAV_AUTOPILOT_ARDUPILOTMEGA,
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    MAV_MODE_FLAG_GUIDED_ENABLED,
    MAV_MODE_FLAG_MANUAL_INPUT_ENABLED,
    MAV_MODE_FLAG_SAFETY_ARMED,
    MAV_MODE_FLAG_STABILIZE_ENABLED,
    MAV_RESULT_ACCEPTED,
    MAV_RESULT_FAILED,
    MAV_RESULT_UNSUPPORTED,
    MAV_STATE_ACTIVE,
    MAV_STATE_STANDBY,
    PARAM_INT8,
    PARAM_INT32,
    Autopilot,
    CascadeSetpoint,
    Param,
    as_int,
)
from .cascade import DEFAULT_GAINS, NAN, PositionCascade

MODES: dict[str, int] = {  # ArduCopter/mode.h (Mode::Number)
    "STABILIZE": 0,
    "ACRO": 1,
    "ALT_HOLD": 2,
    "AUTO": 3,
    "GUIDED": 4,
    "LOITER": 5,
    "RTL": 6,
    "CIRCLE": 7,
    "LAND": 9,
    "POSHOLD": 16,
    "BRAKE": 17,
    "GUIDED_NOGPS": 20,
    "SMART_RTL": 21,
}
_BY_NUMBER = {v: k for k, v in MODES.items()}
# the modes whose requires_GPS() is true (ArduCopter/mode.h and mode_*.cpp): refused without a
# position (Copter::set_mode); LAND, ALT_HOLD, STABILIZE and the other manual modes are not
REQUIRES_POSITION = frozenset(
    {"AUTO", "GUIDED", "LOITER", "RTL", "CIRCLE", "DRIFT", "POSHOLD", "BRAKE", "SMART_RTL", "FOLLOW",
     "ZIGZAG", "AUTO_RTL"} & set(MODES)
)  # fmt: skip
GUIDED_MODES = ("GUIDED", "GUIDED_NOGPS")
ARMABLE = ("STABILIZE", "ACRO", "ALT_HOLD", "GUIDED", "GUIDED_NOGPS", "LOITER", "POSHOLD")
GUID_OPTIONS_SET_ATTITUDE_TARGET_PROVIDES_THRUST = 8  # bit 3

MAV_CMD_NAV_RTL, MAV_CMD_NAV_LAND, MAV_CMD_NAV_TAKEOFF = 20, 21, 22
MAV_CMD_DO_SET_MODE, MAV_CMD_COMPONENT_ARM_DISARM = 176, 400
MAV_CMD_MISSION_START, MAV_CMD_DO_REPOSITION = 300, 192
# SET_POSITION_TARGET_LOCAL_NED frames Copter takes (GCS_MAVLink_Copter.cpp)
MAV_FRAME_LOCAL_NED, MAV_FRAME_LOCAL_OFFSET_NED, MAV_FRAME_BODY_NED, MAV_FRAME_BODY_OFFSET_NED = 1, 7, 8, 9
GLOBAL_TARGET_FRAMES = (5, 6, 11)  # GLOBAL_INT, GLOBAL_RELATIVE_ALT_INT, GLOBAL_TERRAIN_ALT_INT
POS_BITS, VEL_BITS, ACC_BITS = 1 | 2 | 4, 8 | 16 | 32, 64 | 128 | 256
FORCE_MAGIC = 21196
# SITL's RC input when nothing overrides it (the recorded loiter_handback flight: RC3, the
# throttle, at 1000 us = stick down, the others at 1500); channels 1-8 as ArduCopter maps them
# (RCMAP_ROLL 1, _PITCH 2, _THROTTLE 3, _YAW 4)
RC_DEFAULT_US = (1500, 1500, 1000, 1500, 1500, 1500, 1500, 1500)
RC_THROTTLE = 2  # index of channel 3
UINT16_MAX = 65535
# LOITER touchdown to ground idle: ArduCopter's land detector (ArduCopter/land_detector.cpp:
# LAND_DETECTOR_TRIGGER_SEC 1 s once the throttle is at its lower limit) reported LAND_COMPLETE
# 1.40 s after the recorded "SIM Hit ground" (loiter_handback, EV 18); the motors then spool down
# to ground idle over MOT_SPOOL_TIME before auto_disarm_check starts its DISARM_DELAY
LAND_DETECT_S = 1.4


class ArduPilot(Autopilot):
    autopilot_id = MAV_AUTOPILOT_ARDUPILOTMEGA
    name = "ardupilot"
    linearisation_param = "MOT_THST_EXPO"
    change_speed_default_ok = False
    # GCS_MAVLink/GCS_Common.cpp send_local_position(): every slot sends the AHRS estimate of the
    # moment (time_boot_ms = AP_HAL::millis()); the mock's estimate is the latest sensor sample,
    # sent with its own sampling time.
    position_stream_on_update = False
    # ArduCopter/Copter.cpp scheduler table: GCS::update_send runs at 400 Hz.
    stream_pass_s = 1.0 / 400.0
    guided_att_active = False  # attitude/rate targets are being followed (GUID_TIMEOUT applies)
    last_target_s = -1.0
    idle_on_ground_s: float | None = None  # armed at ground idle since (DISARM_DELAY)
    # ArduCopter/land_detector.cpp: land_complete is set after LAND_DETECTOR_TRIGGER_SEC (1 s) on
    # the ground, cleared when the vehicle takes off
    LAND_DETECTOR_TRIGGER_S = 1.0
    land_complete = True  # ap.land_complete: true from boot (Copter::init_ardupilot)
    _ground_since_s: float | None = None

    def __init__(
        self, hover_thrust: float, tilt_limit_deg: float, motor_factor: float, min_stream_s: float
    ) -> None:
        super().__init__(hover_thrust, tilt_limit_deg, motor_factor, min_stream_s)
        # AC_AttitudeControl: the shaping and angle loop every mode's attitude goes through
        self.att_ctrl = ACAttitudeControl(self._atc_params())
        self.rc_override: dict[int, tuple[int, float]] = {}  # channel index -> (us, when)
        self._landed_s: float | None = None  # LOITER: on the ground since

    def _atc_params(self) -> dict[str, float]:
        return {k: self.params[k].value for k in ATC_DEFAULTS}

    def default_params(self, hover: float, tilt_deg: float, motor_factor: float) -> dict[str, Param]:
        return {
            "GUID_OPTIONS": Param(0, PARAM_INT32),
            "GUID_TIMEOUT": Param(3.0),
            "DISARM_DELAY": Param(10, PARAM_INT8),
            "MOT_THST_HOVER": Param(hover),
            "MOT_THST_EXPO": Param(motor_factor),
            "ATC_ANGLE_BOOST": Param(1, PARAM_INT8),
            "ANGLE_MAX": Param(round(tilt_deg * 100.0), PARAM_INT32),
            "WPNAV_SPEED_UP": Param(250.0),
            "WPNAV_SPEED_DN": Param(150.0),
            "LAND_SPEED": Param(50.0),
            "WPNAV_SPEED": Param(1000.0),
            "RTL_ALT": Param(1500.0),
            "SYSID_THISMAV": Param(1, PARAM_INT32),
            "PILOT_SPEED_UP": Param(250.0),  # cm/s (ArduCopter/Parameters.cpp)
            "PILOT_SPEED_DN": Param(0.0),  # cm/s, 0 = PILOT_SPEED_UP (Mode::get_pilot_speed_dn)
            "PILOT_ACCEL_Z": Param(250.0),  # cm/s/s
            "THR_DZ": Param(100.0),  # throttle deadzone around mid stick, of 1000
            "RC_OVERRIDE_TIME": Param(3.0),  # s an RC override holds (RC_Channels)
            "MOT_SPOOL_TIME": Param(0.5),  # s (AP_MotorsMulticopter.cpp)
            **{k: Param(v) for k, v in ATC_DEFAULTS.items()},  # AC_AttitudeControl's
            **{k: Param(v) for k, v in PSC_DEFAULTS.items()},  # AC_PosControl's, AC_WPNav's accelerations
        }

    _CONTROLLER_PARAMS = (
        *PSC_DEFAULTS,
        "MOT_THST_HOVER",
        "ANGLE_MAX",
        "WPNAV_SPEED",
        "WPNAV_SPEED_UP",
        "WPNAV_SPEED_DN",
    )

    def _gains(self) -> dict[str, float]:
        gains = {k: self.params[k].value for k in self._CONTROLLER_PARAMS}
        if getattr(self, "mode", "") == "LOITER":
            # mode_loiter.cpp init / run: set_max_speed_accel_z(-get_pilot_speed_dn(),
            # PILOT_SPEED_UP, PILOT_ACCEL_Z): the pilot's speeds, not WPNAV's
            gains.update(
                WPNAV_SPEED_UP=self.params["PILOT_SPEED_UP"].value,
                WPNAV_SPEED_DN=self.pilot_speed_dn_cm_s(),
                WPNAV_ACCEL_Z=self.params["PILOT_ACCEL_Z"].value,
            )
        return gains

    # ---- the pilot's sticks (RC) -------------------------------------------------------
    def pilot_speed_dn_cm_s(self) -> float:
        """Mode::get_pilot_speed_dn (ArduCopter/mode.cpp): PILOT_SPEED_DN, or PILOT_SPEED_UP if 0."""
        dn = abs(self.params["PILOT_SPEED_DN"].value)
        return dn if dn > 0 else abs(self.params["PILOT_SPEED_UP"].value)

    def rc_us(self, index: int, now_s: float) -> int:
        """Channel ``index`` (0-based) in microseconds: an override younger than RC_OVERRIDE_TIME,
        else SITL's RC input (libraries/RC_Channel/RC_Channels.cpp: overrides time out)."""
        o = self.rc_override.get(index)
        timeout = self.params["RC_OVERRIDE_TIME"].value
        if o is not None and (timeout < 0 or now_s - o[1] <= timeout):
            return o[0]
        return RC_DEFAULT_US[index]

    def rc_channels_us(self, now_s: float) -> tuple[int, ...]:
        """All eight channels as the vehicle sees them (for an RC_CHANNELS stream)."""
        return tuple(self.rc_us(i, now_s) for i in range(len(RC_DEFAULT_US)))

    def on_rc_override(self, channels_us: tuple[int, ...], now_s: float) -> None:
        """GCS_Common.cpp handle_rc_channels_override: UINT16_MAX ignores a channel, 0 releases it
        back to the RC input, any other value overrides it (RC_Channel::set_override)."""
        for i, v in enumerate(channels_us[: len(RC_DEFAULT_US)]):
            if v == UINT16_MAX:
                continue
            if v == 0:
                self.rc_override.pop(i, None)
            else:
                self.rc_override[i] = (int(v), now_s)

    def on_manual_control(self, x: int, y: int, z: int, r: int, now_s: float) -> None:
        """GCS_Common.cpp handle_manual_control -> Copter's handle_manual_control_axes: z 0..1000
        is the throttle over its PWM range, x/y/r -1000..1000 pitch/roll/yaw (overrides, with the
        same timeout)."""

        def pwm(v: int, lo: int) -> int:
            return int(round(1500 + v * 0.5)) if lo < 0 else int(round(1000 + v))

        for i, v, lo in ((0, y, -1000), (1, x, -1000), (RC_THROTTLE, z, 0), (3, r, -1000)):
            if v != 0x7FFF:  # INT16_MAX: the axis is invalid (MANUAL_CONTROL)
                self.rc_override[i] = (max(1000, min(2000, pwm(int(v), lo))), now_s)

    def throttle_control_in(self, now_s: float) -> float:
        """The throttle stick 0..1000 (RC_Channel::pwm_to_range_dz with RC3_MIN 1000, RC3_MAX 2000,
        RC3_DZ 30, SITL's copter.parm)."""
        us = self.rc_us(RC_THROTTLE, now_s)
        lo, hi, dz = 1000.0, 2000.0, 30.0
        return max(0.0, min(1000.0, (us - lo - dz) * 1000.0 / (hi - lo - dz)))

    def pilot_climb_rate_m_s(self, now_s: float) -> float:
        """get_pilot_desired_climb_rate (ArduCopter/Attitude.cpp): below mid stick minus THR_DZ
        down to -get_pilot_speed_dn() at the bottom, above mid plus THR_DZ up to PILOT_SPEED_UP at
        the top, 0 in between (cm/s in the code; m/s up here)."""
        thr = self.throttle_control_in(now_s)
        dz = max(0.0, min(400.0, self.params["THR_DZ"].value))
        top, bottom = 500.0 + dz, 500.0 - dz
        if thr < bottom:
            rate = self.pilot_speed_dn_cm_s() * (thr - bottom) / bottom
        elif thr > top:
            rate = self.params["PILOT_SPEED_UP"].value * (thr - top) / (1000.0 - top)
        else:
            rate = 0.0
        return rate / 100.0

    def make_controller(self) -> ACPosControl:  # type: ignore[override]
        """GUIDED's (and LOITER's, AUTO's, RTL's, LAND's) position controller: AC_PosControl."""
        return ACPosControl(self._gains())

    def make_climb_controller(self) -> PositionCascade:
        """The climb-rate demand of GUIDED attitude targets and ALT_HOLD: a velocity loop on the
        vertical axis only (the mock keeps the PX4-style loop there, at the hover thrust and
        tilt limit of the vehicle, not AC_PosControl's z controller)."""
        gains = dict(DEFAULT_GAINS)
        gains["MPC_THR_HOVER"] = self.params["MOT_THST_HOVER"].value
        gains["MPC_TILTMAX_AIR"] = self.params["ANGLE_MAX"].value / 100.0
        return PositionCascade(gains)

    def set_param(self, name: str, value: float) -> Param:
        p = super().set_param(name, value)
        if getattr(self, "att_ctrl", None) is not None:
            self.att_ctrl.params = self._atc_params()
        if hasattr(self, "climb_ctrl"):
            self.climb_ctrl.params.update(
                MPC_THR_HOVER=self.params["MOT_THST_HOVER"].value,
                MPC_TILTMAX_AIR=self.params["ANGLE_MAX"].value / 100.0,
            )
        return p

    def initial_mode(self) -> str:
        return "STABILIZE"

    def rtl_alt_m(self) -> float:
        return self.param("RTL_ALT") / 100.0  # mode_rtl.cpp: climb to RTL_ALT (cm) first

    def cruise_speed_m_s(self) -> float:
        return self.param("WPNAV_SPEED") / 100.0  # AC_WPNav

    def land_speed_m_s(self) -> float:
        return self.param("LAND_SPEED") / 100.0

    def mission_rtl(self, now_s: float) -> None:
        self.set_mode("RTL", now_s, "(mission item)")

    def mode_names(self) -> tuple[str, ...]:
        return tuple(MODES)

    @property
    def custom_mode(self) -> int:
        return MODES[self.mode]

    @property
    def base_mode(self) -> int:
        b = (
            MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            | MAV_MODE_FLAG_STABILIZE_ENABLED
            | MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        )
        if self.mode in ("GUIDED", "GUIDED_NOGPS", "AUTO", "RTL", "LAND", "SMART_RTL"):
            b |= MAV_MODE_FLAG_GUIDED_ENABLED
        return b | (MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)

    @property
    def thrust_is_throttle(self) -> bool:
        return bool(int(self.param("GUID_OPTIONS")) & GUID_OPTIONS_SET_ATTITUDE_TARGET_PROVIDES_THRUST)

    @property
    def angle_boost(self) -> bool:
        """The vehicle divides a direct throttle by cos(tilt) (ATC_ANGLE_BOOST, attitude targets)."""
        return self.ctrl == "attitude" and int(self.param("ATC_ANGLE_BOOST")) != 0

    # ---- modes -------------------------------------------------------------------------
    def enter_mode(self, now_s: float) -> None:
        # every mode's init() starts AC_PosControl from the vehicle's state (init_NE_controller,
        # init_U_controller: ModeLand::init, ModeLoiter::init, ModeGuided::pos_control_start ...)
        self.cascade.reset()
        self.cascade.params = self._gains()  # LOITER flies the pilot's vertical speeds
        self.guided_att_active = False
        self._landed_s = None
        if not self.armed:
            self.ctrl, self.thrust = "idle", 0.0
            return
        m = self.mode
        if m in ("GUIDED", "LOITER", "BRAKE", "POSHOLD", "CIRCLE"):
            self.hold_position(now_s)
            if m == "LOITER":
                self._loiter_setpoint(now_s)
        elif m == "AUTO":
            self.mission_enter(now_s)
        elif m in ("GUIDED_NOGPS", "STABILIZE", "ALT_HOLD", "ACRO"):
            self.hold_altitude_level(now_s)
        elif m == "LAND":
            self.land_here(now_s, self.param("LAND_SPEED") / 100.0)
        elif m in ("RTL", "SMART_RTL"):
            self.rtl_step(now_s, self.param("LAND_SPEED") / 100.0, entering=True)

    def _loiter_setpoint(self, now_s: float) -> None:
        """mode_loiter.cpp run: the horizontal target held (no pilot roll/pitch), the vertical
        one moved by the pilot's climb rate (set_pos_target_z_from_climb_rate_cm): with the
        throttle stick down, as SITL's RC input is when nothing overrides it, that is the full
        descent rate, down to the ground without slowing (LOITER is not LAND)."""
        if self.ctrl != "position":
            return
        p = self.cascade_sp.pos_ned_m
        climb = self.pilot_climb_rate_m_s(now_s)
        self.cascade_sp = CascadeSetpoint(
            pos_ned_m=(p[0], p[1], NAN), vel_ned_m_s=(NAN, NAN, -climb), yaw_rad=self.cascade_sp.yaw_rad
        )

    def on_estimate(self, est, dt_s: float, now_s: float) -> None:  # type: ignore[no-untyped-def]
        if self.mode == "LOITER" and self.armed:
            if self.ctrl == "ground" and self.pilot_climb_rate_m_s(now_s) > 0.0:
                # AltHold_Takeoff: the pilot raises the stick on the ground
                self.cascade_sp = CascadeSetpoint(pos_ned_m=est.pos_ned_m, yaw_rad=self._yaw_now())
                self.cascade.reset()
                self.ctrl, self._landed_s = "position", None
            self._loiter_setpoint(now_s)
        super().on_estimate(est, dt_s, now_s)

    def after_estimate(self, now_s: float) -> None:
        if self.mode == "LOITER" and self.armed and self.ctrl == "position":
            # touchdown with the stick at or below mid: the land detector, then the motors spool
            # down to ground idle (AltHold_Landed_Ground_Idle), then auto_disarm_check's delay
            if self.on_ground and self.pilot_climb_rate_m_s(now_s) <= 0.0:
                if self._landed_s is None:
                    self._landed_s = now_s
                elif now_s - self._landed_s >= LAND_DETECT_S + self.params["MOT_SPOOL_TIME"].value:
                    self.ctrl, self.thrust, self._landed_s = "ground", 0.0, None
            else:
                self._landed_s = None
        if self.mode in ("RTL", "SMART_RTL"):
            self.rtl_step(now_s, self.param("LAND_SPEED") / 100.0)
        elif self.mode == "AUTO":
            self.mission_step(now_s)
        if self.mode in ("LAND", "RTL", "SMART_RTL") and self.on_ground and now_s - self.mode_entry_s > 0.5:
            self.disarm(now_s)

    @property
    def system_status(self) -> int:
        """ArduCopter/GCS_MAVLink_Copter.cpp vehicle_system_status: STANDBY while land_complete
        (also armed on the ground, as the recorded SITL's HEARTBEAT shows), ACTIVE otherwise
        (CRITICAL in a failsafe is not modelled)."""
        return MAV_STATE_STANDBY if self.land_complete else MAV_STATE_ACTIVE

    def tick(self, now_s: float, on_ground: bool, att_q: rot.Quat) -> None:
        super().tick(now_s, on_ground, att_q)
        if not on_ground:
            self._ground_since_s, self.land_complete = None, False
        elif self._ground_since_s is None:
            self._ground_since_s = now_s
        elif now_s - self._ground_since_s >= self.LAND_DETECTOR_TRIGGER_S:
            self.land_complete = True
        self._auto_disarm(now_s)
        if (
            self.mode in GUIDED_MODES
            and self.guided_att_active
            and now_s - self.last_target_s > self.param("GUID_TIMEOUT")
        ):
            self.guided_att_active = False
            self.statustext.append((6, "Guided: attitude target timed out, levelling"))
            self.hold_altitude_level(now_s)

    def _auto_disarm(self, now_s: float) -> None:
        """ArduCopter/motors.cpp auto_disarm_check: armed on the ground with the motors at
        ground idle (no take-off asked for) for DISARM_DELAY seconds (0: never) disarms."""
        if not (self.armed and self.on_ground and self.ctrl == "ground"):
            self.idle_on_ground_s = None
            return
        if self.idle_on_ground_s is None:
            self.idle_on_ground_s = now_s
        delay = self.param("DISARM_DELAY")
        if delay > 0 and now_s - self.idle_on_ground_s >= delay:
            self.idle_on_ground_s = None
            self.disarm(now_s)

    # ---- setpoints ---------------------------------------------------------------------
    def on_attitude_target(self, q, rates, thrust, type_mask, now_s) -> None:  # type: ignore[override]
        # ArduCopter/GCS_MAVLink_Copter.cpp handle_message_set_attitude_target -> mode_guided.cpp
        # set_angle: thrust is a climb rate unless GUID_OPTIONS bit 3; GUID_TIMEOUT in tick()
        if self.mode not in GUIDED_MODES:
            return
        if type_mask & ATT_IGNORE_THRUST:
            self.statustext.append((4, "SET_ATTITUDE_TARGET rejected: THROTTLE_IGNORE"))
            return
        att, r, thr = self.attitude_target_fields(q, rates, thrust, type_mask)
        if att is not None:
            n = rot.norm(att)
            if not math.isfinite(n) or abs(n - 1.0) > 1e-3:
                self.statustext.append((4, "SET_ATTITUDE_TARGET rejected: non-unit quaternion"))
                return
            # mode_guided.cpp angle_control_run (ArduCopter 4.x, master): the quaternion goes to
            # AC_AttitudeControl::input_quaternion with no lean-angle limit (the euler roll_cd /
            # pitch_cd of older releases were scaled to ANGLE_MAX); the recorded SITL circle
            # flew 34.6 deg with ANGLE_MAX 30
            att = rot.normalize(att)
        if (att is None and r is None) or thr is None or not math.isfinite(thr):
            return
        if not self.armed:
            return
        self.last_target_s, self.guided_att_active = now_s, True
        t = min(1.0, max(0.0, thr))
        self.q_sp, self.rates_sp = att, (r if att is None else None)  # body rates if attitude ignored
        if self.thrust_is_throttle:
            self.ctrl, self.thrust = ("attitude" if att is not None else "rates"), t
        else:  # climb-rate demand, cm/s speeds as ArduPilot's WPNAV_SPEED_UP / _DN
            if t > 0.5:
                climb = (t - 0.5) * 2.0 * self.param("WPNAV_SPEED_UP") / 100.0
            else:
                climb = -(0.5 - t) * 2.0 * self.param("WPNAV_SPEED_DN") / 100.0
            self.climb_rate_m_s, self.ctrl = climb, "climb"

    def on_position_target(self, vals, type_mask, coordinate_frame, now_s) -> None:  # type: ignore[override]
        """GCS_MAVLink_Copter.cpp handle_message_set_position_target_local_ned: LOCAL_NED from the origin;
        LOCAL_OFFSET_NED / BODY_NED / BODY_OFFSET_NED relative to the vehicle, the body ones with
        position and velocity rotated by yaw."""
        if self.mode != "GUIDED" or not self.armed:
            return
        frames = (
            MAV_FRAME_LOCAL_NED,
            MAV_FRAME_LOCAL_OFFSET_NED,
            MAV_FRAME_BODY_NED,
            MAV_FRAME_BODY_OFFSET_NED,
        )
        if coordinate_frame not in frames:
            self.statustext.append((4, f"Guided: frame {coordinate_frame} not supported"))
            return
        vals = dict(vals)
        if coordinate_frame in (MAV_FRAME_BODY_NED, MAV_FRAME_BODY_OFFSET_NED):
            c, s_ = math.cos(self._yaw_now()), math.sin(self._yaw_now())
            for kx, ky in (("x", "y"), ("vx", "vy"), ("afx", "afy")):
                vals[kx], vals[ky] = c * vals[kx] - s_ * vals[ky], s_ * vals[kx] + c * vals[ky]
        if coordinate_frame != MAV_FRAME_LOCAL_NED and self.est is not None:
            p = self.est.pos_ned_m
            vals["x"], vals["y"], vals["z"] = vals["x"] + p[0], vals["y"] + p[1], vals["z"] + p[2]
        self._guided_target(vals, type_mask, now_s)

    def on_global_target(self, vals, type_mask, coordinate_frame, now_s) -> None:  # type: ignore[no-untyped-def]
        """GCS_MAVLink_Copter.cpp handle_message_set_position_target_global_int (lat/lon in degrees)."""
        if self.mode != "GUIDED" or not self.armed:
            return
        if coordinate_frame not in GLOBAL_TARGET_FRAMES:
            self.statustext.append((4, f"Guided: frame {coordinate_frame} not supported"))
            return
        vals = dict(vals)
        if not type_mask & POS_BITS:
            n, e, d = self.to_ned(coordinate_frame, vals["lat"], vals["lon"], vals["alt"])
            vals.update(x=n, y=e, z=d)
        else:
            vals.update(x=0.0, y=0.0, z=0.0)
        self._guided_target(vals, type_mask, now_s)

    def _guided_target(self, vals: dict[str, float], type_mask: int, now_s: float) -> None:
        sp = self.position_target_fields(vals, type_mask, self._yaw_now())
        self.guided_att_active = False
        self.last_target_s = now_s
        if self.on_ground and self.ctrl == "ground":
            # mode_guided.cpp: pos_control_run, wp_control_run and the velocity runs begin with
            # is_disarmed_or_landed() -> make_safe_ground_handling(): landed, it stays landed
            return
        if self.ctrl not in ("position", "nav"):
            self.cascade.reset()  # from angle control: pos_control_start inits from the state
        if type_mask & (VEL_BITS | ACC_BITS) == (VEL_BITS | ACC_BITS) and not type_mask & POS_BITS:
            # position only: mode_guided.cpp set_destination, flown by AC_WPNav at WPNAV_SPEED
            self.fly_to(sp.pos_ned_m, self.goto_speed_m_s(), sp.yaw_rad)
        else:
            self.cascade_sp, self.ctrl = sp, "position"

    def guided_goto(self, frame: int, lat: float, lon: float, alt: float) -> bool:
        """A MISSION_ITEM with current = 2 (GCS_MAVLINK::handle_mission_item -> guided request):
        fly there in GUIDED at WPNAV_SPEED. False when not in GUIDED."""
        if self.mode != "GUIDED" or not self.armed or self.est is None:
            return False
        if self.on_ground and self.ctrl == "ground":
            return True  # accepted, not flown while landed (wp_control_run, as _guided_target)
        target = self.to_ned(frame, lat, lon, alt)
        self.guided_att_active = False
        self.fly_to(target, self.goto_speed_m_s())
        return True

    # ---- commands ----------------------------------------------------------------------
    def _request_mode(self, number: int, now_s: float) -> tuple[int, str]:
        name = _BY_NUMBER.get(number)
        if name is None:
            return MAV_RESULT_UNSUPPORTED, f"Mode {number} not supported"
        if name in REQUIRES_POSITION and not self.position_ok:  # Copter::set_mode, mode_change_failed
            text = f"Mode change to {name} failed: requires position"
            self.statustext.append((4, text))
            return MAV_RESULT_FAILED, text
        self.set_mode(name, now_s, "(requested)")
        return MAV_RESULT_ACCEPTED, ""

    def set_mode_message(self, base_mode: int, custom_mode: int, now_s: float) -> tuple[int, str]:
        return self._request_mode(custom_mode, now_s)

    def command(self, cmd: int, p: tuple[float, ...], now_s: float, frame: int = 0) -> tuple[int, str]:
        if cmd == MAV_CMD_COMPONENT_ARM_DISARM:
            force = as_int(p[1]) == FORCE_MAGIC
            if p[0] >= 0.5:
                if self.mode not in ARMABLE and not force:
                    return MAV_RESULT_FAILED, f"Arm: mode {self.mode} not armable"
                return self.arm(now_s, force)
            return self.disarm(now_s, force)
        if cmd == MAV_CMD_DO_SET_MODE:
            return self._request_mode(as_int(p[1], -1), now_s)
        if cmd == MAV_CMD_NAV_TAKEOFF:
            if self.mode != "GUIDED" or not self.armed or not self.on_ground:
                return MAV_RESULT_FAILED, "Takeoff: needs GUIDED, armed and landed"
            alt = p[6] if math.isfinite(p[6]) and p[6] > 0 else 1.0
            x, y, _ = self.est.pos_ned_m if self.est else (0.0, 0.0, 0.0)
            self.cascade_sp = CascadeSetpoint(pos_ned_m=(x, y, -alt), yaw_rad=self._yaw_now())
            self.ctrl, self.guided_att_active = "position", False
            return MAV_RESULT_ACCEPTED, ""
        if cmd == MAV_CMD_NAV_LAND:
            return self._request_mode(MODES["LAND"], now_s)
        if cmd == MAV_CMD_NAV_RTL:
            return self._request_mode(MODES["RTL"], now_s)
        if cmd == MAV_CMD_MISSION_START:
            return self._request_mode(MODES["AUTO"], now_s)
        if cmd == MAV_CMD_DO_REPOSITION:
            return self._reposition(p, now_s, frame)
        return self.shared_command(cmd, p, now_s)

    def _reposition(self, p: tuple[float, ...], now_s: float, frame: int) -> tuple[int, str]:
        """GCS_MAVLink_Copter.cpp handle_command_int_do_reposition: a GUIDED destination; with
        the change-mode flag (param2 bit 0) it switches to GUIDED first."""
        if not self.armed or self.est is None or not (math.isfinite(p[4]) and math.isfinite(p[5])):
            return MAV_RESULT_FAILED, ""
        if self.mode != "GUIDED":
            if not as_int(p[1]) & 1:
                return MAV_RESULT_FAILED, ""
            self.set_mode("GUIDED", now_s, "(reposition)")
        alt = p[6] if math.isfinite(p[6]) else None
        n, e, d = self.to_ned(frame, p[4], p[5], alt if alt is not None else 0.0)
        self.guided_att_active = False
        self.fly_to((n, e, d if alt is not None else self.est.pos_ned_m[2]), self.goto_speed_m_s())
        return MAV_RESULT_ACCEPTED, ""

    def failsafe(self, action: str, now_s: float, text: str) -> None:
        self.statustext.append((2, text))
        self.set_mode({"land": "LAND", "rtl": "RTL", "hold": "BRAKE"}[action], now_s, f"(failsafe: {text})")
