"""The observer's input from a log: the applied acceleration ``tau/M`` (NED, gravity excluded).

The log's thrust along the *measured* attitude
(:func:`~eso_offboard.core.setpoint.force_from_attitude_thrust` with the log's hover thrust),
held from each attitude/thrust sample to the next; where the log has no fresh thrust, the
configured assumption. Each change is handed to the core loop's input accumulator (eq. 8 takes
one ``tau/M`` per update: the mean over the interval), and the time spent on each source is
accounted for.
"""

from __future__ import annotations

from collections import Counter

from eso_offboard.core.setpoint import ThrustModel, body_z_ned, force_from_attitude_thrust
from eso_offboard.core.vec3 import Quat, Vec3
from eso_offboard.samples import AttitudeSample, ThrustSample

_MIN_COS_TILT = 0.5  # level_along_attitude: tilt capped at 60 deg
_LEVEL: Quat = (1.0, 0.0, 0.0, 0.0)


class LoggedInput:
    """The latest attitude and thrust samples and the input they give (see the module docstring)."""

    def __init__(
        self, model: ThrustModel, assumption: str, attitude_timeout_s: float, thrust_timeout_s: float
    ) -> None:
        self.model = model
        self.mass_kg = model.mass_kg
        self.g = model.gravity_m_s2
        self.assumption = assumption
        self.att_timeout_ms = attitude_timeout_s * 1000.0
        self.thr_timeout_ms = thrust_timeout_s * 1000.0
        self.att: AttitudeSample | None = None
        self.thr: ThrustSample | None = None
        self.time_s: Counter[str] = Counter()  # seconds of observer input by source
        self._label = ""
        self._label_t_s: float | None = None

    def forget_after(self, t_ms: int) -> None:
        """After a reboot: drop samples stamped later than the new boot's time."""
        if self.att is not None and self.att.time_boot_ms > t_ms:
            self.att = None
        if self.thr is not None and self.thr.time_boot_ms > t_ms:
            self.thr = None

    def current(self, t_ms: int) -> tuple[Vec3, str]:
        """The input at ``t_ms`` from the latest fresh samples, and where it comes from."""
        att, thr = self.att, self.thr
        q = att.q_wxyz if att is not None and t_ms - att.time_boot_ms <= self.att_timeout_ms else None
        if thr is not None and t_ms - thr.time_boot_ms <= self.thr_timeout_ms:
            f = force_from_attitude_thrust(q if q is not None else _LEVEL, thr.thrust, self.model)
            m = self.mass_kg
            label = "thrust" if q is not None else "thrust, no attitude (level)"
            return (f[0] / m, f[1] / m, f[2] / m), label
        g = self.g
        if q is None:
            return (0.0, 0.0, -g), "assumed minus_z (no attitude)"
        if self.assumption == "minus_z":
            return (0.0, 0.0, -g), "assumed minus_z"
        bz = body_z_ned(q)  # thrust acts along -bz
        mag = g
        if self.assumption == "level_along_attitude":
            mag = g / max(bz[2], _MIN_COS_TILT)
        return (-mag * bz[0], -mag * bz[1], -mag * bz[2]), f"assumed {self.assumption}"

    def update(self, t_ms: int, t_s: float) -> tuple[Vec3, str]:
        """The input from ``t_s`` on (after a new attitude or thrust sample, or at a position
        sample); accounts the time since the last call to the previous source."""
        accel, label = self.current(t_ms)
        self.account(t_s)
        self._label = label
        return accel, label

    def account(self, t_s: float) -> None:
        last = self._label_t_s
        if last is not None and t_s > last:
            self.time_s[self._label] += t_s - last
        if last is None or t_s > last:
            self._label_t_s = t_s

    def restart(self, t_s: float) -> None:
        """The observer restarts at ``t_s``: the time before it fed nothing."""
        self._label_t_s = t_s
