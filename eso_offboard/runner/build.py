"""Build the control objects of one run from a :class:`~eso_offboard.config.Config`."""

from __future__ import annotations

import math

from eso_offboard.config import Config
from eso_offboard.core.controller import FiniteTimeController
from eso_offboard.core.linear_eso import LinearESO
from eso_offboard.core.observer import HolderESO
from eso_offboard.core.pipeline import Observer
from eso_offboard.core.saturation import ForceLimits
from eso_offboard.core.setpoint import ThrustModel
from eso_offboard.runner.control import ControlLoop


def thrust_model(cfg: Config, angle_boost: bool | None = None) -> ThrustModel:
    v = cfg.vehicle
    return ThrustModel(
        hover_thrust=v.hover_thrust,
        mass_kg=v.mass_kg,
        thr_mdl_fac=v.thr_mdl_fac,
        gravity_m_s2=v.gravity_m_s2,
        thrust_min=v.thrust_min,
        thrust_max=v.thrust_max,
        angle_boost=v.angle_boost if angle_boost is None else angle_boost,
    )


def force_limits(cfg: Config, model: ThrustModel) -> ForceLimits:
    lim = cfg.limits
    max_n = lim.max_thrust_n if lim.max_thrust_n is not None else model.force_n(model.thrust_max)
    min_n = lim.min_thrust_n if lim.min_thrust_n is not None else model.force_n(model.thrust_min)
    return ForceLimits(
        max_thrust_n=max_n,
        min_thrust_n=min_n,
        max_tilt_rad=math.radians(lim.max_tilt_deg),
        hover_thrust_n=cfg.vehicle.mass_kg * cfg.vehicle.gravity_m_s2,
    )


def observer(cfg: Config) -> Observer | None:
    kind = cfg.observer.kind
    g = cfg.vehicle.gravity_m_s2
    if kind == "holder":
        return HolderESO(cfg.observer.holder, gravity_m_s2=g)
    if kind == "linear":
        return LinearESO(cfg.observer.linear, gravity_m_s2=g)
    return None


def control_loop(cfg: Config, angle_boost: bool | None = None) -> ControlLoop:
    """The estimator + controller; the ESO is used iff ``controller.use_disturbance_estimate``
    and the observer kind is not ``none`` (the paper's two schemes share the gains)."""
    rcfg = cfg.runner
    use = cfg.controller.use_disturbance_estimate and cfg.observer.kind != "none"
    c = cfg.controller
    ctrl = FiniteTimeController(
        c, mass_kg=cfg.vehicle.mass_kg, use_disturbance_estimate=use, gravity_m_s2=cfg.vehicle.gravity_m_s2
    )
    model = thrust_model(cfg, angle_boost)
    return ControlLoop(
        observer(cfg) if use else None,
        ctrl,
        force_limits(cfg, model),
        model,
        eso_input=rcfg.eso_input,
        ref_lead_s=rcfg.ref_lead_s,
        predict=rcfg.predict,
    )
