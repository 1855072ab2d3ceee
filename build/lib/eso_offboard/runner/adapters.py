"""PX4 and ArduPilot behind one interface: modes, engage and hand-back commands, start-up
parameter checks, thrust meaning (DESIGN.md sections 2 and 3).

An adapter only describes; the runner sends. Commands are ``(MAV_CMD, params)`` tuples for
COMMAND_LONG.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from eso_offboard.samples import ModeSample

MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_PX4 = 12
CMD_DO_SET_MODE = 176
CMD_COMPONENT_ARM_DISARM = 400
CMD_NAV_TAKEOFF = 22

Command = tuple[int, tuple[float, ...]]


def px4_custom_mode(main: int, sub: int = 0) -> int:
    return (main << 16) | (sub << 24)


PX4_MODES = {
    px4_custom_mode(1): "MANUAL",
    px4_custom_mode(2): "ALTCTL",
    px4_custom_mode(3): "POSCTL",
    px4_custom_mode(6): "OFFBOARD",
    px4_custom_mode(7): "STABILIZED",
    px4_custom_mode(4, 2): "AUTO.TAKEOFF",
    px4_custom_mode(4, 3): "AUTO.LOITER",
    px4_custom_mode(4, 5): "AUTO.RTL",
    px4_custom_mode(4, 6): "AUTO.LAND",
}
ARDUPILOT_MODES = {
    0: "STABILIZE",
    2: "ALT_HOLD",
    3: "AUTO",
    4: "GUIDED",
    5: "LOITER",
    6: "RTL",
    9: "LAND",
    16: "POSHOLD",
    17: "BRAKE",
    20: "GUIDED_NOGPS",
}


@dataclass(frozen=True, slots=True)
class ParamCheck:
    """What the start-up parameter reads found: problems refuse engagement; values feed the
    thrust model (hover thrust prior, ArduPilot angle boost)."""

    problems: tuple[str, ...]
    hover_thrust: float | None = None
    thr_mdl_fac: float | None = None
    angle_boost: bool = False
    notes: tuple[str, ...] = ()


class Px4Adapter:
    name = "px4"
    autopilot_id = MAV_AUTOPILOT_PX4
    engaged_mode_name = "OFFBOARD"
    param_names = ("COM_OF_LOSS_T", "COM_OBL_RC_ACT", "MPC_THR_HOVER", "THR_MDL_FAC")
    thrust_meaning = "px4"

    def is_engaged(self, mode: ModeSample) -> bool:
        return mode.custom_mode == px4_custom_mode(6)

    def mode_name(self, mode: ModeSample) -> str:
        return PX4_MODES.get(mode.custom_mode, f"custom_mode {mode.custom_mode}")

    def takeoff_complete(self, mode: ModeSample) -> bool:
        """PX4 switches AUTO.TAKEOFF -> AUTO.LOITER when its take-off altitude is reached."""
        return mode.custom_mode == px4_custom_mode(4, 3)

    def engage_command(self) -> Command:
        return CMD_DO_SET_MODE, (1.0, 6.0, 0.0)

    def handback_command(self, kind: str) -> Command:
        sub = {"hold": 3, "land": 6}[kind]
        return CMD_DO_SET_MODE, (1.0, 4.0, float(sub))

    def takeoff_commands(self, altitude_m: float) -> list[Command]:
        # Arm, then AUTO.TAKEOFF via NAV_TAKEOFF (altitude param7 AMSL; NaN = the vehicle's default).
        return [
            (CMD_COMPONENT_ARM_DISARM, (1.0,)),
            (CMD_NAV_TAKEOFF, (0.0, 0.0, 0.0, math.nan, math.nan, math.nan, math.nan)),
        ]

    def check_params(self, values: dict[str, float | None], heartbeat_timeout_s: float) -> ParamCheck:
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
        hover = values.get("MPC_THR_HOVER")
        if hover is not None and not 0.05 <= hover <= 0.95:
            problems.append(f"MPC_THR_HOVER = {hover:g}: outside 0.05..0.95, set it to the real hover thrust")
            hover = None
        return ParamCheck(tuple(problems), hover, values.get("THR_MDL_FAC"), False, tuple(notes))


class ArduPilotAdapter:
    name = "ardupilot"
    autopilot_id = MAV_AUTOPILOT_ARDUPILOTMEGA
    engaged_mode_name = "GUIDED"
    param_names = ("GUID_OPTIONS", "GUID_TIMEOUT", "MOT_THST_HOVER", "ATC_ANGLE_BOOST")
    thrust_meaning = "ardupilot"

    def is_engaged(self, mode: ModeSample) -> bool:
        return mode.custom_mode in (4, 20)

    def mode_name(self, mode: ModeSample) -> str:
        return ARDUPILOT_MODES.get(mode.custom_mode, f"mode {mode.custom_mode}")

    def takeoff_complete(self, mode: ModeSample) -> bool:
        return False  # ArduPilot stays in GUIDED: judged from the altitude alone

    def engage_command(self) -> Command:
        return CMD_DO_SET_MODE, (1.0, 4.0)

    def handback_command(self, kind: str) -> Command:
        return CMD_DO_SET_MODE, (1.0, {"hold": 5.0, "land": 9.0}[kind])

    def takeoff_commands(self, altitude_m: float) -> list[Command]:
        return [
            (CMD_DO_SET_MODE, (1.0, 4.0)),
            (CMD_COMPONENT_ARM_DISARM, (1.0,)),
            (CMD_NAV_TAKEOFF, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, float(altitude_m))),
        ]

    def check_params(self, values: dict[str, float | None], heartbeat_timeout_s: float) -> ParamCheck:
        problems: list[str] = []
        notes: list[str] = []
        opts = values.get("GUID_OPTIONS")
        if opts is None:
            problems.append("could not read GUID_OPTIONS: the meaning of thrust is unknown")
        elif not int(opts) & 8:
            problems.append(
                f"GUID_OPTIONS = {int(opts)}: bit 3 (value 8) is not set, so ArduPilot reads thrust as a "
                f"climb rate; set GUID_OPTIONS = {int(opts) | 8}"
            )
        boost = values.get("ATC_ANGLE_BOOST")
        if boost is None:
            problems.append("could not read ATC_ANGLE_BOOST: throttle scaling with tilt is unknown")
        timeout = values.get("GUID_TIMEOUT")
        if timeout is not None:
            notes.append(f"GUID_TIMEOUT = {timeout:g} s")
        hover = values.get("MOT_THST_HOVER")
        if hover is not None and not 0.05 <= hover <= 0.95:
            problems.append(f"MOT_THST_HOVER = {hover:g}: outside 0.05..0.95")
            hover = None
        return ParamCheck(tuple(problems), hover, None, bool(boost), tuple(notes))


def adapter_for(autopilot: int | str) -> Px4Adapter | ArduPilotAdapter:
    """The adapter for a HEARTBEAT ``autopilot`` field (12 PX4, 3 ArduPilot) or a name."""
    if autopilot in (MAV_AUTOPILOT_PX4, "px4"):
        return Px4Adapter()
    if autopilot in (MAV_AUTOPILOT_ARDUPILOTMEGA, "ardupilot"):
        return ArduPilotAdapter()
    raise ValueError(f"unsupported autopilot {autopilot!r}: expected PX4 (12) or ArduPilot (3)")
