"""Reference trajectories with analytic position, velocity and acceleration (NED, SI).

Each trajectory is ``sample(t_s) -> TrajectorySample`` and ``duration_s`` (``math.inf`` where
unbounded). Every trajectory takes ``origin_ned_m`` (added to its position) and ``start_s`` (the
time its own clock starts: before ``start_s`` it holds its initial point at rest, after
``start_s + duration_s`` its final point), so the live runner can start, say, the paper's helix
(24) at the point where the vehicle hovers: ``anchored(traj, pos_ned_m, t0_s)`` returns a copy
with ``sample(t0_s).pos_ned_m == pos_ned_m``.

- :class:`Helix` (24): ``eta_d = c + (r cos(w tau), r sin(w tau), -v_climb tau)``; the paper's is
  ``r = 5``, ``w = 1``, ``v_climb = 0.5`` (NED: negative z climbs).
- :class:`Circle`: the helix without climb.
- :class:`FigureEight`: ``(a sin(w tau), b sin(2 w tau) / 2, 0)``, a Gerono lemniscate.
- :class:`Hover`: a fixed point.
- :class:`Waypoints`: straight segments with minimum-jerk (quintic) timing, at rest at every
  waypoint, optional hold time; segment durations from the speed and acceleration limits.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import NamedTuple

from eso_offboard.core.params import ParamError, bounded, check_params
from eso_offboard.core.vec3 import ZERO3, Vec3, as_vec3


class TrajectorySample(NamedTuple):
    """Desired position (m), velocity (m/s), acceleration (m/s^2) in NED and yaw (rad)."""

    pos_ned_m: Vec3
    vel_ned_m_s: Vec3
    acc_ned_m_s2: Vec3
    yaw_rad: float


@dataclasses.dataclass(frozen=True)
class Trajectory:
    """Base: subclasses implement ``_local(tau_s) -> (pos, vel, acc)`` for ``tau_s >= 0``."""

    origin_ned_m: Vec3 = ZERO3
    start_s: float = 0.0
    yaw_rad: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "origin_ned_m", as_vec3(self.origin_ned_m, "origin_ned_m"))
        if not (math.isfinite(self.start_s) and math.isfinite(self.yaw_rad)):
            raise ValueError(f"start_s and yaw_rad must be finite, got {self.start_s}, {self.yaw_rad}")

    @property
    def duration_s(self) -> float:
        """Length of the motion after ``start_s`` (``math.inf`` if unbounded)."""
        return math.inf

    def _local(self, tau_s: float) -> tuple[Vec3, Vec3, Vec3]:
        raise NotImplementedError

    def sample(self, t_s: float) -> TrajectorySample:
        tau = t_s - self.start_s
        if tau < 0.0:
            p, v, a = self._local(0.0)
            v = a = ZERO3
        elif tau >= self.duration_s:
            p, v, a = self._local(self.duration_s)
            v = a = ZERO3
        else:
            p, v, a = self._local(tau)
        o = self.origin_ned_m
        return TrajectorySample((p[0] + o[0], p[1] + o[1], p[2] + o[2]), v, a, self.yaw_rad)


def anchored(traj: Trajectory, pos_ned_m: Sequence[float], start_s: float) -> Trajectory:
    """A copy of ``traj`` starting at ``start_s`` from ``pos_ned_m`` (its origin shifted)."""
    p = as_vec3(pos_ned_m, "pos_ned_m")
    p0, _, _ = traj._local(0.0)
    origin = (p[0] - p0[0], p[1] - p0[1], p[2] - p0[2])
    return dataclasses.replace(traj, origin_ned_m=origin, start_s=float(start_s))


@dataclasses.dataclass(frozen=True)
class Hover(Trajectory):
    """Hold ``origin_ned_m``."""

    def _local(self, tau_s: float) -> tuple[Vec3, Vec3, Vec3]:
        return ZERO3, ZERO3, ZERO3

    def sample(self, t_s: float) -> TrajectorySample:
        return TrajectorySample(self.origin_ned_m, ZERO3, ZERO3, self.yaw_rad)


@dataclasses.dataclass(frozen=True)
class Helix(Trajectory):
    """The paper's reference (24): ``(r cos(w tau), r sin(w tau), -climb tau)`` plus the origin."""

    radius_m: float = 5.0
    omega_rad_s: float = 1.0
    climb_rate_m_s: float = 0.5

    def __post_init__(self) -> None:
        Trajectory.__post_init__(self)
        if not (
            self.radius_m >= 0.0 and math.isfinite(self.radius_m + self.omega_rad_s + self.climb_rate_m_s)
        ):
            raise ValueError("Helix: radius_m must be >= 0 and all parameters finite")

    def _local(self, tau_s: float) -> tuple[Vec3, Vec3, Vec3]:
        r, w = self.radius_m, self.omega_rad_s
        c, s = math.cos(w * tau_s), math.sin(w * tau_s)
        rw = r * w
        rww = rw * w
        return (
            (r * c, r * s, -self.climb_rate_m_s * tau_s),
            (-rw * s, rw * c, -self.climb_rate_m_s),
            (
                -rww * c,
                -rww * s,
                0.0,
            ),
        )


@dataclasses.dataclass(frozen=True)
class Circle(Helix):
    """A horizontal circle: a helix with zero climb rate."""

    climb_rate_m_s: float = 0.0


@dataclasses.dataclass(frozen=True)
class FigureEight(Trajectory):
    """Lemniscate of Gerono ``(a sin(w tau), (b/2) sin(2 w tau), 0)`` plus the origin."""

    size_x_m: float = 4.0
    size_y_m: float = 2.0
    omega_rad_s: float = 0.5

    def _local(self, tau_s: float) -> tuple[Vec3, Vec3, Vec3]:
        a, b, w = self.size_x_m, 0.5 * self.size_y_m, self.omega_rad_s
        s1, c1 = math.sin(w * tau_s), math.cos(w * tau_s)
        s2, c2 = math.sin(2.0 * w * tau_s), math.cos(2.0 * w * tau_s)
        return (
            (a * s1, b * s2, 0.0),
            (a * w * c1, 2.0 * b * w * c2, 0.0),
            (-a * w * w * s1, -4.0 * b * w * w * s2, 0.0),
        )


def _min_jerk(s: float) -> tuple[float, float, float]:
    """Minimum-jerk blend ``10s^3 - 15s^4 + 6s^5`` and its first two derivatives in ``s``."""
    s2 = s * s
    return (
        s2 * s * (10.0 + s * (-15.0 + 6.0 * s)),
        30.0 * s2 * (1.0 - s) ** 2,
        60.0 * s * (1.0 - s) * (1.0 - 2.0 * s),
    )


@dataclasses.dataclass(frozen=True)
class Waypoints(Trajectory):
    """Waypoints (relative to the origin) joined by minimum-jerk straight segments.

    The vehicle is at rest at every waypoint. A segment of length ``d`` takes
    ``max(1.875 d / max_speed, sqrt(5.774 d / max_accel), min_segment_s)`` (the peak speed and
    acceleration of the quintic blend are ``1.875 d/T`` and ``5.774 d/T^2``), then waits ``hold_s``.
    """

    points_ned_m: tuple[Vec3, ...] = (ZERO3,)
    max_speed_m_s: float = 1.0
    max_accel_m_s2: float = 1.0
    hold_s: float = 0.0
    min_segment_s: float = 0.1

    def __post_init__(self) -> None:
        Trajectory.__post_init__(self)
        pts = tuple(as_vec3(p, f"points_ned_m[{i}]") for i, p in enumerate(self.points_ned_m))
        if not pts:
            raise ValueError("Waypoints: points_ned_m must hold at least one point")
        if not (
            self.max_speed_m_s > 0 and self.max_accel_m_s2 > 0 and self.hold_s >= 0 and self.min_segment_s > 0
        ):
            raise ValueError(
                "Waypoints: max_speed_m_s, max_accel_m_s2, min_segment_s must be > 0, hold_s >= 0"
            )
        object.__setattr__(self, "points_ned_m", pts)
        times = []
        for p0, p1 in zip(pts, pts[1:], strict=False):
            d = math.dist(p0, p1)
            times.append(
                max(
                    1.875 * d / self.max_speed_m_s,
                    math.sqrt(5.7735 * d / self.max_accel_m_s2),
                    self.min_segment_s,
                )
            )
        object.__setattr__(self, "_seg_s", tuple(times))

    @property
    def duration_s(self) -> float:
        seg: tuple[float, ...] = self._seg_s  # type: ignore[attr-defined]
        return sum(seg) + self.hold_s * len(seg)

    def _local(self, tau_s: float) -> tuple[Vec3, Vec3, Vec3]:
        pts = self.points_ned_m
        seg: tuple[float, ...] = self._seg_s  # type: ignore[attr-defined]
        t = tau_s
        for i, T in enumerate(seg):
            if t < T:
                p0, p1 = pts[i], pts[i + 1]
                b, db, ddb = _min_jerk(t / T)
                d = (p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2])
                return (
                    (p0[0] + b * d[0], p0[1] + b * d[1], p0[2] + b * d[2]),
                    (db / T * d[0], db / T * d[1], db / T * d[2]),
                    (ddb / T**2 * d[0], ddb / T**2 * d[1], ddb / T**2 * d[2]),
                )
            t -= T
            if t < self.hold_s:
                return pts[i + 1], ZERO3, ZERO3
            t -= self.hold_s
        return pts[-1], ZERO3, ZERO3


TRAJECTORY_KINDS = ("helix", "circle", "figure_eight", "hover", "waypoints")


@dataclasses.dataclass(frozen=True)
class TrajectoryConfig:
    """The ``trajectory`` config section: ``kind`` picks the shape, the rest are its parameters.

    Parameters that ``kind`` does not use are ignored. Defaults are the paper's helix (24).
    ``anchor``: the live runner shifts the origin so that the trajectory starts where the vehicle
    is when tracking begins (see :func:`anchored`); offline (paper, replay) it is not used.
    """

    kind: str = bounded("helix", choices=TRAJECTORY_KINDS)
    origin_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    start_s: float = 0.0
    yaw_deg: float = 0.0
    anchor: bool = False
    radius_m: float = bounded(5.0, ge=0.0)
    omega_rad_s: float = 1.0
    climb_rate_m_s: float = 0.5
    size_x_m: float = bounded(4.0, ge=0.0)
    size_y_m: float = bounded(2.0, ge=0.0)
    points_ned_m: tuple[tuple[float, float, float], ...] = ()
    max_speed_m_s: float = bounded(1.0, gt=0.0)
    max_accel_m_s2: float = bounded(1.0, gt=0.0)
    hold_s: float = bounded(0.0, ge=0.0)

    def _check(self) -> None:
        if self.kind == "waypoints" and not self.points_ned_m:
            raise ParamError("points_ned_m", "kind 'waypoints' needs at least one point")


def trajectory_from_config(cfg: TrajectoryConfig) -> Trajectory:
    """Build the trajectory a ``trajectory`` config section describes."""
    check_params(cfg)
    common = {"origin_ned_m": cfg.origin_ned_m, "start_s": cfg.start_s, "yaw_rad": math.radians(cfg.yaw_deg)}
    if cfg.kind == "helix":
        return Helix(
            radius_m=cfg.radius_m, omega_rad_s=cfg.omega_rad_s, climb_rate_m_s=cfg.climb_rate_m_s, **common
        )
    if cfg.kind == "circle":
        return Circle(radius_m=cfg.radius_m, omega_rad_s=cfg.omega_rad_s, **common)
    if cfg.kind == "figure_eight":
        return FigureEight(
            size_x_m=cfg.size_x_m, size_y_m=cfg.size_y_m, omega_rad_s=cfg.omega_rad_s, **common
        )
    if cfg.kind == "hover":
        return Hover(**common)
    return Waypoints(
        points_ned_m=cfg.points_ned_m,
        max_speed_m_s=cfg.max_speed_m_s,
        max_accel_m_s2=cfg.max_accel_m_s2,
        hold_s=cfg.hold_s,
        **common,
    )
