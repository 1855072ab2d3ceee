"""ArduPilot (Copter first): modes, engage / hand-back / take-off, parameter checks, log names.

HEARTBEAT ``custom_mode`` is the vehicle's mode number, whose meaning depends on the vehicle
(ArduCopter ``mode.h``, ArduSub ``mode.h``, ArduPlane ``mode.h``, Rover ``mode.h``).
"""

from __future__ import annotations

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

MAV_AUTOPILOT_ARDUPILOTMEGA = 3
GUIDED, LOITER, LAND, GUIDED_NOGPS = 4, 5, 9, 20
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


class ArduPilot:
    name = "ardupilot"
    mav_autopilot = MAV_AUTOPILOT_ARDUPILOTMEGA
    engaged_mode_name = "GUIDED"
    needs_prestream = False
    param_names = ("GUID_OPTIONS", "GUID_TIMEOUT", "MOT_THST_HOVER", "ATC_ANGLE_BOOST")
    required_params = {"GUID_OPTIONS": float(GUID_OPTIONS_SET_ATTITUDE_TARGET_THROTTLE)}

    def is_engaged(self, mode: ModeSample) -> bool:
        return mode.custom_mode in (GUIDED, GUIDED_NOGPS)

    def mode_name(self, custom_mode: int, vehicle: str = "copter") -> str:
        table = MODES.get(vehicle or "copter")
        if table is None:
            return f"MODE_{custom_mode}"
        return table.get(custom_mode, f"MODE_{custom_mode}")

    def describe_mode(self, vehicle: str, mode: ModeSample | None) -> str:
        return describe(self.mode_name(mode.custom_mode, vehicle) if mode else "", mode)

    def vehicle_name(self, mav_type: int | None) -> str:
        return _MAV_TYPE_VEHICLE.get(mav_type if mav_type is not None else -1, "copter")

    def takeoff_complete(self, mode: ModeSample) -> bool:
        return False  # ArduPilot stays in GUIDED: judged from the altitude alone

    def engage_command(self) -> Command:
        return CMD_DO_SET_MODE, (1.0, float(GUIDED))

    def handback_command(self, kind: str) -> Command:
        return CMD_DO_SET_MODE, (1.0, float({"hold": LOITER, "land": LAND}[kind]))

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
        hover = hover_prior(values, "MOT_THST_HOVER", problems)
        return ParamCheck(tuple(problems), hover, None, bool(boost), tuple(notes))
