"""eso-offboard: Hölder-continuous finite-time ESO offboard control for PX4 and ArduPilot.

The library surface (all pure, SI units, NED, vectors as 3-tuples):

- observers: :class:`HolderESO` (eq. 8) with :class:`ESOParams`, :class:`LinearESO` with
  :class:`LinearESOParams`;
- controller: :class:`FiniteTimeController` (eq. 23) with :class:`ControllerParams`;
- saturation: :func:`saturate_force`, :class:`ForceLimits`;
- setpoints: :func:`attitude_thrust_from_force`, :func:`force_from_attitude_thrust`,
  :class:`ThrustModel`;
- trajectories: :class:`Helix` (eq. 24), :class:`Circle`, :class:`FigureEight`, :class:`Hover`,
  :class:`Waypoints`, :class:`TrajectorySample`, :func:`anchored`;
- the control loop that drives all of it from samples and a timer: :class:`ControlLoop`
  (:class:`LoopConfig`, :class:`Setpoint`, :class:`InputAccumulator`);
- configuration: :func:`load_config`, :class:`Config`, :class:`ConfigError`, and
  :func:`build_loop` (and friends) to assemble the objects a config describes;
- live references on a vehicle: :func:`connect` (:mod:`eso_offboard.api`; imported on first use).
"""

from eso_offboard.config import Config, ConfigError, load_config
from eso_offboard.core.controller import ControllerParams, FiniteTimeController, eps_s_for_period
from eso_offboard.core.linear_eso import LinearESO, LinearESOParams
from eso_offboard.core.loop import ControlLoop, InputAccumulator, LoopConfig, Setpoint
from eso_offboard.core.observer import ESOParams, HolderESO
from eso_offboard.core.params import ParamError
from eso_offboard.core.saturation import ForceLimits, saturate_force
from eso_offboard.core.setpoint import ThrustModel, attitude_thrust_from_force, force_from_attitude_thrust
from eso_offboard.core.trajectories import (
    Circle,
    FigureEight,
    Helix,
    Hover,
    TrajectorySample,
    Waypoints,
    anchored,
    trajectory_from_config,
)
from eso_offboard.factory import (
    build_controller,
    build_limits,
    build_loop,
    build_observer,
    build_thrust_model,
    build_trajectory,
)
from eso_offboard.samples import PositionSample

__version__ = "0.1.0"


def __getattr__(name: str):  # type: ignore[no-untyped-def]
    # the live API pulls in the runner and asyncio: import it on first use
    if name in ("connect", "Vehicle", "VehicleError"):
        from eso_offboard import api

        return getattr(api, name)
    raise AttributeError(f"module 'eso_offboard' has no attribute {name!r}")


__all__ = [
    "Circle",
    "Config",
    "ConfigError",
    "ControlLoop",
    "ControllerParams",
    "ESOParams",
    "FigureEight",
    "FiniteTimeController",
    "ForceLimits",
    "Helix",
    "HolderESO",
    "Hover",
    "InputAccumulator",
    "LinearESO",
    "LinearESOParams",
    "LoopConfig",
    "ParamError",
    "PositionSample",
    "Setpoint",
    "ThrustModel",
    "TrajectorySample",
    "Vehicle",
    "VehicleError",
    "Waypoints",
    "anchored",
    "attitude_thrust_from_force",
    "build_controller",
    "build_limits",
    "build_loop",
    "build_observer",
    "build_thrust_model",
    "build_trajectory",
    "connect",
    "eps_s_for_period",
    "force_from_attitude_thrust",
    "load_config",
    "saturate_force",
    "trajectory_from_config",
]
