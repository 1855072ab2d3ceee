"""A live one-line status on a terminal (rewritten in place with a carriage return)."""

from __future__ import annotations

import math
import sys
from typing import TextIO


class StatusLine:
    def __init__(self, stream: TextIO | None = None, enabled: bool | None = None) -> None:
        self.stream = stream or sys.stderr
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self._width = 0

    def show(self, text: str) -> None:
        if not self.enabled:
            return
        pad = max(0, self._width - len(text))
        self._width = len(text)
        self.stream.write("\r" + text + " " * pad)
        self.stream.flush()

    def end(self) -> None:
        if self.enabled and self._width:
            self.stream.write("\n")
            self.stream.flush()


def format_status(
    state: str, mode: str, t_s: float, err_m: float, sigma: tuple[float, ...], sent: int, rejected: int
) -> str:
    err = f"{err_m * 100:6.1f} cm" if math.isfinite(err_m) else "   --   "
    sx, sy, sz = sigma
    return (
        f"[{state:>13}] mode {mode:<12} t {t_s:6.1f} s  err {err}  "
        f"sigma ({sx:+5.2f} {sy:+5.2f} {sz:+5.2f}) m/s2  sent {sent}  rejected {rejected}"
    )
