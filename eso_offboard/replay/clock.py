"""The vehicle's clock in a log: reboots, and damaged time stamps found by looking one sample ahead."""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Iterator
from typing import Any


class BootClock:
    """The vehicle clock across reboots: ``time_boot_ms`` going back by more than ``back_ms``
    (from the latest time of the current boot) is a reboot; ``elapsed_s`` continues across it
    (the time the vehicle was down is unknown and counted as zero). A time more than
    ``max_jump_ms`` ahead is a damaged stamp (DataFlash has no CRC), not a gap."""

    def __init__(self, back_ms: int, max_jump_ms: int) -> None:
        self.back_ms = back_ms
        self.max_jump_ms = max_jump_ms
        self.max_ms: int | None = None
        self.offset_s = 0.0
        self.boot = 0
        self.reboots: list[tuple[float, int, int]] = []  # (elapsed_s, last ms before, first ms after)

    def see(self, t_ms: int) -> str:
        """Account for a sample at ``t_ms``: ``"reboot"`` if it starts a new boot, ``"jump"`` if
        it lies implausibly far ahead (a damaged time stamp: the sample is to be dropped), else
        ``""``."""
        if self.max_ms is None:
            self.max_ms, self.offset_s = t_ms, -t_ms * 1e-3
            return ""
        if t_ms > self.max_ms + self.max_jump_ms:
            return "jump"
        if t_ms < self.max_ms - self.back_ms:
            before_s = self.elapsed_s(self.max_ms)
            self.reboots.append((before_s, self.max_ms, t_ms))
            self.boot += 1
            self.offset_s = before_s - t_ms * 1e-3
            self.max_ms = t_ms
            return "reboot"
        if t_ms > self.max_ms:
            self.max_ms = t_ms
        return ""

    def elapsed_s(self, t_ms: int) -> float:
        return t_ms * 1e-3 + self.offset_s


def flag_time_outliers(
    samples: Iterable[Any], jump_ms: int, max_pending: int = 16_384
) -> Iterator[tuple[Any, bool]]:
    """``(sample, outlier)`` for each sample, in order: ``outlier`` when its time stamp is a
    single-sample spike in its own stream (samples of the same type): more than ``jump_ms`` away
    from both neighbours, which agree with each other (within ``jump_ms``).

    A damaged stamp (DataFlash and ULog have no CRC) looks like that; a reboot or a gap does not
    (the stream continues from the new time). Each sample waits for the next one of its type,
    at most ``max_pending`` samples (then it counts as no spike): memory is bounded.
    """
    pending: deque[list[Any]] = deque()
    streams: dict[type, tuple[int | None, list[Any]]] = {}
    for s in samples:
        kind = type(s)
        c = s.time_boot_ms
        entry = [s, None]
        prev = streams.get(kind)
        if prev is None:
            entry[1] = False  # the first of its stream has no left neighbour
            streams[kind] = (None, entry)
        else:
            a, last = prev
            b = last[0].time_boot_ms
            if last[1] is None:
                last[1] = abs(b - a) > jump_ms and abs(c - b) > jump_ms and abs(c - a) <= jump_ms  # type: ignore[operator]
            streams[kind] = (b, entry)
        pending.append(entry)
        while pending and (pending[0][1] is not None or len(pending) > max_pending):
            head = pending.popleft()
            yield head[0], bool(head[1])
    for head in pending:
        yield head[0], bool(head[1])


def time_outliers(samples: list[Any], jump_ms: int) -> set[int]:
    """Indices of the samples :func:`flag_time_outliers` flags."""
    return {i for i, (_, bad) in enumerate(flag_time_outliers(samples, jump_ms)) if bad}
