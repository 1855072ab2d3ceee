"""Flight records that never end a flight: a file written best-effort and flushed about once a
second.

A full disk, a removed USB stick or any other write error disables the record with one warning
naming the file; the flight goes on. Flushing about once a second (on the monotonic clock) bounds
what a ``kill -9`` loses to about a second.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from pathlib import Path

log = logging.getLogger(__name__)


class RecordFile:
    """An append-only binary file (``write(bytes)``), best-effort (see the module docstring)."""

    def __init__(
        self, path: Path, flush_s: float = 1.0, clock: Callable[[], float] = time.monotonic
    ) -> None:
        self.path = path
        self.flush_s = flush_s
        self.clock = clock
        self.error = ""  # why recording stopped ("" while it works)
        self.dropped = 0  # writes lost after the error
        self._next_flush_s = clock() + flush_s
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._f = open(path, "wb")  # noqa: SIM115 - closed by close()
        except OSError as exc:
            self._fail(exc)

    def _fail(self, exc: OSError) -> None:
        self.error = f"{self.path}: {exc.strerror or exc}"
        log.warning("recording stopped (the flight goes on): %s", self.error)
        self._f = None

    def write(self, data: bytes) -> None:
        f = self._f
        if f is None:
            self.dropped += 1
            return
        try:
            f.write(data)
            now = self.clock()
            if now >= self._next_flush_s:
                self._next_flush_s = now + self.flush_s
                f.flush()
        except OSError as exc:
            self.dropped += 1
            self._fail(exc)
            try:
                f.close()
            except OSError:
                pass

    def close(self) -> None:
        f, self._f = self._f, None
        if f is not None:
            try:
                f.close()
            except OSError as exc:
                self._fail(exc)
