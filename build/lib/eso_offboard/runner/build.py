"""The runner's :class:`~eso_offboard.runner.control.ControlLoop` from a config, assembled from
the same factory as the paper reproduction and the replay (:mod:`eso_offboard.factory`)."""

from __future__ import annotations

import dataclasses

from eso_offboard.config import Config
from eso_offboard.factory import build_controller, build_limits, build_observer, build_thrust_model
from eso_offboard.runner.control import ControlLoop


def control_loop(cfg: Config) -> ControlLoop:
    """The ESO is used iff ``controller.use_disturbance_estimate`` and the observer kind is not
    ``none`` (the paper's two schemes share every gain)."""
    use = cfg.controller.use_disturbance_estimate and cfg.observer.kind != "none"
    ctrl = build_controller(cfg)
    if not use and ctrl.use_disturbance_estimate:
        ctrl = build_controller(
            dataclasses.replace(
                cfg, controller=dataclasses.replace(cfg.controller, use_disturbance_estimate=False)
            )
        )
    model = build_thrust_model(cfg)
    r = cfg.runner
    return ControlLoop(
        build_observer(cfg) if use else None,
        ctrl,
        build_limits(cfg, model),
        model,
        eso_input=r.eso_input,
        ref_lead_s=r.ref_lead_s,
        predict=r.predict,
    )
