"""What the flight did, for the replay's summary: its modes in order, arming, take-offs and
touchdowns, and how the armed time splits between the ground and the air.

Fed as the replay runs (:meth:`FlightTimeline.mode` with each mode sample, :meth:`position` with
each accepted position); :meth:`summary` gives the ``flight`` entry of ``summary.json`` with a
one-line ``text`` the command prints.

On the ground or in the air: the log says so where the autopilot reports it, never guessed from
the altitude. ArduCopter's HEARTBEAT carries it: ``system_status`` is ``MAV_STATE_STANDBY`` while
``ap.land_complete`` holds and ``MAV_STATE_ACTIVE`` otherwise, ``MAV_STATE_CRITICAL`` in a
failsafe (``ArduCopter/GCS_MAVLink_Copter.cpp``, ``vehicle_system_status``); its DataFlash log
records the same flag's changes as events (the reader turns them into that status). PX4's
``system_status`` says armed, not landed; its flag is ``EXTENDED_SYS_STATE.landed_state`` in a
tlog and ``vehicle_land_detected`` in a ULog (:class:`~eso_offboard.replay.readers.base.LandedSample`).
A log with none of these gives the armed time only. The first report also tells the state
before it (a take-off was on the ground until then), unless a report said "not known" first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from eso_offboard.autopilot import lookup
from eso_offboard.samples import ModeSample

MAX_LISTED = 50  # timeline entries kept (a log that flips modes all day stays small)
# where the landed state comes from, by log format: the HEARTBEAT (ArduCopter) and the flag
# apart from it (a LandedSample)
HEARTBEAT_SOURCE = {"tlog": "HEARTBEAT system_status", "dataflash": "EV LAND_COMPLETE / NOT_LANDED"}
FLAG_SOURCE = {"tlog": "EXTENDED_SYS_STATE landed_state", "ulog": "vehicle_land_detected"}


def heartbeat_landed(mode: ModeSample, vehicle: str) -> tuple[bool, bool | None]:
    """Whether ``vehicle``'s HEARTBEAT carries the landed state, and what it says (on the
    ground, in the air, not known), as the autopilot's module reads it
    (:meth:`~eso_offboard.autopilot.base.Autopilot.landed`; module docstring). ``system_status``
    0 is "not sent" (a DataFlash log before its first landed event): not carried."""
    module = lookup(mode.autopilot)
    if module is None or vehicle not in module.heartbeat_landed_vehicles or mode.system_status == 0:
        return False, None
    return True, module.landed(mode, None, vehicle)


@dataclass(slots=True)
class _Segment:
    start_s: float
    mode: str
    alt_start_m: float | None
    alt_end_m: float | None = None


@dataclass(slots=True)
class FlightTimeline:
    """Mode segments, arming and landed state over the log's elapsed time (seconds), for a log
    of ``vehicle`` (the replay's vehicle name) in ``fmt`` (its format)."""

    vehicle: str = ""
    fmt: str = ""
    segments: list[_Segment] = field(default_factory=list)
    changes: int = 0  # mode changes after the first mode (all, also those not listed)
    events: list[tuple[float, str]] = field(default_factory=list)  # (elapsed_s, what), the first MAX_LISTED
    sources: set[str] = field(default_factory=set)  # what reported the landed state
    armed_s: float = 0.0
    on_ground_s: float = 0.0
    airborne_s: float = 0.0
    unknown_s: float = 0.0  # armed, landed state not known
    _since_s: float | None = None
    _armed: bool = False
    _landed: bool | None = None  # now (None: not known)
    _known: bool | None = None  # the last one known
    _said_unknown: bool = False  # a report said "not known" before anything was known
    _first_s: float = 0.0  # armed time before any report
    _alt_m: float | None = None

    def position(self, alt_m: float) -> None:
        """The latest accepted position's height above the origin (m, up)."""
        self._alt_m = alt_m
        if self.segments:
            seg = self.segments[-1]
            seg.alt_end_m = alt_m
            if seg.alt_start_m is None:  # the mode came before any position
                seg.alt_start_m = alt_m

    def mode(self, elapsed_s: float, mode: ModeSample, label: str) -> None:
        """A mode sample at ``elapsed_s`` (``label`` as the replay names the mode)."""
        self._count(elapsed_s)
        name = label.removesuffix(" (disarmed)")
        if not self.segments or self.segments[-1].mode != name:
            if self.segments:
                self.changes += 1
            if len(self.segments) < MAX_LISTED:
                self.segments.append(_Segment(elapsed_s, name, self._alt_m, self._alt_m))
        if mode.armed != self._armed:
            self._event(elapsed_s, "armed" if mode.armed else "disarmed")
            self._armed = mode.armed
        carried, now = heartbeat_landed(mode, self.vehicle)
        if carried:
            self._report(elapsed_s, now, HEARTBEAT_SOURCE.get(self.fmt, "HEARTBEAT system_status"))

    def landed(self, elapsed_s: float, now: bool) -> None:
        """The autopilot's landed flag apart from the HEARTBEAT (a ``LandedSample``)."""
        self._count(elapsed_s)
        self._report(elapsed_s, now, FLAG_SOURCE.get(self.fmt, "landed flag"))

    def _report(self, elapsed_s: float, now: bool | None, source: str) -> None:
        if now is None:
            self._landed = None
            self._said_unknown = self._said_unknown or self._known is None
            return
        self.sources.add(source)
        what: str | None = None
        if self._known is None:
            if not self._said_unknown:  # the first report: until then the other state (module docstring)
                first, self._first_s = self._first_s, 0.0
                if now:
                    self.airborne_s += first
                else:
                    self.on_ground_s += first
                if first > 0.0:
                    what = "touched down" if now else "took off"
        elif now != self._known and self._landed is None:  # changed while not known
            what = "on the ground" if now else "in the air"
        elif now != self._known:
            what = "touched down" if now else "took off"
        if what is not None and self._armed:  # a disarmed vehicle's report is not a flight event
            self._event(elapsed_s, what)
        self._known = self._landed = now

    def _event(self, elapsed_s: float, what: str) -> None:
        if len(self.events) < MAX_LISTED:
            self.events.append((elapsed_s, what))

    def _count(self, elapsed_s: float) -> None:
        """The time since the last sample, in the state it left."""
        if self._since_s is not None and self._armed:
            dt = max(0.0, elapsed_s - self._since_s)
            self.armed_s += dt
            if self._landed is None:
                if self._known is None and not self._said_unknown:  # nothing said yet
                    self._first_s += dt
                else:
                    self.unknown_s += dt
            elif self._landed:
                self.on_ground_s += dt
            else:
                self.airborne_s += dt
        self._since_s = elapsed_s

    def summary(self, end_s: float) -> dict[str, Any]:
        """The ``flight`` entry, counted up to ``end_s``."""
        self._count(end_s)
        reported = self._known is not None
        segs = []
        for k, s in enumerate(self.segments):
            stop = self.segments[k + 1].start_s if k + 1 < len(self.segments) else end_s
            segs.append(
                {
                    "mode": s.mode,
                    "from_s": round(s.start_s, 3),
                    "to_s": round(stop, 3),
                    "alt_start_m": _round(s.alt_start_m),
                    "alt_end_m": _round(s.alt_end_m),
                }
            )
        out = {
            "modes": segs,
            "mode_changes": self.changes,
            "events": [{"at_s": round(t, 3), "event": e} for t, e in self.events],
            "armed_s": round(self.armed_s, 3),
            "armed_on_ground_s": round(self.on_ground_s, 3) if reported else None,
            "armed_airborne_s": round(self.airborne_s, 3) if reported else None,
            "armed_unknown_s": round(self.unknown_s + self._first_s, 3),
            "landed_source": ", ".join(sorted(self.sources)) or None,
        }
        out["text"] = _text(out)
        return out


def _round(v: float | None) -> float | None:
    return None if v is None or not math.isfinite(v) else round(v, 2) + 0.0  # no "-0.0"


def _m(v: float) -> str:
    return f"{v:.1f}".replace("-0.0", "0.0")


def _text(f: dict[str, Any]) -> str:
    """One line: each mode with its span (and the height it went from and to where that moved
    more than half a metre), the events, the armed split."""
    parts = []
    for s in f["modes"]:
        seg = f"{s['mode']} {s['from_s']:.1f}-{s['to_s']:.1f} s"
        a, b = s["alt_start_m"], s["alt_end_m"]
        if a is not None and b is not None and abs(b - a) > 0.5:
            seg += f" ({_m(a)} -> {_m(b)} m)"
        parts.append(seg)
    text = ", ".join(parts) or "no mode in the log"
    if f["events"]:
        text += "; " + ", ".join(f"{e['event']} at {e['at_s']:.1f} s" for e in f["events"])
    if f["armed_on_ground_s"] is not None:
        text += (
            f"; armed {f['armed_s']:.1f} s: {f['armed_on_ground_s']:.1f} on the ground, "
            f"{f['armed_airborne_s']:.1f} in the air"
        )
        if f["armed_unknown_s"] > 0.0:
            text += f", {f['armed_unknown_s']:.1f} not reported"
    elif f["armed_s"] > 0.0:
        text += f"; armed {f['armed_s']:.1f} s (the log does not say when it was on the ground)"
    else:
        text += "; never armed"
    return text
