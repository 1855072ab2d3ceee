"""The vehicle's boot clock on ours, measured with MAVLink TIMESYNC round trips. Pure.

A request carries our time ``ts1`` (ns); the autopilot answers with ``ts1`` unchanged and its
own time ``tc1`` (ns since boot, the clock its ``time_boot_ms`` counts: PX4
``src/modules/mavlink/mavlink_timesync.cpp``, ``tc1 = hrt_absolute_time() * 1000``; ArduPilot
``libraries/GCS_MAVLink/GCS_Common.cpp``, ``timesync_receive_timestamp_ns()``, the receive time
in ``micros64()``). With the reply back at ``t3`` and a symmetric path, the vehicle read its clock
at ``(ts1 + t3) / 2`` on ours, so ``offset = (ts1 + t3) / 2 - tc1`` maps vehicle time to ours
with an error of at most half the round trip's asymmetry. Queueing only lengthens a round trip,
so the estimate is the offset of the shortest round trip among the latest ``window`` (a slowly
drifting clock is followed as old exchanges leave the window; a jump, a reboot, drops the
exchanges it contradicts at once).

The link is an attack surface: a reply counts only if its ``ts1`` is one we sent and have not
seen answered, within ``max_rtt_s``; anything else (a replay, a forged or another system's
exchange, a reply that took too long to say anything about the clock) is rejected and counted.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field

MAX_OUTSTANDING = 16
JUMP_SLACK_S = 0.002  # clock reading granularity on both sides
TS1_ROUNDING_S = 1e-9  # ts1 is our clock rounded to the nanosecond: a round trip may read that short


@dataclass(slots=True)
class ClockSync:
    """``offset_s``: our clock minus the vehicle's boot clock (None until ``min_replies``)."""

    window: int = 16
    max_rtt_s: float = 0.25
    min_replies: int = 3
    replies: int = 0
    rejected: int = 0
    best: tuple[float, float] | None = None  # (rtt, offset) of the shortest kept, from min_replies on
    _exchanges: list[tuple[float, float]] = field(default_factory=list)  # (rtt, offset), oldest first
    _sent: OrderedDict[int, None] = field(default_factory=OrderedDict)

    def request(self, now_s: float) -> int:
        """The ``ts1`` (ns) to send at ``now_s``; it is remembered until answered."""
        ts1 = int(round(now_s * 1e9))
        while ts1 in self._sent:  # two requests within a nanosecond: keep them distinct
            ts1 += 1
        self._sent[ts1] = None
        while len(self._sent) > MAX_OUTSTANDING:
            self._sent.popitem(last=False)
        return ts1

    def on_reply(self, tc1_ns: int, ts1_ns: int, now_s: float) -> bool:
        """Take a reply that arrived at ``now_s``; False if it was rejected (module docstring)."""
        if ts1_ns not in self._sent:
            self.rejected += 1
            return False
        del self._sent[ts1_ns]
        sent_s = ts1_ns * 1e-9
        rtt = now_s - sent_s
        if not (-TS1_ROUNDING_S <= rtt <= self.max_rtt_s) or tc1_ns <= 0:
            self.rejected += 1
            return False
        rtt = max(rtt, 0.0)  # an answer within the same nanosecond (simulated time, lockstep)
        self.replies += 1
        offset = 0.5 * (sent_s + now_s) - tc1_ns * 1e-9
        # Each exchange bounds the offset to within half its round trip; an older one whose
        # bound excludes the new exchange's saw another clock (the vehicle rebooted).
        kept = [(r, o) for r, o in self._exchanges if abs(o - offset) <= 0.5 * (r + rtt) + JUMP_SLACK_S]
        kept = kept[len(kept) - self.window + 1 :] if len(kept) >= self.window else kept
        kept.append((rtt, offset))
        self._exchanges = kept
        self.best = min(kept) if len(kept) >= min(self.min_replies, self.window) else None
        return True

    @property
    def offset_s(self) -> float | None:
        best = self.best
        return None if best is None else best[1]
