"""Faults the mock can inject: link, position stream, heartbeat, reboot, pilot, failsafe.

A fault is active from ``start_s`` for ``duration_s`` (None = to the end). Times are seconds since
:meth:`sitl.MockVehicle.start` for faults given at construction, and since the call for
:meth:`sitl.MockVehicle.inject`. From the CLI: ``KIND[:key=value,...][@START][+DURATION]``, e.g.
``packet_loss:direction=both,probability=0.3@0+60`` or ``position_off@5+2`` or
``mode_switch:mode=POSCTL@12``.

Position faults act on the ``LOCAL_POSITION_NED`` stream the mock sends, not on its own
estimate (the autopilot keeps flying on good data, as with a broken telemetry link), except
``position_lost``: the autopilot's own estimate has no position (EKF without GPS), so no
LOCAL_POSITION_NED goes out (``send_local_position`` has nothing to send) and the autopilot
refuses the modes that need a position (ArduCopter ``Copter::set_mode``: ``requires_GPS()``
without ``position_ok()``, "requires position"). Its EKF failsafe (``ekf_check.cpp``) is not
modelled.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

Vec3 = tuple[float, float, float]

POSITION_KINDS = (
    "position_off",
    "position_stuck",
    "position_nan",
    "position_jump",
    "position_slow",
    "position_delay",
    "position_intermittent",
    "position_lost",
)
PACKET_KINDS = ("packet_loss", "packet_duplicate", "packet_reorder", "packet_delay")
EVENT_KINDS = ("reboot", "mode_switch", "failsafe")
KINDS = POSITION_KINDS + PACKET_KINDS + ("heartbeat_stop",) + EVENT_KINDS


class FaultError(ValueError):
    """A fault specification is invalid; the message names the fault and the field."""


@dataclass
class Fault:
    """One fault. Fields other than kind/start/duration apply to the kinds named beside them."""

    kind: str
    start_s: float = 0.0
    duration_s: float | None = None
    direction: str = "both"  # packet_*: in | out | both (in = to the mock)
    probability: float = 1.0  # packet_loss / packet_duplicate / packet_reorder
    delay_s: float = 0.05  # packet_delay / packet_reorder (hold time) / position_delay
    rate_hz: float = 5.0  # position_slow
    offset_m: Vec3 = (5.0, 0.0, 0.0)  # position_jump
    period_s: float = 1.0  # position_intermittent: on for on_fraction of each period
    on_fraction: float = 0.5
    mode: str = ""  # mode_switch: mode name of the personality (e.g. POSCTL, LOITER)
    action: str = "land"  # failsafe: land | rtl | hold
    text: str = "Low battery"  # failsafe: STATUSTEXT
    fired: bool = dataclasses.field(default=False, repr=False)

    def __post_init__(self) -> None:
        where = f"fault {self.kind!r}"
        if self.kind not in KINDS:
            raise FaultError(f"{where}: unknown kind (known: {', '.join(KINDS)})")
        if self.direction not in ("in", "out", "both"):
            raise FaultError(f"{where}: direction must be in, out or both, got {self.direction!r}")
        if not 0.0 <= self.probability <= 1.0:
            raise FaultError(f"{where}: probability must be in [0, 1], got {self.probability}")
        for name in ("start_s", "delay_s", "rate_hz", "period_s", "on_fraction"):
            v = getattr(self, name)
            if not math.isfinite(v) or v < 0.0:
                raise FaultError(f"{where}: {name} must be finite and >= 0, got {v}")
        if self.duration_s is not None and not (math.isfinite(self.duration_s) and self.duration_s >= 0):
            raise FaultError(f"{where}: duration_s must be finite and >= 0, got {self.duration_s}")
        if self.kind == "position_slow" and self.rate_hz <= 0.0:
            raise FaultError(f"{where}: rate_hz must be > 0")
        if self.kind == "mode_switch" and not self.mode:
            raise FaultError(f"{where}: needs mode=NAME")
        if self.action not in ("land", "rtl", "hold"):
            raise FaultError(f"{where}: action must be land, rtl or hold, got {self.action!r}")
        self.offset_m = tuple(float(v) for v in self.offset_m)  # type: ignore[assignment]
        if len(self.offset_m) != 3:
            raise FaultError(f"{where}: offset_m needs 3 values")

    def active(self, t_s: float) -> bool:
        if t_s < self.start_s:
            return False
        return self.duration_s is None or t_s < self.start_s + self.duration_s

    def applies(self, direction: str) -> bool:
        return self.direction in ("both", direction)


def fault_from_mapping(data: dict[str, Any], where: str = "fault") -> Fault:
    if not isinstance(data, dict) or "kind" not in data:
        raise FaultError(f"{where}: expected a mapping with a 'kind'")
    known = {f.name for f in dataclasses.fields(Fault)} - {"fired"}
    unknown = set(data) - known
    if unknown:
        raise FaultError(
            f"{where}: unknown key(s) {', '.join(sorted(unknown))} (known: {', '.join(sorted(known))})"
        )
    try:
        return Fault(**data)
    except TypeError as exc:
        raise FaultError(f"{where}: {exc}") from exc


def parse_fault(spec: str) -> Fault:
    """Parse ``KIND[:key=value,...][@START][+DURATION]`` (see module docstring)."""
    text = spec.strip()
    duration: float | None = None
    start = 0.0
    try:
        if "+" in text.rsplit("@", 1)[-1] and "@" in text:
            text, dur = text.rsplit("+", 1)
            duration = float(dur)
        if "@" in text:
            text, st = text.rsplit("@", 1)
            start = float(st)
    except ValueError as exc:
        raise FaultError(f"fault {spec!r}: bad @START or +DURATION ({exc})") from exc
    kind, _, rest = text.partition(":")
    data: dict[str, Any] = {"kind": kind, "start_s": start, "duration_s": duration}
    for item in filter(None, rest.split(",")):
        key, eq, value = item.partition("=")
        if not eq:
            raise FaultError(f"fault {spec!r}: expected key=value, got {item!r}")
        if key == "offset_m":
            parts = value.split("/")
            data[key] = tuple(float(p) for p in parts)
        elif key in ("direction", "mode", "action", "text"):
            data[key] = value
        else:
            try:
                data[key] = float(value)
            except ValueError as exc:
                raise FaultError(f"fault {spec!r}: {key} must be a number, got {value!r}") from exc
    return fault_from_mapping(data, f"fault {spec!r}")


def as_fault(f: Fault | dict[str, Any] | str) -> Fault:
    if isinstance(f, Fault):
        return dataclasses.replace(f, fired=False)
    if isinstance(f, str):
        return parse_fault(f)
    return fault_from_mapping(f)
