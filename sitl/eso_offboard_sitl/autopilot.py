"""Autopilot personalities of the mock: PX4 and ArduPilot Copter.

Each personality owns the flight modes, arming, parameters, the meaning of incoming setpoints
and the failsafes that matter to an offboard controller. It produces the
inner-loop command the plant follows: an attitude setpoint (or body rates) and a normalized thrust
in the autopilot's own meaning. Time is passed in (seconds on the mock's monotonic sim clock).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

from . import rotation as rot
from .cascade import DEFAULT_GAINS, NAN, CascadeSetpoint, PositionCascade
from .geodesy import global_to_ned
from .navigator import (
    MAV_CMD_DO_CHANGE_SPEED,
    MAV_CMD_NAV_LAND,
    MAV_CMD_NAV_LOITER_UNLIM,
    MAV_CMD_NAV_RETURN_TO_LAUNCH,
    MAV_CMD_NAV_TAKEOFF,
    MissionItem,
    Navigator,
)

log = logging.getLogger(__name__)

Vec3 = tuple[float, float, float]

# MAVLink constants used here (values from the MAVLink common message set).
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12
MAV_TYPE_QUADROTOR = 2
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_GUIDED_ENABLED = 8
MAV_MODE_FLAG_STABILIZE_ENABLED = 16
MAV_MODE_FLAG_MANUAL_INPUT_ENABLED = 64
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_STATE_STANDBY, MAV_STATE_ACTIVE = 3, 4
MAV_RESULT_ACCEPTED, MAV_RESULT_TEMPORARILY_REJECTED, MAV_RESULT_DENIED = 0, 1, 2
MAV_RESULT_UNSUPPORTED, MAV_RESULT_FAILED = 3, 4
PARAM_REAL32, PARAM_INT32, PARAM_INT8 = 9, 6, 2

# SET_ATTITUDE_TARGET / SET_POSITION_TARGET_LOCAL_NED type_mask bits.
ATT_IGNORE_ROLL_RATE, ATT_IGNORE_PITCH_RATE, ATT_IGNORE_YAW_RATE = 1, 2, 4
ATT_IGNORE_THRUST, ATT_IGNORE_ATTITUDE = 64, 128
POS_IGNORE_PX, POS_IGNORE_PY, POS_IGNORE_PZ = 1, 2, 4
POS_IGNORE_VX, POS_IGNORE_VY, POS_IGNORE_VZ = 8, 16, 32
POS_IGNORE_AX, POS_IGNORE_AY, POS_IGNORE_AZ = 64, 128, 256
POS_FORCE_SET, POS_IGNORE_YAW, POS_IGNORE_YAW_RATE = 512, 1024, 2048


def as_int(x: float, default: int = 0) -> int:
    """A command parameter as int; NaN/inf (unused parameters, as MAVSDK sends them) -> default."""
    return int(round(x)) if math.isfinite(x) else default


@dataclass
class Param:
    value: float
    ptype: int = PARAM_REAL32


@dataclass
class Estimate:
    """What the autopilot's estimator knows: the published sample (noisy, delayed)."""

    t_s: float
    pos_ned_m: Vec3
    vel_ned_m_s: Vec3
    acc_ned_m_s2: Vec3 = (0.0, 0.0, 0.0)  # the IMU's (ArduCopter's acceleration loop), at t_s


class Autopilot:
    """Shared behaviour; subclasses define modes, commands and setpoint meaning.

    Outputs read by the vehicle every physics step: ``q_sp`` (attitude setpoint or None),
    ``rates_sp`` (body rates when the attitude is ignored), ``thrust`` (normalized, after the
    personality's meaning is resolved: 0..1 of the linearised max thrust), ``armed``.
    """

    autopilot_id = 0
    name = ""
    change_speed_default_ok = True  # DO_CHANGE_SPEED <= 0 restores the default speed
    linearisation_param = ""  # the parameter that inverts the motor curve (THR_MDL_FAC / MOT_THST_EXPO)
    # An explicit-rate LOCAL_POSITION_NED stream sends only an estimate it has not sent yet, as
    # soon as the slot is due (PX4); otherwise it sends the latest estimate in every slot.
    position_stream_on_update = False
    # The telemetry loop's period: a stream's message goes out on its next pass (0 = at once).
    stream_pass_s = 0.0
    # The autopilot's own attitude controller, run by the vehicle at its loop rate against the
    # true attitude (ArduPilot: AC_AttitudeControl); None: the plant's attitude lag follows q_sp.
    att_ctrl = None  # type: ignore[var-annotated]

    @property
    def angle_boost(self) -> bool:
        """Whether the vehicle divides the thrust by cos(tilt) (ArduPilot direct throttle)."""
        return False

    def __init__(
        self,
        hover_thrust: float,
        tilt_limit_deg: float,
        motor_factor: float,
        min_stream_s: float,
    ) -> None:
        self.params: dict[str, Param] = self.default_params(hover_thrust, tilt_limit_deg, motor_factor)
        self.min_stream_s = min_stream_s
        self.armed = False
        self.cascade = self.make_controller()
        self.climb_ctrl = self.make_climb_controller()
        # idle (disarmed) | ground (armed, resting) | attitude | rates | position | climb
        self.ctrl = "idle"
        self.cascade_sp = CascadeSetpoint()
        self.climb_rate_m_s = 0.0  # NED-up positive climb demand for "climb"
        self.q_sp: rot.Quat | None = rot.IDENTITY
        self.rates_sp: Vec3 | None = None
        self.thrust = 0.0
        self.est: Estimate | None = None
        self.on_ground = True
        self.statustext: list[tuple[int, str]] = []  # (severity, text) to send
        self.last_setpoint_s: float | None = None
        self.stream_start_s: float | None = None
        self.last_att_target: tuple[rot.Quat | None, Vec3 | None, float, int] | None = None
        self.last_att_target_s = -1.0
        self.last_pos_target: CascadeSetpoint | None = None
        self.last_pos_target_s = -1.0
        self.att_q: rot.Quat = rot.IDENTITY  # attitude estimate (the vehicle updates it)
        self.mode = self.initial_mode()
        self.mode_entry_s = 0.0
        self.home_ned_m: Vec3 = (0.0, 0.0, 0.0)
        self.home_alt_amsl_m = 0.0
        self.home_lat_deg = 0.0
        self.home_lon_deg = 0.0
        self._rtl_phase = ""  # climb | return | land
        self.nav = Navigator()
        self.speed_override_m_s: float | None = None  # DO_CHANGE_SPEED (until the mode changes)
        self._mission_item: MissionItem | None = None

    # ---- parameters -------------------------------------------------------------------
    def default_params(self, hover: float, tilt_deg: float, motor_factor: float) -> dict[str, Param]:
        raise NotImplementedError

    def set_param(self, name: str, value: float) -> Param:
        if name not in self.params:
            raise KeyError(
                f"unknown parameter {name!r} for {self.name} (known: {', '.join(sorted(self.params))})"
            )
        value = float(value)
        if not math.isfinite(value):
            raise ValueError(f"parameter {name}: value must be finite")
        p = self.params[name]
        p.value = float(round(value)) if p.ptype != PARAM_REAL32 else value
        if hasattr(self, "cascade"):
            self.cascade.params = self._gains()
        return p

    def param(self, name: str) -> float:
        return self.params[name].value

    def _gains(self) -> dict[str, float]:
        return {k: self.params[k].value for k in DEFAULT_GAINS if k in self.params}

    def make_controller(self) -> PositionCascade:
        """The personality's own position controller, reading its gains from the parameters."""
        return PositionCascade(self._gains())

    def make_climb_controller(self) -> PositionCascade:
        """The climb-rate loop of the altitude-holding modes (the position controller itself)."""
        return self.cascade

    # ---- modes -------------------------------------------------------------------------
    def initial_mode(self) -> str:
        raise NotImplementedError

    @property
    def custom_mode(self) -> int:
        raise NotImplementedError

    @property
    def base_mode(self) -> int:
        raise NotImplementedError

    @property
    def system_status(self) -> int:
        return MAV_STATE_ACTIVE if self.armed else MAV_STATE_STANDBY

    position_ok = True  # the own estimate has a position (faults.py position_lost)

    def set_mode(self, mode: str, now_s: float, reason: str = "") -> None:
        if mode != self.mode:
            log.info("%s: mode %s -> %s %s", self.name, self.mode, mode, reason)
            self.speed_override_m_s = None
        self.mode = mode
        self.mode_entry_s = now_s
        self.enter_mode(now_s)

    def enter_mode(self, now_s: float) -> None:
        raise NotImplementedError

    # ---- arming ------------------------------------------------------------------------
    def arm(self, now_s: float, force: bool = False) -> tuple[int, str]:
        if self.armed:
            return MAV_RESULT_ACCEPTED, ""
        self.armed = True
        self.cascade.reset()
        self.climb_ctrl.reset()
        self.enter_mode(now_s)
        return MAV_RESULT_ACCEPTED, ""

    def disarm(self, now_s: float, force: bool = False) -> tuple[int, str]:
        if self.armed and not self.on_ground and not force:
            return MAV_RESULT_DENIED, "Disarming denied: not landed"
        self.armed = False
        self.ctrl, self.thrust, self.q_sp, self.rates_sp = "idle", 0.0, None, None  # motors off, level
        return MAV_RESULT_ACCEPTED, ""

    # ---- common control helpers --------------------------------------------------------
    def _yaw_now(self) -> float:
        return rot.yaw_of(self.att_q)

    def hold_position(self, now_s: float) -> None:
        """Hold the current estimate's position (idle on the ground)."""
        if self.on_ground or self.est is None:
            self.ctrl, self.thrust = "ground", 0.0
            return
        self.cascade_sp = CascadeSetpoint(pos_ned_m=self.est.pos_ned_m, yaw_rad=self._yaw_now())
        self.ctrl = "position"

    def hold_altitude_level(self, now_s: float) -> None:
        """Level attitude, hold the current yaw, zero climb rate."""
        if self.on_ground:
            self.ctrl, self.thrust = "ground", 0.0
            return
        yaw = self._yaw_now()
        self.q_sp, self.rates_sp = rot.from_euler(0.0, 0.0, yaw), None
        self.climb_rate_m_s, self.ctrl = 0.0, "climb"

    def land_here(self, now_s: float, speed_m_s: float, xy: tuple[float, float] | None = None) -> None:
        """Descend at ``speed`` holding the current horizontal position (or ``xy``)."""
        if self.est is None:
            self.ctrl, self.thrust = "ground", 0.0
            return
        p = self.est.pos_ned_m if xy is None else (xy[0], xy[1], 0.0)
        self.cascade_sp = CascadeSetpoint(
            pos_ned_m=(p[0], p[1], NAN), vel_ned_m_s=(NAN, NAN, speed_m_s), yaw_rad=self._yaw_now()
        )
        self.ctrl = "position"

    def rtl_alt_m(self) -> float:
        """The altitude above home the return climbs to first (0 = return at the current one)."""
        return 0.0

    def cruise_speed_m_s(self) -> float:
        """Horizontal speed of gotos and missions (the personality's parameter)."""
        return 5.0

    def goto_speed_m_s(self) -> float:
        return self.speed_override_m_s or self.cruise_speed_m_s()

    def fly_to(self, target_ned_m: Vec3, speed_m_s: float, yaw_rad: float | None = None) -> None:
        """Fly a straight leg to ``target`` at ``speed`` (:class:`~.navigator.Navigator`)."""
        if self.ctrl != "nav":
            self.nav.target = None  # a new leg starts where the vehicle is
        start = self.est.pos_ned_m if self.est is not None else target_ned_m
        self.nav.go(start, target_ned_m, speed_m_s, self._yaw_now() if yaw_rad is None else yaw_rad)
        self.ctrl = "nav"

    def to_ned(self, frame: int, x: float, y: float, z: float) -> Vec3:
        """A MAVLink position (frame 0/5 AMSL, 3/6/10/11 relative to home, 1 local NED) in NED."""
        if frame in (1,):
            return (x, y, z)
        north, east, down = global_to_ned(self.home_lat_deg, self.home_lon_deg, self.home_alt_amsl_m, x, y, z)
        if frame in (3, 6, 10, 11):  # altitude relative to home (terrain taken as flat home)
            down = -z
        return (north, east, down)

    def rtl_step(self, now_s: float, land_speed_m_s: float, entering: bool = False) -> None:
        """Return: climb to :meth:`rtl_alt_m` if lower, fly home at that altitude, land there."""
        if self.est is None or self.on_ground:
            if entering:
                self._rtl_phase = "land"
            self.ctrl, self.thrust = "ground", 0.0
            return
        p, h = self.est.pos_ned_m, self.home_ned_m
        if entering:
            self._rtl_phase = "climb"
            climb_z = min(p[2], h[2] - self.rtl_alt_m()) if self.rtl_alt_m() > 0 else p[2]
            self.fly_to((p[0], p[1], climb_z), self.cruise_speed_m_s())
        if self._rtl_phase == "climb" and self.nav.captured:
            self._rtl_phase = "return"
            self.fly_to(
                (h[0], h[1], self.nav.target[2] if self.nav.target else p[2]), self.cruise_speed_m_s()
            )
        elif self._rtl_phase == "return" and self.nav.arrived(p):
            self._rtl_phase = "land"
            self.land_here(now_s, land_speed_m_s, (h[0], h[1]))

    # ---- missions ----------------------------------------------------------------------
    def mission_enter(self, now_s: float) -> None:
        """The AUTO / AUTO.MISSION mode started: fly the current item."""
        self._mission_item = None
        if self.est is None:
            return
        self._mission_next(now_s)

    def _mission_next(self, now_s: float) -> None:
        speeds: list[float] = []
        it = self.nav.next_nav_item(speeds)
        if speeds:
            self.speed_override_m_s = speeds[-1]
        self._mission_item = it
        assert self.est is not None
        p = self.est.pos_ned_m
        if it is None:  # mission over: hold where we are (both autopilots loiter at the end)
            if not self.on_ground:
                self.fly_to(p, self.goto_speed_m_s())
            return
        if it.command == MAV_CMD_NAV_TAKEOFF:
            self.nav.begin_waypoint(p, (p[0], p[1], -abs(it.z)), True, self.goto_speed_m_s(), self._yaw_now())
        elif it.command == MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self.mission_rtl(now_s)
        elif it.command == MAV_CMD_NAV_LAND:
            self.land_here(now_s, self.land_speed_m_s())
        else:
            target = self.to_ned(it.frame, it.x, it.y, it.z)
            if it.x == 0 and it.y == 0 and it.frame not in (1,):  # no position: here, at its altitude
                target = (p[0], p[1], target[2])
            self.nav.begin_waypoint(p, target, self.on_ground, self.goto_speed_m_s(), self._yaw_now())
        if it.command != MAV_CMD_NAV_LAND:
            self.ctrl = "nav"

    def mission_step(self, now_s: float) -> None:
        """Called on each estimate in AUTO: advance when the current item is done."""
        it = self._mission_item
        if it is None or self.est is None:
            return
        if it.command == MAV_CMD_NAV_LAND and self.on_ground and self.armed:
            self.nav.events.append(("reached", it.seq))
            self._mission_item = None
            self.disarm(now_s)  # landed: both autopilots disarm (PX4 COM_DISARM_LAND, Copter auto)
            return
        if it.command in (MAV_CMD_NAV_LOITER_UNLIM, MAV_CMD_NAV_LAND, MAV_CMD_NAV_RETURN_TO_LAUNCH):
            return  # holds / lands for good
        if self.nav.waypoint_progress(self.est.pos_ned_m, it, now_s, self.goto_speed_m_s()):
            self.nav.events.append(("reached", it.seq))
            self.nav.set_current(self.nav.current + 1)
            self._mission_next(now_s)

    def mission_rtl(self, now_s: float) -> None:
        """A RETURN_TO_LAUNCH item: the personality switches to its RTL mode."""

    def land_speed_m_s(self) -> float:
        return 0.7

    def on_estimate(self, est: Estimate, dt_s: float, now_s: float) -> None:
        """A new estimate (each published sample): run the position/climb loops."""
        self.est = est
        if not self.armed:
            return
        if self.ctrl == "nav":
            # a goto's velocity set-points stay within its speed (PX4 FlightTaskAuto limits them
            # to the cruise speed; AC_WPNav likewise): the cascade's MPC_XY_VEL_MAX for this update
            self.cascade_sp = self.nav.setpoint(dt_s, est.pos_ned_m)
            gains = self.cascade.params
            self.cascade.params = {
                **gains,
                "MPC_XY_VEL_MAX": min(gains.get("MPC_XY_VEL_MAX", 12.0), self.nav.speed_m_s),
            }
            try:
                self.q_sp, self.thrust = self.cascade.update(
                    dt_s, est.pos_ned_m, est.vel_ned_m_s, self.cascade_sp, est.acc_ned_m_s2, self.att_q
                )
            finally:
                self.cascade.params = gains
            self.rates_sp = None
        elif self.ctrl == "position":
            self.q_sp, self.thrust = self.cascade.update(
                dt_s, est.pos_ned_m, est.vel_ned_m_s, self.cascade_sp, est.acc_ned_m_s2, self.att_q
            )
            self.rates_sp = None
        elif self.ctrl == "climb":
            sp = CascadeSetpoint(vel_ned_m_s=(NAN, NAN, -self.climb_rate_m_s))
            _, _ = self.climb_ctrl.update(dt_s, est.pos_ned_m, est.vel_ned_m_s, sp, est.acc_ned_m_s2)
            thr_up = -self.climb_ctrl.thr_sp[2]
            tilt = rot.tilt_of(self.att_q)  # keep the vertical thrust at the actual tilt
            self.thrust = min(self.param_thr_max(), thr_up / max(0.5, math.cos(tilt)))
        self.after_estimate(now_s)

    def param_thr_max(self) -> float:
        return 1.0

    def after_estimate(self, now_s: float) -> None:
        """Mode progress checks (take-off reached, touchdown ...)."""

    def tick(self, now_s: float, on_ground: bool, att_q: rot.Quat) -> None:
        """Timers (offboard loss, guided timeout); called at least at 50 Hz with the landed
        state and the attitude estimate."""
        self.on_ground, self.att_q = on_ground, att_q

    # ---- incoming setpoints ------------------------------------------------------------
    @staticmethod
    def attitude_target_fields(
        q: tuple[float, ...], rates: Vec3, thrust: float, type_mask: int
    ) -> tuple[rot.Quat | None, Vec3 | None, float | None]:
        att = (
            None if type_mask & ATT_IGNORE_ATTITUDE else (float(q[0]), float(q[1]), float(q[2]), float(q[3]))
        )
        r = None
        if type_mask & (ATT_IGNORE_ROLL_RATE | ATT_IGNORE_PITCH_RATE | ATT_IGNORE_YAW_RATE) != 7:
            r = tuple(0.0 if type_mask & bit else float(v) for bit, v in zip((1, 2, 4), rates, strict=True))  # type: ignore[assignment]
        thr = None if type_mask & ATT_IGNORE_THRUST else float(thrust)
        return att, r, thr

    @staticmethod
    def position_target_fields(
        msg_vals: dict[str, float], type_mask: int, default_yaw: float
    ) -> CascadeSetpoint:
        def pick(keys: tuple[str, str, str], bits: tuple[int, int, int]) -> Vec3:
            return tuple(
                NAN if type_mask & b else float(msg_vals[k]) for k, b in zip(keys, bits, strict=True)
            )  # type: ignore[return-value]

        pos = pick(("x", "y", "z"), (POS_IGNORE_PX, POS_IGNORE_PY, POS_IGNORE_PZ))
        vel = pick(("vx", "vy", "vz"), (POS_IGNORE_VX, POS_IGNORE_VY, POS_IGNORE_VZ))
        acc = pick(("afx", "afy", "afz"), (POS_IGNORE_AX, POS_IGNORE_AY, POS_IGNORE_AZ))
        yaw = default_yaw if type_mask & POS_IGNORE_YAW else float(msg_vals["yaw"])
        return CascadeSetpoint(pos, vel, acc, yaw)

    def on_attitude_target(
        self, q: tuple[float, ...], rates: Vec3, thrust: float, type_mask: int, now_s: float
    ) -> None:
        raise NotImplementedError

    def on_position_target(
        self, vals: dict[str, float], type_mask: int, coordinate_frame: int, now_s: float
    ) -> None:
        raise NotImplementedError

    def on_global_target(
        self, vals: dict[str, float], type_mask: int, coordinate_frame: int, now_s: float
    ) -> None:
        """SET_POSITION_TARGET_GLOBAL_INT (``lat``/``lon`` in degrees); ignored unless overridden."""

    def guided_goto(self, frame: int, lat: float, lon: float, alt: float) -> bool:
        """A guided MISSION_ITEM (current = 2); only ArduPilot takes it."""
        return False

    def command(self, cmd: int, p: tuple[float, ...], now_s: float, frame: int = 0) -> tuple[int, str]:
        """COMMAND_LONG / COMMAND_INT -> (MAV_RESULT, statustext or ''). ``p[4]``/``p[5]`` are
        degrees for global frames (COMMAND_INT's 1e7 integers are scaled by the server);
        ``frame`` is COMMAND_INT's (COMMAND_LONG: 0, global with AMSL altitude)."""
        raise NotImplementedError

    def shared_command(self, cmd: int, p: tuple[float, ...], now_s: float) -> tuple[int, str]:
        """Commands both autopilots treat alike."""
        if cmd == MAV_CMD_DO_CHANGE_SPEED:
            # param2 the speed (m/s), until the mode changes. PX4 navigator: -1 = the default;
            # ArduCopter GCS_MAVLink_Copter.cpp handle_MAV_CMD_DO_CHANGE_SPEED denies <= 0
            speed = p[1]
            if not math.isfinite(speed) or speed > 50.0 or (speed <= 0 and not self.change_speed_default_ok):
                return MAV_RESULT_DENIED, ""
            self.speed_override_m_s = speed if speed > 0 else None
            if self.ctrl == "nav":
                self.nav.speed_m_s = self.goto_speed_m_s()
            return MAV_RESULT_ACCEPTED, ""
        return MAV_RESULT_UNSUPPORTED, ""

    def set_mode_message(self, base_mode: int, custom_mode: int, now_s: float) -> tuple[int, str]:
        raise NotImplementedError

    def reboot(self, now_s: float) -> None:
        self.armed = False
        self.ctrl, self.thrust, self.rates_sp, self.q_sp = "idle", 0.0, None, None
        self.last_setpoint_s = self.stream_start_s = None
        self.last_att_target = self.last_pos_target = None
        self.mode = self.initial_mode()
        self.mode_entry_s = now_s

    def failsafe(self, action: str, now_s: float, text: str) -> None:
        """An autopilot failsafe (e.g. low battery): ``action`` land | rtl | hold."""
        raise NotImplementedError

    def on_rc_override(self, channels_us: tuple[int, ...], now_s: float) -> None:
        """RC_CHANNELS_OVERRIDE (chan1_raw ...); ignored unless overridden."""

    def on_manual_control(self, x: int, y: int, z: int, r: int, now_s: float) -> None:
        """MANUAL_CONTROL; ignored unless overridden."""

    def pilot_mode(self, name: str, now_s: float) -> None:
        """A pilot's mode switch (RC) to the named mode of this personality."""
        if name not in self.mode_names():
            raise ValueError(f"{self.name}: unknown mode {name!r} (known: {', '.join(self.mode_names())})")
        self.set_mode(name, now_s, "(pilot)")

    def mode_names(self) -> tuple[str, ...]:
        raise NotImplementedError
