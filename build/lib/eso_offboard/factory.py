"""The core assembler: the objects a :class:`~eso_offboard.config.Config` describes.

The paper reproduction, the replay, the live runner and the benchmarks build their observer,
controller, limits, thrust model and control loop here, so one config means the same thing
everywhere.
"""

from __future__ import annotations

import dataclasses

from eso_offboard.config import Config
from eso_offboard.core.controller import FiniteTimeController
from eso_offboard.core.loop import ControlLoop, Observer
from eso_offboard.core.saturation import ForceLimits
from eso_offboard.core.setpoint import ThrustModel
from eso_offboard.core.trajectories import Trajectory, trajectory_from_config


def uses_estimate(cfg: Config) -> bool:
    """The controller uses sigma^ iff ``controller.use_disturbance_estimate`` and there is an
    observer (the paper's two schemes share every gain)."""
    return cfg.controller.use_disturbance_estimate and cfg.observer.kind != "none"


def build_observer(cfg: Config) -> Observer | None:
    """The observer ``cfg.observer.kind`` names (``None`` for ``none``)."""
    return cfg.observer.build(cfg.vehicle.gravity_m_s2)


def build_controller(cfg: Config) -> FiniteTimeController:
    return FiniteTimeController(
        cfg.controller,
        cfg.vehicle.mass_kg,
        use_disturbance_estimate=uses_estimate(cfg),
        gravity_m_s2=cfg.vehicle.gravity_m_s2,
    )


def build_thrust_model(cfg: Config) -> ThrustModel:
    return cfg.vehicle


def build_limits(cfg: Config, model: ThrustModel | None = None) -> ForceLimits:
    """Force limits; an unset thrust bound is the force at the vehicle's thrust_min / thrust_max."""
    return cfg.limits.force_limits(model or cfg.vehicle)


def build_trajectory(cfg: Config) -> Trajectory:
    return trajectory_from_config(cfg.trajectory)


def build_loop(
    cfg: Config,
    *,
    estimating: bool = True,
    observe: bool | None = None,
    thrust_model: ThrustModel | None = None,
) -> ControlLoop:
    """The control loop from the config, holding the configured trajectory (``hold``/``track``
    replace it). ``observe``: run an observer even where the controller does not use it (default:
    only where it does; the paper's baseline observes without using). ``thrust_model`` overrides
    the vehicle's (e.g. the replay's hover thrust from the log)."""
    model = thrust_model or cfg.vehicle
    use = uses_estimate(cfg) if observe is None else observe
    observer = build_observer(cfg) if use else None
    if use and observer is None:  # observing a scheme whose config has no observer: the paper's
        observer = build_observer(
            dataclasses.replace(cfg, observer=dataclasses.replace(cfg.observer, kind="holder"))
        )
    loop = ControlLoop(
        observer,
        build_controller(cfg),
        cfg.limits.force_limits(model),
        model,
        cfg.loop,
        estimating=estimating,
    )
    loop.trajectory = build_trajectory(cfg)
    loop.yaw_rad = 0.0
    return loop
