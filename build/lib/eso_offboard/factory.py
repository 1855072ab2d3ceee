"""Build the core objects a :class:`~eso_offboard.config.Config` describes.

The paper reproduction, the replay and the live runner all assemble their observer, controller,
limits and thrust model here, so one config means the same thing everywhere.
"""

from __future__ import annotations

import math

from eso_offboard.config import Config
from eso_offboard.core.controller import FiniteTimeController
from eso_offboard.core.linear_eso import LinearESO
from eso_offboard.core.observer import HolderESO
from eso_offboard.core.pipeline import ControlPipeline, Observer
from eso_offboard.core.saturation import ForceLimits
from eso_offboard.core.setpoint import ThrustModel
from eso_offboard.core.trajectories import Trajectory, trajectory_from_config


def build_observer(cfg: Config) -> Observer | None:
    """The observer ``cfg.observer.kind`` names (``None`` for ``none``)."""
    g = cfg.vehicle.gravity_m_s2
    if cfg.observer.kind == "holder":
        return HolderESO(cfg.observer.holder, gravity_m_s2=g)
    if cfg.observer.kind == "linear":
        return LinearESO(cfg.observer.linear, gravity_m_s2=g)
    return None


def build_controller(cfg: Config) -> FiniteTimeController:
    c = cfg.controller
    return FiniteTimeController(
        c,
        cfg.vehicle.mass_kg,
        use_disturbance_estimate=c.use_disturbance_estimate,
        gravity_m_s2=cfg.vehicle.gravity_m_s2,
    )


def build_thrust_model(cfg: Config) -> ThrustModel:
    v = cfg.vehicle
    return ThrustModel(
        hover_thrust=v.hover_thrust,
        mass_kg=v.mass_kg,
        thr_mdl_fac=v.thr_mdl_fac,
        gravity_m_s2=v.gravity_m_s2,
        thrust_min=v.thrust_min,
        thrust_max=v.thrust_max,
        angle_boost=v.angle_boost,
    )


def build_limits(cfg: Config, model: ThrustModel | None = None) -> ForceLimits:
    """Force limits; an unset thrust bound is the force at the vehicle's thrust_min / thrust_max."""
    model = model or build_thrust_model(cfg)
    lim = cfg.limits
    fmax = lim.max_thrust_n if lim.max_thrust_n is not None else model.force_n(model.thrust_max)
    fmin = lim.min_thrust_n if lim.min_thrust_n is not None else model.force_n(model.thrust_min)
    return ForceLimits(
        max_thrust_n=fmax,
        min_thrust_n=fmin,
        max_tilt_rad=math.radians(lim.max_tilt_deg),
        hover_thrust_n=cfg.vehicle.mass_kg * cfg.vehicle.gravity_m_s2,
    )


def build_trajectory(cfg: Config) -> Trajectory:
    return trajectory_from_config(cfg.trajectory)


def build_pipeline(cfg: Config, trajectory: Trajectory | None = None) -> ControlPipeline:
    """The whole tick from the config (``trajectory`` overrides the configured one)."""
    model = build_thrust_model(cfg)
    return ControlPipeline(
        build_observer(cfg),
        build_controller(cfg),
        build_limits(cfg, model),
        model,
        trajectory if trajectory is not None else build_trajectory(cfg),
    )
