"""What every autopilot module provides, and the typed results of commands.

An autopilot module (:mod:`~eso_offboard.autopilot.px4`, :mod:`~eso_offboard.autopilot.ardupilot`)
only describes: mode encoding and names, the engage / hand-back / take-off command sequences, the
start-up parameter checks and the names its logs use. The link sends, the supervisor decides.
Commands are ``(MAV_CMD, params)`` tuples for COMMAND_LONG.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import Protocol

from eso_offboard.samples import ModeSample

Command = tuple[int, tuple[float, ...]]

CMD_NAV_TAKEOFF = 22
CMD_DO_SET_MODE = 176
CMD_COMPONENT_ARM_DISARM = 400
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_SAFETY_ARMED = 128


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


class Autopilot(Protocol):
    """One autopilot family, as the runner, the supervisor, the links and the replay see it."""

    name: str  # "px4", "ardupilot"
    mav_autopilot: int  # HEARTBEAT.autopilot (MAV_AUTOPILOT)
    engaged_mode_name: str  # the mode our setpoints fly in, for messages
    # the switch to the engaged mode needs our setpoints streaming first (PX4 OFFBOARD); False:
    # they fly as soon as the vehicle is in that mode, whoever switched it (ArduPilot GUIDED)
    needs_prestream: bool
    param_names: tuple[str, ...]  # read at start-up, handed to check_params
    required_params: dict[str, float]  # values check_params insists on (a simulator can preset them)

    def is_engaged(self, mode: ModeSample) -> bool:
        """The vehicle flies our attitude setpoints in this mode."""
        ...

    def mode_name(self, custom_mode: int, vehicle: str = "") -> str:
        """HEARTBEAT ``custom_mode`` as the autopilot names it (``vehicle``: see :meth:`vehicle_name`)."""
        ...

    def takeoff_complete(self, mode: ModeSample) -> bool: ...

    def engage_command(self) -> Command: ...

    def handback_command(self, kind: str) -> Command:
        """``kind``: ``hold`` or ``land``."""
        ...

    def takeoff_commands(self, altitude_m: float) -> list[Command]: ...

    def check_params(self, values: dict[str, float | None]) -> ParamCheck: ...

    def vehicle_name(self, mav_type: int | None) -> str:
        """The mode-table key for a HEARTBEAT ``type`` (e.g. ``px4``, ``copter``, ``sub``)."""
        ...

    def describe_mode(self, vehicle: str, mode: ModeSample | None) -> str:
        """The mode's name, suffixed ``(disarmed)`` when the vehicle is not armed."""
        ...


def hover_prior(
    values: dict[str, float | None], name: str, problems: list[str], hint: str = ""
) -> float | None:
    """The hover thrust parameter ``name`` as a prior, or None (a value outside 0.05..0.95 is a
    problem, appended to ``problems``)."""
    hover = values.get(name)
    if hover is not None and not 0.05 <= hover <= 0.95:
        problems.append(f"{name} = {hover:g}: outside 0.05..0.95{hint}")
        return None
    return hover


def describe(name: str, mode: ModeSample | None) -> str:
    """``name`` suffixed ``(disarmed)`` when ``mode`` says disarmed; ``unknown`` without a mode."""
    if mode is None:
        return "unknown"
    return name if mode.armed else f"{name} (disarmed)"
