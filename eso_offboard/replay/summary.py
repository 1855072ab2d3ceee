"""The per-log summary: what was used, rejected, restarted, assumed and estimated.

:class:`Tally` is fed as the replay runs (a few counters and the packed statistics, whatever the
log's length); :func:`build_summary` turns it into the ``summary.json`` entry, keys in a fixed
order.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Any

from eso_offboard.autopilot import lookup
from eso_offboard.replay.clock import BootClock
from eso_offboard.replay.readers.base import LogInfo
from eso_offboard.replay.stats import DisturbanceStats
from eso_offboard.replay.timeline import FlightTimeline

MAX_LISTED_GAPS = 20


@dataclass(slots=True)
class Tally:
    used: int = 0
    first_time_s: float | None = None
    last_time_s: float | None = None
    first_elapsed_s: float = 0.0
    last_elapsed_s: float = 0.0
    last_ms: int | None = None
    periods_ms: Counter[int] = field(default_factory=Counter)
    restarts: list[tuple[float, str]] = field(default_factory=list)  # elapsed_s, reason
    gaps: list[tuple[float, float]] = field(default_factory=list)  # the first MAX_LISTED_GAPS
    gap_count: int = 0
    gap_max_s: float = 0.0
    time_jumps: Counter[str] = field(default_factory=Counter)
    stats: DisturbanceStats = field(default_factory=DisturbanceStats)
    flight: FlightTimeline = field(default_factory=FlightTimeline)

    def row(self, t_ms: int, elapsed_s: float) -> None:
        if self.used == 0:
            self.first_time_s, self.first_elapsed_s = t_ms * 1e-3, elapsed_s
        elif self.last_ms is not None and t_ms > self.last_ms:
            self.periods_ms[t_ms - self.last_ms] += 1
        self.used += 1
        self.last_ms, self.last_time_s, self.last_elapsed_s = t_ms, t_ms * 1e-3, elapsed_s

    def gap(self, elapsed_s: float, length_s: float) -> None:
        self.gap_count += 1
        self.gap_max_s = max(self.gap_max_s, length_s)
        if len(self.gaps) < MAX_LISTED_GAPS:
            self.gaps.append((round(elapsed_s, 3), length_s))

    def median_period_s(self) -> float | None:
        total = sum(self.periods_ms.values())
        if not total:
            return None
        seen = 0
        for d in sorted(self.periods_ms):
            seen += self.periods_ms[d]
            if seen > total // 2:
                return d * 1e-3
        return None  # pragma: no cover - unreachable


def position_count(info: LogInfo, names: tuple[str, ...]) -> int:
    return sum(info.message_counts.get(n, 0) for n in names)


def build_summary(
    info: LogInfo,
    tally: Tally,
    rejected_by_gate: dict[str, int],
    *,
    clock: BootClock,
    observer_errors: int,
    thrust: dict[str, Any],
    mass: tuple[float, str],
    warmup_s: float,
    position_messages: tuple[str, ...],
    end_s: float,
) -> dict[str, Any]:
    used = tally.used
    rejected = dict(rejected_by_gate)
    rejected.update({f"reader_{k}": n for k, n in sorted(info.rejected.items())})
    if tally.time_jumps["PositionSample"]:
        rejected["damaged_time"] = tally.time_jumps["PositionSample"]
    status, message = "ok", ""
    if used < 2:
        status = "no_position"
        message = (
            f"{info.path}: no usable position samples ({used} accepted; position messages in the log: "
            f"{position_count(info, position_messages)}); nothing to replay"
        )
    notes = list(info.notes)
    module = lookup(info.autopilot)
    if module is not None and not module.is_multirotor(info.vehicle_name):
        notes.append(
            f"the vehicle ({module.display_name} {info.vehicle_name}) is not a multirotor: the multirotor "
            "model (thrust along body -z against gravity) does not describe it, so sigma^ is only the "
            "residual acceleration"
        )
    if thrust["no_thrust_in_log"]:
        notes.append(
            f"no thrust in this log: the applied force is assumed ({thrust['assumption_when_missing']}; "
            "see thrust.input_time_s)"
        )
    return {
        "file": info.path,
        "format": info.format,
        "status": status,
        "message": message,
        "size_bytes": info.size_bytes,
        "messages": info.messages,
        "source": None if info.source is None else f"{info.source[0]}:{info.source[1]}",
        "source_reason": info.source_reason,
        "sources": info.sources,
        "autopilot": info.autopilot,
        "vehicle": info.vehicle_name,
        "integrity": {
            "issue_counts": dict(sorted(info.issue_counts.items())),
            "issues": [
                {"kind": x.kind, "offset": x.offset, "length": x.length, "detail": x.detail}
                for x in info.issues
            ],
        },
        "notes": notes,
        "thrust": thrust,
        "mass": {"kg": mass[0], "source": mass[1]},
        "position_samples": {
            "used": used,
            "rejected": rejected,
            "first_time_s": tally.first_time_s if used else None,
            "last_time_s": tally.last_time_s if used else None,
            "span_s": round(tally.last_elapsed_s - tally.first_elapsed_s, 6) if used else 0.0,
            "median_period_s": tally.median_period_s(),
        },
        "resets": {v: sum(1 for _, why in tally.restarts if why == v) for v in ("first", "gap", "reboot")}
        | {"observer_error": observer_errors},
        "damaged_time_dropped": dict(sorted(tally.time_jumps.items())),
        "reboots": [{"at_elapsed_s": round(e, 3), "time_boot_ms": [a, b]} for e, a, b in clock.reboots],
        "gaps": {
            "count": tally.gap_count,
            "max_s": tally.gap_max_s,
            "first": [{"at_elapsed_s": a, "length_s": g} for a, g in tally.gaps],
        },
        "disturbance": tally.stats.summary(mass[0], warmup_s),
        "flight": tally.flight.summary(end_s),
    }
