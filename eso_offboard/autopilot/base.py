"""What every autopilot module provides, and the typed results of commands.

An autopilot module (:mod:`~eso_offboard.autopilot.px4`, :mod:`~eso_offboard.autopilot.ardupilot`)
only describes: mode encoding and names, the engage / hand-back / take-off command sequences and
what take-off means, the start-up parameter checks, how parameter values are encoded, the hover
thrust prior, the coordinate frames of a position target and the geodesy of a global one, and
what its logs' names and thrust fields mean. The link sends, the supervisor decides, the proxy
and the replay apply the rules. Commands are ``(MAV_CMD, params)`` tuples for COMMAND_LONG.
Every rule that differs between autopilots is a member of :class:`Autopilot`; code outside this
package asks the identified autopilot's module and never branches on its name.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import Enum
from typing import Protocol

from eso_offboard.autopilot.frames import LocalTarget
from eso_offboard.core.attitude_shaping import ShapingParams
from eso_offboard.core.vec3 import Quat, Vec3
from eso_offboard.samples import ModeSample

Command = tuple[int, tuple[float, ...]]

CMD_NAV_TAKEOFF = 22
CMD_DO_SET_MODE = 176
CMD_COMPONENT_ARM_DISARM = 400
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_STATE_STANDBY, MAV_STATE_ACTIVE = 3, 4
# MAV_LANDED_STATE: UNDEFINED 0, ON_GROUND 1, IN_AIR 2, TAKEOFF 3, LANDING 4
MAV_LANDED_STATE_ON_GROUND = 1


MSG_ID_SYS_STATUS, MSG_ID_RC_CHANNELS = 1, 65
SENSOR_RC_RECEIVER = 1 << 16  # MAV_SYS_STATUS_SENSOR_RC_RECEIVER
RC_UNKNOWN_RSSI = 255  # RC_CHANNELS.rssi: "invalid/unknown"
RC_FRESH_S = 3.0  # an RC report older than this says nothing about the pilot now


@dataclass(frozen=True, slots=True)
class RcState:
    """What the vehicle last said about its RC link, the pilot's sticks: SYS_STATUS's RC-receiver
    bits (present / healthy; ArduCopter sets healthy when ``ap.rc_receiver_present &&
    !failsafe.radio``, ``GCS_Mavlink.cpp``) and RC_CHANNELS (``chancount``, ``rssi``, the raw
    channels in us), each with the time it came (our clock). None: never reported."""

    receiver_present: bool | None = None
    receiver_healthy: bool | None = None
    status_s: float = -math.inf
    channel_count: int | None = None
    rssi: int | None = None
    channels_us: tuple[int, ...] = ()
    channels_s: float = -math.inf

    def with_status(self, sensors_present: int, sensors_health: int, t_s: float) -> RcState:
        return RcState(
            bool(sensors_present & SENSOR_RC_RECEIVER),
            bool(sensors_health & SENSOR_RC_RECEIVER),
            t_s,
            self.channel_count,
            self.rssi,
            self.channels_us,
            self.channels_s,
        )

    def with_channels(self, count: int, rssi: int, channels_us: Sequence[int], t_s: float) -> RcState:
        return RcState(
            self.receiver_present,
            self.receiver_healthy,
            self.status_s,
            int(count),
            int(rssi),
            tuple(int(c) for c in channels_us),
            t_s,
        )


class CommandResult(Enum):
    """The answer to a command: MAVLink's ``MAV_RESULT`` values, plus ``NO_ANSWER``."""

    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    UNSUPPORTED = 3
    FAILED = 4
    IN_PROGRESS = 5
    CANCELLED = 6
    NO_ANSWER = -1

    @classmethod
    def from_mav_result(cls, value: int | None) -> CommandResult:
        if value is None:
            return cls.NO_ANSWER
        try:
            return cls(int(value))
        except ValueError:
            return cls.FAILED

    @property
    def accepted(self) -> bool:
        return self is CommandResult.ACCEPTED


@dataclass(frozen=True, slots=True)
class ParamCheck:
    """What the start-up parameter reads found: ``problems`` refuse engagement; the values feed
    the thrust model (hover thrust prior, ArduPilot angle boost)."""

    problems: tuple[str, ...]
    hover_thrust: float | None = None
    thr_mdl_fac: float | None = None
    angle_boost: bool | None = None  # None: the autopilot does not scale thrust with tilt
    notes: tuple[str, ...] = ()
    speeds: SpeedLimits | None = None  # None: not all of the autopilot's speed parameters read
    # the autopilot's attitude shaping (ArduPilot AC_AttitudeControl), None: none to model
    shaping: ShapingParams | None = None


@dataclass(frozen=True, slots=True)
class SpeedLimits:
    """The autopilot's own limits on position control: horizontal speed, climb and descent
    rates (m/s) and horizontal acceleration (m/s^2), as its parameters (``source``) set them."""

    xy_m_s: float
    up_m_s: float
    down_m_s: float
    acc_xy_m_s2: float
    source: str

    @classmethod
    def from_params(
        cls, values: Mapping[str, float | None], names: tuple[str, str, str, str], scale: float = 1.0
    ) -> SpeedLimits | None:
        """From the parameters ``names`` (horizontal speed, up, down, horizontal acceleration)
        times ``scale`` (ArduPilot's are in cm); None unless all four are finite and positive."""
        vals = [values.get(n) for n in names]
        if any(v is None or not math.isfinite(v) or v <= 0.0 for v in vals):
            return None
        xy, up, down, acc = (float(v) * scale for v in vals if v is not None)
        return cls(xy, up, down, acc, ", ".join(names))


HOVER_RANGE = (0.05, 0.95)  # a hover thrust outside this is not a vehicle that hovers


@dataclass(frozen=True, slots=True)
class HoverPrior:
    """The hover thrust a vehicle's parameters (or a log's) give: ``value`` in
    :data:`HOVER_RANGE`, or None; ``source`` names where it came from (``MPC_THR_HOVER``,
    ``THR_MID / 1000``; ``""`` without one); ``problem`` says why a value present was refused."""

    value: float | None
    source: str = ""
    problem: str | None = None


@dataclass(frozen=True, slots=True)
class LogThrust:
    """What a log's thrust fields mean on this autopilot (the replay's thrust input).

    ``attitude_targets``: ``(SET_)ATTITUDE_TARGET.thrust`` is a normalised thrust;
    ``motor_throttle``: ``VFR_HUD.throttle`` is the motor throttle (percent) and may stand in for
    it; ``angle_boost``: the autopilot divides an attitude target's thrust by ``cos(tilt)``;
    ``note``: why attitude targets are not thrust, when they are not."""

    attitude_targets: bool
    motor_throttle: bool = False
    angle_boost: bool = False
    note: str = ""


class Autopilot(Protocol):
    """One autopilot family, as the runner, the supervisor, the links, the proxy and the replay
    see it. ``tests/autopilot/test_autopilot_contract.py`` runs every member over every registered module."""

    name: str  # "px4", "ardupilot": the registry's and the command line's name
    display_name: str  # "PX4", "ArduPilot": for messages
    mav_autopilot: int  # HEARTBEAT.autopilot (MAV_AUTOPILOT)
    engaged_mode_name: str  # the mode our setpoints fly in, for messages
    # the switch to the engaged mode needs our setpoints streaming first (PX4 OFFBOARD); False:
    # they fly as soon as the vehicle is in that mode, whoever switched it (ArduPilot GUIDED)
    needs_prestream: bool
    # the engaged mode is also the take-off mode: a request for it on the ground prepares a
    # take-off, it does not engage (ArduPilot GUIDED, ``ArduCopter/takeoff.cpp``)
    takeoff_in_engaged_mode: bool
    param_names: tuple[str, ...]  # read at start-up, handed to check_params
    required_params: dict[str, float]  # values check_params insists on (a simulator can preset them)
    log_param_names: tuple[str, ...]  # parameters the replay takes from a log (PARAM_VALUE, PARM)
    mass_param_names: tuple[str, ...]  # parameters that give the vehicle's mass in kg, if any
    local_frames: tuple[int, ...]  # the MAV_FRAMEs SET_POSITION_TARGET_LOCAL_NED may use

    def is_engaged(self, mode: ModeSample) -> bool:
        """The vehicle flies our attitude setpoints in this mode."""
        ...

    # the vehicles (:meth:`vehicle_name`) whose HEARTBEAT system_status says landed or not
    heartbeat_landed_vehicles: frozenset[str]

    def landed(self, mode: ModeSample | None, landed_state: int | None, vehicle: str = "") -> bool | None:
        """On the ground (True), in the air (False) or not known (None), as the autopilot itself
        reports it: the HEARTBEAT ``mode`` where its ``system_status`` carries it, or
        ``EXTENDED_SYS_STATE.landed_state`` (None: never sent; ``vehicle``: see
        :meth:`vehicle_name`). Never guessed from a height."""
        ...

    def mode_name(self, custom_mode: int, vehicle: str = "") -> str:
        """HEARTBEAT ``custom_mode`` as the autopilot names it (``vehicle``: see :meth:`vehicle_name`)."""
        ...

    def takeoff_complete(self, mode: ModeSample) -> bool: ...

    def engage_command(self) -> Command: ...

    def handback_command(self, kind: str, rc: RcState | None = None, now_s: float = 0.0) -> Command:
        """``kind``: ``hold`` or ``land``; for ``hold``, a mode that holds without a pilot unless
        ``rc`` (as of ``now_s``) shows one at the sticks (:meth:`handback_choice`)."""
        ...

    def handback_choice(self, kind: str, rc: RcState | None = None, now_s: float = 0.0) -> tuple[str, str]:
        """``(mode name, why)`` of :meth:`handback_command`, for messages."""
        ...

    def handback_fallback(self) -> str | None:
        """The hand-back ``kind`` to ask for when the vehicle refused the hold (a mode that
        needs the position it no longer has), or None where the autopilot's own failsafe takes
        it from there."""
        ...

    # RC_CHANNELS (and SYS_STATUS) rates the hand-back's choice needs, asked at start-up (0: none)
    rc_report_rate_hz: float

    def takeoff_commands(self, altitude_m: float) -> list[Command]: ...

    def check_params(self, values: dict[str, float | None]) -> ParamCheck: ...

    def vehicle_name(self, mav_type: int | None) -> str:
        """The mode-table key for a HEARTBEAT ``type`` (e.g. ``px4``, ``copter``, ``sub``)."""
        ...

    def describe_mode(self, vehicle: str, mode: ModeSample | None) -> str:
        """The mode's name, suffixed ``(disarmed)`` when the vehicle is not armed."""
        ...

    def mode_number(self, name: str, vehicle: str = "") -> int | None:
        """The HEARTBEAT ``custom_mode`` :meth:`mode_name` names ``name`` (None if unknown)."""
        ...

    def is_multirotor(self, vehicle: str) -> bool:
        """The multirotor model (thrust along body -z against gravity) describes ``vehicle``
        (a :meth:`vehicle_name`)."""
        ...

    def decode_param(self, value: float, param_type: int) -> float:
        """PARAM_VALUE's ``param_value`` (a float on the wire) as the parameter's value, for a
        ``param_type`` (MAV_PARAM_TYPE)."""
        ...

    def hover_prior(self, values: Mapping[str, float | None]) -> HoverPrior:
        """The hover thrust the parameters ``values`` give (live: :attr:`param_names` read from
        the vehicle; replay: a log's :attr:`log_param_names`)."""
        ...

    def log_thrust(self, params: Mapping[str, float], mav_type: int | None) -> LogThrust:
        """What a log's thrust fields mean, given the log's parameters and HEARTBEAT ``type``."""
        ...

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
        """SET_POSITION_TARGET_LOCAL_NED in ``frame`` as this autopilot flies it, in local NED.
        ``target`` holds the message's groups with ignored axes filled in (position from the
        current reference, velocity and acceleration zero; None: the group is absent),
        ``given_pos`` its x/y/z as sent; :class:`~eso_offboard.autopilot.frames.FrameError` for
        a frame it does not take."""
        ...

    def local_ne(
        self, origin_lat_deg: float, origin_lon_deg: float, lat_deg: float, lon_deg: float
    ) -> tuple[float, float]:
        """North and east (m) of a global position from the local origin, as this autopilot
        places a SET_POSITION_TARGET_GLOBAL_INT."""
        ...


def hover_prior_from(
    values: Mapping[str, float | None], candidates: Sequence[tuple[str, float]], hint: str = ""
) -> HoverPrior:
    """The first of ``candidates`` (parameter name, divisor to a 0..1 thrust) present in
    ``values`` with a scaled value inside :data:`HOVER_RANGE`; a value present outside it is
    skipped, and is the ``problem`` when no candidate gives a prior."""
    low, high = HOVER_RANGE
    problem: str | None = None
    for name, divisor in candidates:
        raw = values.get(name)
        if raw is None:
            continue
        source = name if divisor == 1.0 else f"{name} / {divisor:g}"
        value = raw / divisor
        if low <= value <= high:
            return HoverPrior(value, source)
        if problem is None:
            problem = f"{source} = {value:g}: outside {low:g}..{high:g}{hint}"
    return HoverPrior(None, "", problem)


def landed_from_state(landed_state: int | None) -> bool | None:
    """``EXTENDED_SYS_STATE.landed_state``: ON_GROUND landed; IN_AIR, TAKEOFF, LANDING not;
    UNDEFINED (0), a value MAV_LANDED_STATE does not define, or never sent (None) not known."""
    if landed_state not in (1, 2, 3, 4):
        return None
    return landed_state == MAV_LANDED_STATE_ON_GROUND


def describe(name: str, mode: ModeSample | None) -> str:
    """``name`` suffixed ``(disarmed)`` when ``mode`` says disarmed; ``unknown`` without a mode."""
    if mode is None:
        return "unknown"
    return name if mode.armed else f"{name} (disarmed)"
