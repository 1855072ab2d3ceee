"""What every estimator shares (pure): the :class:`Estimate` (a value with its uncertainty and
evidence, or a refusal with its reason), the attitude's body z axis, the zero-order hold of a
logged stream onto other times, and the airborne span and the common grid of the lag fits."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from eso_offboard.calibrate.series import FlightSeries

GRID_HZ = 200.0  # the common grid of the lag fits


@dataclass(frozen=True)
class Estimate:
    """One estimate: ``value`` +- ``uncertainty`` in ``unit`` from ``evidence``; ``refused``
    (the reason) when the flight cannot support it (``value`` is then NaN)."""

    name: str
    value: float
    uncertainty: float
    unit: str
    evidence: str
    refused: str = ""

    @property
    def ok(self) -> bool:
        return not self.refused

    @staticmethod
    def refuse(name: str, unit: str, reason: str) -> Estimate:
        return Estimate(name, math.nan, math.nan, unit, "", reason)


def body_z_ned(q: np.ndarray) -> np.ndarray:
    """Body z (down) in NED for each quaternion (n x 4, w x y z, the rotation body -> NED as
    :func:`eso_offboard.core.setpoint.body_z_ned` takes it)."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack([2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y)], axis=1)


def _hold(t_src: np.ndarray, values: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The latest value at or before each ``t`` (zero-order hold) and whether there is one."""
    k = np.searchsorted(t_src, t, side="right") - 1
    ok = k >= 0
    return values[np.clip(k, 0, None)], ok


def _interp(t_src: np.ndarray, values: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``values`` (n x k) linearly interpolated at each ``t`` (held beyond the ends) and whether
    ``t`` is at or after the first sample. For a measured response, not a command: a hold of a
    50 Hz attitude delays it by half its period on average."""
    out = np.column_stack([np.interp(t, t_src, values[:, j]) for j in range(values.shape[1])])
    return out, t >= t_src[0]


def _grid(t0: float, t1: float) -> np.ndarray:
    return np.arange(t0, t1, 1.0 / GRID_HZ)


def _airborne_span(s: FlightSeries) -> tuple[float, float] | None:
    """The first and last time the vehicle is armed and above its lowest point by 0.5 m."""
    if s.pos_t.size == 0:
        return None
    height = -s.pos[:, 2]
    up = (height > np.min(height) + 0.5) & s.armed_at(s.pos_t)
    if not up.any():
        return None
    idx = np.flatnonzero(up)
    return float(s.pos_t[idx[0]]) + 1.0, float(s.pos_t[idx[-1]]) - 1.0
