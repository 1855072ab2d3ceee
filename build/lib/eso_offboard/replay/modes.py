"""Flight-mode names from HEARTBEAT ``custom_mode`` (PX4, ArduPilot) and PX4 ``nav_state``.

PX4 packs ``custom_mode = (main << 16) | (sub << 24)`` (DESIGN.md section 3); ArduPilot sends
the vehicle's mode number, whose meaning depends on the vehicle (Copter, Sub, Plane, Rover).
"""

from __future__ import annotations

from eso_offboard.samples import ModeSample

_PX4_MAIN = {1: "MANUAL", 2: "ALTCTL", 3: "POSCTL", 4: "AUTO", 5: "ACRO", 6: "OFFBOARD", 7: "STABILIZED",
             8: "RATTITUDE"}  # fmt: skip
_PX4_AUTO_SUB = {1: "READY", 2: "TAKEOFF", 3: "LOITER", 4: "MISSION", 5: "RTL", 6: "LAND", 8: "FOLLOW_TARGET",
                 9: "PRECLAND", 10: "VTOL_TAKEOFF"}  # fmt: skip
_PX4_POSCTL_SUB = {0: "", 1: "ORBIT", 2: "SLOW"}

_ARDUPILOT = {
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

# PX4 vehicle_status.nav_state -> (main, sub) custom mode (as PX4's commander reports it)
_NAV_STATE_TO_MAIN_SUB = {
    0: (1, 0), 1: (2, 0), 2: (3, 0), 3: (4, 4), 4: (4, 3), 5: (4, 5), 6: (3, 2), 10: (5, 0),
    12: (4, 6), 13: (1, 0), 14: (6, 0), 15: (7, 0), 17: (4, 2), 18: (4, 6), 19: (4, 8), 20: (4, 9),
    21: (3, 1), 22: (4, 10),
}  # fmt: skip

CUSTOM_MODE_ENABLED = 1
SAFETY_ARMED = 128


def px4_custom_mode(main: int, sub: int = 0) -> int:
    return (main << 16) | (sub << 24)


def px4_custom_mode_from_nav_state(nav_state: int) -> int | None:
    """PX4 ``nav_state`` (ULog ``vehicle_status``) -> HEARTBEAT ``custom_mode``, None if unknown."""
    main_sub = _NAV_STATE_TO_MAIN_SUB.get(nav_state)
    return None if main_sub is None else px4_custom_mode(*main_sub)


def px4_mode_name(custom_mode: int) -> str:
    main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
    name = _PX4_MAIN.get(main)
    if name is None:
        return f"PX4_MODE_{custom_mode}"
    if main == 4:
        return f"AUTO.{_PX4_AUTO_SUB.get(sub, str(sub))}"
    if main == 3 and _PX4_POSCTL_SUB.get(sub):
        return f"POSCTL.{_PX4_POSCTL_SUB[sub]}"
    return name


def mode_name(vehicle: str, custom_mode: int) -> str:
    """Name of ``custom_mode`` for ``vehicle`` (``px4``, ``copter``, ``sub``, ``plane``, ``rover``)."""
    if vehicle == "px4":
        return px4_mode_name(custom_mode)
    table = _ARDUPILOT.get(vehicle)
    if table is None:
        return f"MODE_{custom_mode}"
    return table.get(custom_mode, f"MODE_{custom_mode}")


def describe(vehicle: str, mode: ModeSample | None) -> str:
    """Mode name, suffixed ``(disarmed)`` when the vehicle is not armed; ``"unknown"`` if None."""
    if mode is None:
        return "unknown"
    name = mode_name(vehicle, mode.custom_mode)
    return name if mode.armed else f"{name} (disarmed)"
