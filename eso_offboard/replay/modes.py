"""Flight-mode labels for the replay, from the autopilot modules (:mod:`eso_offboard.autopilot`).

A label is the mode's name as its autopilot names it (for ArduPilot: per vehicle, the replay's
``vehicle`` name ``copter``, ``sub``, ``plane``, ``rover``; ``px4`` for PX4), suffixed
``(disarmed)`` when the vehicle is not armed; ``unknown`` before any mode sample.
"""

from __future__ import annotations

from eso_offboard.autopilot import lookup
from eso_offboard.autopilot.base import describe as _describe
from eso_offboard.samples import ModeSample


def describe(vehicle: str, mode: ModeSample | None) -> str:
    """The label of ``mode`` (see the module docstring)."""
    if mode is None:
        return "unknown"
    autopilot = lookup(mode.autopilot)
    if autopilot is None:
        return _describe(f"MODE_{mode.custom_mode}", mode)
    return autopilot.describe_mode(vehicle, mode)
