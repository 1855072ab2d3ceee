"""What every log reader returns: the samples in log order plus what it learned about the log.

A reader yields the same sample types the live link yields (:mod:`eso_offboard.samples`), keyed
by the vehicle's own ``time_boot_ms``, so the replay runs the observer on exactly what the live
loop would have seen. It never throws away a complete message silently: everything it could not
use is counted in :class:`LogInfo` with its byte offset where the format has one.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field

from eso_offboard.autopilot.ardupilot import MAV_AUTOPILOT_ARDUPILOTMEGA
from eso_offboard.autopilot.px4 import MAV_AUTOPILOT_PX4
from eso_offboard.samples import AttitudeSample, ModeSample, PositionSample, ThrustSample


@dataclass(frozen=True, slots=True)
class LandedSample:
    """The autopilot's own landed flag where a log has it apart from the HEARTBEAT
    (``EXTENDED_SYS_STATE.landed_state``, PX4's ``vehicle_land_detected``): on the ground or not,
    for the summary's flight timeline (:mod:`eso_offboard.replay.timeline`)."""

    time_boot_ms: int
    landed: bool


Sample = PositionSample | AttitudeSample | ThrustSample | ModeSample | LandedSample

# HEARTBEAT autopilot values (MAV_AUTOPILOT), from the autopilot modules
AUTOPILOT_ARDUPILOT = MAV_AUTOPILOT_ARDUPILOTMEGA
AUTOPILOT_PX4 = MAV_AUTOPILOT_PX4


@dataclass(frozen=True, slots=True)
class IntegrityIssue:
    """A damaged part of a log: ``kind`` is ``bad_crc``, ``garbage``, ``truncated``,
    ``unknown_msgid`` or ``bad_frame``; ``offset`` and ``length`` are in bytes from the start of
    the file (``-1`` where the format has no byte offsets)."""

    kind: str
    offset: int
    length: int
    detail: str


class LogError(Exception):
    """The file cannot be read as a log at all (missing, empty, wrong format); ``damage`` is the
    part found damaged, where there is one (a file of no recognisable content)."""

    def __init__(self, message: str, damage: IntegrityIssue | None = None) -> None:
        super().__init__(message)
        self.damage = damage


@dataclass(slots=True)
class LogInfo:
    """Everything a reader learned about one log besides the samples."""

    path: str
    format: str  # "tlog", "dataflash", "ulog"
    size_bytes: int = 0
    messages: int = 0  # complete messages read (all sources)
    message_counts: Counter[str] = field(default_factory=Counter)  # by type, selected source only
    source: tuple[int, int] | None = None  # (sysid, compid) the samples come from
    source_reason: str = ""
    sources: dict[str, int] = field(default_factory=dict)  # "sys:comp" -> messages
    autopilot: int | None = None  # MAV_AUTOPILOT
    vehicle_type: int | None = None  # MAV_TYPE
    vehicle_name: str = ""  # "copter", "sub", ... (for mode names)
    params: dict[str, float] = field(default_factory=dict)  # parameters the replay uses
    thrust_source: str = ""  # where ThrustSamples come from, "" if the log has none
    # "normalized": thrust-linear 0..1 (hover at the hover thrust); "normalized_angle_boost": the
    # same, but ArduPilot divides it by cos(tilt) before use (ATC_ANGLE_BOOST on)
    thrust_meaning: str = ""
    issues: list[IntegrityIssue] = field(default_factory=list)
    issue_counts: Counter[str] = field(default_factory=Counter)
    rejected: Counter[str] = field(default_factory=Counter)  # samples the reader dropped, by reason
    notes: list[str] = field(default_factory=list)

    def add_issue(self, issue: IntegrityIssue, keep: int = 20) -> None:
        """Count every issue; keep the first ``keep`` of each kind with their offsets."""
        self.issue_counts[issue.kind] += 1
        if self.issue_counts[issue.kind] <= keep:
            self.issues.append(issue)


@dataclass(slots=True)
class LogData:
    """A reader's result: samples in log order (the order a live link would have seen them).

    ``samples`` may be a one-shot iterator that reads the file as it is consumed (the streaming
    readers): ``info`` is complete only once it is exhausted (damage found while decoding,
    counts). ``expected`` is an upper bound on the number of samples for progress, or None.
    """

    info: LogInfo
    samples: Iterable[Sample]
    expected: int | None = None
