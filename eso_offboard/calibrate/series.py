"""A flight as arrays on one clock, the input of every estimator (pure).

Times are seconds on one clock per log: the companion's (a ``.tlog``'s record stamps, the
vehicle's samples moved onto it by TIMESYNC) or the vehicle's own (``.bin``, ``.ulg``, a
``.tlog`` without TIMESYNC). A position's time is when it was measured.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

STALE_S = 0.5  # a setpoint stream paused this long no longer drives the vehicle


@dataclass
class FlightSeries:
    """One log's samples: ``pos_t`` (n), ``pos`` and ``vel`` (n x 3, NED); ``att_t``, ``att_q``
    (m x 4, NED -> FRD); ``cmd_t``, ``cmd_thrust`` (normalised) and ``cmd_q`` (k x 4, NaN where
    the command has no attitude); ``armed_t`` / ``armed`` (the mode changes); ``latency_s``
    (the age of each position at its arrival, empty where the log cannot tell);
    ``arrival_only`` the ages above the least-delayed sample where the log has no clock
    exchange (empty otherwise); ``engaged_t`` / ``engaged`` whether the vehicle was in the mode
    that flies the companion's setpoints (OFFBOARD, GUIDED) at each mode change, and
    ``cmd_engaged_only`` that the commands are such setpoints (``SET_ATTITUDE_TARGET`` sent to
    the vehicle: before the switch, a prestream the autopilot does not fly), not the
    autopilot's own output."""

    name: str
    fmt: str
    pos_t: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    att_t: np.ndarray
    att_q: np.ndarray
    cmd_t: np.ndarray
    cmd_thrust: np.ndarray
    cmd_q: np.ndarray
    armed_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    armed: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    engaged_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    engaged: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    cmd_engaged_only: bool = False
    latency_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    arrival_excess_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    volt_t: np.ndarray = field(default_factory=lambda: np.zeros(0))  # battery voltage (V) and its times
    volt: np.ndarray = field(default_factory=lambda: np.zeros(0))
    thrust_source: str = ""
    thrust_meaning: str = ""  # "normalized" or "normalized_angle_boost" (the replay's LogInfo)
    mass_kg: float | None = None
    mass_source: str = ""
    gravity_m_s2: float = 9.80665
    notes: list[str] = field(default_factory=list)

    def armed_at(self, t: np.ndarray) -> np.ndarray:
        """Whether the vehicle was armed at each time (True where the log has no mode)."""
        return _state_at(self.armed_t, self.armed, t)

    def commanded_at(self, t: np.ndarray) -> np.ndarray:
        """Whether the logged command drove the vehicle at each time: armed, and where the
        commands are the companion's setpoints, engaged (True where the log has no mode) with a
        setpoint younger than ``STALE_S`` (a paused stream: the vehicle flies something else,
        a position target, or its own timeout)."""
        out = self.armed_at(t)
        if self.cmd_engaged_only:
            out &= _state_at(self.engaged_t, self.engaged, t)
            k = np.searchsorted(self.cmd_t, t, side="right") - 1
            fresh = k >= 0
            fresh[fresh] = t[fresh] - self.cmd_t[k[fresh]] <= STALE_S
            out &= fresh
        return out


def _state_at(times: np.ndarray, states: np.ndarray, t: np.ndarray) -> np.ndarray:
    """A state logged at its changes, at each ``t``: False before the first, True everywhere
    where nothing was logged."""
    if times.size == 0:
        return np.ones(t.shape, dtype=bool)
    k = np.searchsorted(times, t, side="right") - 1
    out = np.zeros(t.shape, dtype=bool)
    ok = k >= 0
    out[ok] = states[k[ok]]
    return out
