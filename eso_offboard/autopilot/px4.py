"""PX4: modes, engage / hand-back / take-off, parameter checks, log names.

HEARTBEAT ``custom_mode = (main << 16) | (sub << 24)`` (PX4 ``src/modules/commander/px4_custom_mode.h``);
``MAV_CMD_DO_SET_MODE`` takes param1 = 1 (custom mode enabled), param2 = main, param3 = sub.
"""

from __future__ import annotations

import math

from eso_offboard.autopilot.base import (
    CMD_COMPONENT_ARM_DISARM,
    CMD_DO_SET_MODE,
    CMD_NAV_TAKEOFF,
    Command,
    ParamCheck,
    describe,
    hover_prior,
)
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


class Px4:
    name = "px4"
    mav_autopilot = MAV_AUTOPILOT_PX4
    engaged_mode_name = "OFFBOARD"
    needs_prestream = True
    param_names = ("COM_OF_LOSS_T", "COM_OBL_RC_ACT", "MPC_THR_HOVER", "THR_MDL_FAC")
    required_params: dict[str, float] = {}

    def is_engaged(self, mode: ModeSample) -> bool:
        return mode.custom_mode == OFFBOARD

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

    def describe_mode(self, vehicle: str, mode: ModeSample | None) -> str:
        return describe(self.mode_name(mode.custom_mode) if mode else "", mode)

    def vehicle_name(self, mav_type: int | None) -> str:
        return "px4"

    def takeoff_complete(self, mode: ModeSample) -> bool:
        """PX4 switches AUTO.TAKEOFF -> AUTO.LOITER when its take-off altitude is reached."""
        return mode.custom_mode == custom_mode(MAIN_AUTO, AUTO_LOITER)

    def engage_command(self) -> Command:
        return CMD_DO_SET_MODE, (1.0, float(MAIN_OFFBOARD), 0.0)

    def handback_command(self, kind: str) -> Command:
        sub = {"hold": AUTO_LOITER, "land": AUTO_LAND}[kind]
        return CMD_DO_SET_MODE, (1.0, float(MAIN_AUTO), float(sub))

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
        hover = hover_prior(values, "MPC_THR_HOVER", problems, ", set it to the real hover thrust")
        return ParamCheck(tuple(problems), hover, values.get("THR_MDL_FAC"), None, tuple(notes))
