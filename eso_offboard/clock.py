"""The one clock: the event loop everything runs on.

The runner, its link, the supervisor, the live reference and the records take every time from
the running event loop (``loop.time()``, and ``asyncio.sleep`` / ``wait_for`` / ``call_at``,
which read it); nothing in flight code reads another clock or asks which loop it is on. (Two
things are not flight time and keep the wall clock: the records flush about once a wall second,
since what a ``kill -9`` loses is wall time, and MAVLink signing timestamps count real time, as
the protocol defines them.) Which loop runs decides what time is:

- :func:`run_realtime` (``eso-offboard run``, ``proxy``, the wall-clock benchmarks): the
  monotonic clock, with a selector that sleeps to the microsecond. epoll's and poll's timeouts
  are whole milliseconds, which would put the 250 Hz timer up to 1 ms late; ``select`` takes
  microseconds (it handles descriptors below 1024, plenty for one flight). Under a loop of the
  user's own (``asyncio.run``) the runner works the same, with the timer's deadlines rounded up
  to the millisecond.
- :func:`run_simulated` (tests, benchmarks, ``eso-offboard demo``): simulated time in lockstep.
  The loop's clock stands still while a callback is runnable or a socket has bytes to read, and
  jumps to the next scheduled callback when nothing is. It counts whole microseconds, so a time
  is the same number whatever else ran before it (no rounding error accumulates, and callbacks a
  microsecond apart never merge). The mock vehicle attached to the same
  loop (``MockVehicle.start(loop)``) steps its physics and its streams on that clock, so a flight
  runs as fast as the processor allows and comes out the same on an idle and on a busy machine,
  byte for byte. The MAVLink path is the real one: frames are encoded, sent over sockets on
  127.0.0.1, parsed, pinned, gated and signed as in flight.

Lockstep relies on loopback delivering a datagram (or TCP segment) to the receiving socket
within the ``send`` call (Linux does: ``loopback_xmit`` hands it to the backlog, which the
softirq on ``local_bh_enable`` of the same send path drains), so "no socket readable" means
"nothing in flight". Time stops only for what runs on the loop: a thread the loop waits for (an
executor job, MAVSDK's C++ core) sees simulated time run on meanwhile, so clients that cannot be
stepped fly on the wall clock.
"""

from __future__ import annotations

import asyncio
import math
import selectors
from collections.abc import Coroutine
from typing import Any, TypeVar

T = TypeVar("T")

# Where a simulated clock starts: like the monotonic clock of a board booted a while ago, never
# zero (nothing may read 0.0 as "unset").
SIM_START_S = 1000.0
# A deadline this close above a whole microsecond is at it (floating point of "now + 0.02").
_US_TOLERANCE = 1e-3


class _Lockstep:
    """The simulated clock: whole microseconds, and the same in seconds."""

    __slots__ = ("now_s", "now_us")

    def __init__(self, start_s: float) -> None:
        self.now_us = round(start_s * 1e6)
        self.now_s = self.now_us / 1e6

    def advance(self, timeout_s: float) -> None:
        """To the first whole microsecond at or after ``now + timeout_s`` (at least one)."""
        self.now_us += max(1, math.ceil(timeout_s * 1e6 - _US_TOLERANCE))
        self.now_s = self.now_us / 1e6


class _LockstepSelector(selectors.DefaultSelector):  # type: ignore[misc,valid-type]
    """Polls the sockets without waiting; when none is ready, advances the clock by the timeout
    the loop asked for (the time to its next scheduled callback) instead of sleeping."""

    def __init__(self, clock: _Lockstep) -> None:
        super().__init__()
        self._clock = clock

    def select(self, timeout: float | None = None) -> list[tuple[selectors.SelectorKey, int]]:
        ready = super().select(0)
        if ready or timeout == 0:
            return ready
        if timeout is None:  # nothing scheduled: only another thread can wake the loop
            return super().select(None)
        self._clock.advance(timeout)
        return []


class SimulatedEventLoop(asyncio.SelectorEventLoop):
    """An asyncio loop on simulated time (see the module docstring)."""

    def __init__(self, start_s: float = SIM_START_S) -> None:
        self._lockstep = _Lockstep(start_s)
        super().__init__(_LockstepSelector(self._lockstep))

    def time(self) -> float:
        return self._lockstep.now_s


class RealtimeEventLoop(asyncio.SelectorEventLoop):
    """An asyncio loop on the monotonic clock whose sleeps end to the microsecond."""

    def __init__(self) -> None:
        super().__init__(selectors.SelectSelector())


def run_simulated(coro: Coroutine[Any, Any, T]) -> T:
    """Run ``coro`` to completion on a new :class:`SimulatedEventLoop`."""
    with asyncio.Runner(loop_factory=SimulatedEventLoop) as runner:
        return runner.run(coro)


def run_realtime(coro: Coroutine[Any, Any, T]) -> T:
    """Run ``coro`` to completion on a new :class:`RealtimeEventLoop` (signals as ``asyncio.run``)."""
    with asyncio.Runner(loop_factory=RealtimeEventLoop) as runner:
        return runner.run(coro)


def run(coro: Coroutine[Any, Any, T], *, simulated: bool) -> T:
    """:func:`run_simulated` or :func:`run_realtime`."""
    return run_simulated(coro) if simulated else run_realtime(coro)


def now_s() -> float:
    """The running loop's clock: what every timestamp of a live flight is taken from."""
    return asyncio.get_running_loop().time()
