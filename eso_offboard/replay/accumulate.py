"""Stand-in for the core loop's input accumulator until ``eso_offboard.core.loop`` lands."""

from __future__ import annotations

from eso_offboard.core.vec3 import Vec3


class InputAccumulator:
    """A piecewise-constant acceleration input and its mean over an interval (eq. 8 takes one
    ``tau/M`` per update)."""

    __slots__ = ("value", "_t_s", "_ix", "_iy", "_iz", "_span_s")

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.value: Vec3 = (0.0, 0.0, 0.0)
        self._t_s: float | None = None
        self._ix = self._iy = self._iz = 0.0
        self._span_s = 0.0

    def _advance(self, t_s: float) -> None:
        last = self._t_s
        if last is not None and t_s > last:
            h = t_s - last
            v = self.value
            self._ix += v[0] * h
            self._iy += v[1] * h
            self._iz += v[2] * h
            self._span_s += h
        if last is None or t_s > last:
            self._t_s = t_s

    def set(self, t_s: float, accel_ned_m_s2: Vec3) -> None:
        self._advance(t_s)
        self.value = accel_ned_m_s2

    def take_mean(self, t_s: float) -> Vec3:
        self._advance(t_s)
        span = self._span_s
        mean = self.value if span <= 0.0 else (self._ix / span, self._iy / span, self._iz / span)
        self._ix = self._iy = self._iz = 0.0
        self._span_s = 0.0
        return mean
