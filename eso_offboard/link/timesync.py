"""TIMESYNC with the pinned vehicle: our requests and its replies, measured by
:class:`~eso_offboard.timesync.ClockSync` (the pure part: offsets, round trips).

Five requests 0.2 s apart measure the vehicle's clock quickly, then one a second follows it.
A TIMESYNC with ``tc1 = 0`` is the vehicle's own request, not a reply: ignored.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from typing import Any

from eso_offboard.timesync import ClockSync

FAST_REQUESTS = 5
FAST_PERIOD_S, SLOW_PERIOD_S = 0.2, 1.0


class Timesync:
    """``mav`` encodes (pymavlink), ``send`` sends; :attr:`sync` holds the measurement."""

    def __init__(self, mav: Any, send: Callable[[Any], None]) -> None:
        self._mav, self._send = mav, send
        self.sync = ClockSync()

    async def run(self, clock: Callable[[], float], pinned: Callable[[], bool]) -> None:
        """Request while ``pinned()`` (requests go to the pinned vehicle only), forever."""
        sent = 0
        while True:
            if pinned():
                self._send(self._mav.timesync_encode(0, self.sync.request(clock())))
                sent += 1
            await asyncio.sleep(FAST_PERIOD_S if sent < FAST_REQUESTS else SLOW_PERIOD_S)

    def on_timesync(self, msg: Any, t_s: float) -> None:
        """The pinned vehicle's TIMESYNC, arrived at ``t_s``."""
        if msg.tc1 != 0:
            self.sync.on_reply(msg.tc1, msg.ts1, t_s)

    @property
    def offset_s(self) -> float | None:
        """Our clock minus the vehicle's boot clock (None until measured)."""
        return self.sync.offset_s

    @property
    def offset_error_s(self) -> float | None:
        """How far :attr:`offset_s` may be off: half the round trip it was measured over."""
        best = self.sync.best
        return None if best is None else 0.5 * best[0]
