"""One control tick: ESO over one period, controller (23), saturation, force to setpoint.

``ControlPipeline.step`` is what the live runner calls every tick and what QUALITY.md S1 times.
The observer input over the period just ended is the acceleration actually applied during it:
by default the previous tick's saturated force divided by the mass (the command), or
``accel_applied_ned_m_s2`` when the caller knows better (e.g. the commanded thrust along the
*measured* attitude, :func:`~eso_offboard.core.setpoint.force_from_attitude_thrust` / M).
Pure: time and ``dt`` are arguments.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple, Protocol

from eso_offboard.core.controller import FiniteTimeController
from eso_offboard.core.saturation import ForceLimits, saturate_force
from eso_offboard.core.setpoint import ThrustModel, attitude_thrust_from_force
from eso_offboard.core.trajectories import Hover, Trajectory, TrajectorySample
from eso_offboard.core.vec3 import ZERO3, Quat, Vec3


class Observer(Protocol):
    """What HolderESO and LinearESO share."""

    initialized: bool

    def initialize(
        self, pos_ned_m: Sequence[float], vel_ned_m_s: Sequence[float], sigma_m_s2: Sequence[float] = ZERO3
    ) -> None: ...

    def reset(self) -> None: ...

    def update(
        self,
        dt_s: float,
        pos_ned_m: Sequence[float],
        vel_ned_m_s: Sequence[float],
        accel_input_ned_m_s2: Sequence[float],
    ) -> None: ...

    @property
    def sigma_m_s2(self) -> Vec3: ...


class TickOutput(NamedTuple):
    """Result of one tick. ``q_wxyz``/``thrust_norm`` go into SET_ATTITUDE_TARGET."""

    q_wxyz: Quat
    thrust_norm: float
    force_ned_n: Vec3  # (23), before saturation
    force_sat_ned_n: Vec3  # after saturation: what the setpoint realises
    sigma_m_s2: Vec3  # the disturbance estimate used (zeros without an observer)
    ref: TrajectorySample


class ControlPipeline:
    """Observer (optional) + controller + saturation + setpoint, one ``step`` per tick.

    ``trajectory=None`` holds the position measured at the first step (a :class:`Hover`).
    """

    __slots__ = ("observer", "controller", "limits", "thrust_model", "trajectory", "_accel_cmd", "_inv_mass")

    def __init__(
        self,
        observer: Observer | None,
        controller: FiniteTimeController,
        limits: ForceLimits,
        thrust_model: ThrustModel,
        trajectory: Trajectory | None = None,
    ) -> None:
        self.observer = observer
        self.controller = controller
        self.limits = limits
        self.thrust_model = thrust_model
        self.trajectory = trajectory
        self._inv_mass = 1.0 / controller.mass_kg
        self._accel_cmd: Vec3 = ZERO3

    def reset(self) -> None:
        """Forget the observer state and the last command (e.g. after a gap or a reboot)."""
        if self.observer is not None:
            self.observer.reset()
        self._accel_cmd = ZERO3

    def step(
        self,
        dt_s: float,
        t_s: float,
        pos_ned_m: Sequence[float],
        vel_ned_m_s: Sequence[float],
        accel_applied_ned_m_s2: Sequence[float] | None = None,
    ) -> TickOutput:
        """Advance the observer by ``dt_s`` to the measurement, then command for time ``t_s``.

        On the first step (or after ``reset``) the observer is initialised from the
        measurement with ``sigma^ = 0`` and ``dt_s`` is not used.
        """
        obs = self.observer
        if obs is None:
            sigma = ZERO3
        else:
            if obs.initialized:
                acc = self._accel_cmd if accel_applied_ned_m_s2 is None else accel_applied_ned_m_s2
                obs.update(dt_s, pos_ned_m, vel_ned_m_s, acc)
            else:
                obs.initialize(pos_ned_m, vel_ned_m_s)
            sigma = obs.sigma_m_s2
        traj = self.trajectory
        if traj is None:
            traj = self.trajectory = Hover(origin_ned_m=tuple(pos_ned_m))  # type: ignore[arg-type]
        ref = traj.sample(t_s)
        force = self.controller.force_ned_n(pos_ned_m, vel_ned_m_s, ref, sigma)
        fs = saturate_force(force, self.limits)
        q, thrust = attitude_thrust_from_force(fs, ref.yaw_rad, self.thrust_model)
        im = self._inv_mass
        self._accel_cmd = (fs[0] * im, fs[1] * im, fs[2] * im)
        return TickOutput(q, thrust, force, fs, sigma, ref)
