"""The live layer's assembler: gate, guard, supervisor, link and loop from one
:class:`~eso_offboard.config.Config` (the core objects come from :mod:`eso_offboard.factory`).

The guard's limits are the controller's: the vehicle's thrust range and ``limits.max_tilt_deg``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal, overload

from eso_offboard.autopilot import Autopilot
from eso_offboard.config import Config, ConfigError
from eso_offboard.core.loop import ControlLoop
from eso_offboard.factory import build_loop, build_trajectory
from eso_offboard.link.guard import SetpointGuard
from eso_offboard.link.protocol import Link, ProxyLink
from eso_offboard.runner.supervisor import Event, Supervisor
from eso_offboard.samples import AttitudeGate, SampleGate


def build_gate(cfg: Config) -> SampleGate:
    return SampleGate(cfg.gate)


def build_attitude_gate(cfg: Config) -> AttitudeGate:
    return AttitudeGate(cfg.attitude_gate)


def build_guard(cfg: Config) -> SetpointGuard:
    """The last line before the wire, from the same limits the controller saturates to."""
    v = cfg.vehicle
    return SetpointGuard(
        thrust_min=v.thrust_min, thrust_max=v.thrust_max, max_tilt_rad=math.radians(cfg.limits.max_tilt_deg)
    )


def tracking_duration_s(cfg: Config) -> float:
    """``supervisor.duration_s``, or (0) the trajectory's own duration plus half the ramp; a
    trajectory that never ends needs an explicit duration."""
    d = cfg.supervisor.duration_s
    if d > 0.0:
        return d
    own = build_trajectory(cfg).duration_s
    if not math.isfinite(own):
        raise ConfigError(
            "",
            "supervisor.duration_s",
            f"0 means the trajectory's own duration, but {cfg.trajectory.kind!r} never ends",
        )
    return own + 0.5 * cfg.loop.ramp_s


def build_supervisor(
    cfg: Config,
    autopilot: Autopilot,
    track_gate: Callable[[float], bool] | None = None,
    *,
    live_reference: bool = False,
    on_event: Callable[[Event], None] | None = None,
) -> Supervisor:
    """``live_reference``: the reference comes live (the API, the proxy): no end time, and a
    freshness limit (``reference.timeout_s``)."""
    return Supervisor(
        autopilot,
        cfg.supervisor,
        stale_s=cfg.loop.stale_s,
        fence=cfg.limits.fence,
        duration_s=math.inf if live_reference else tracking_duration_s(cfg),
        track_gate=track_gate,
        reference_timeout_s=cfg.reference.timeout_s if live_reference else None,
        on_event=on_event,
    )


def build_live_loop(cfg: Config) -> ControlLoop:
    """The loop the runner drives: no observer until engaged, no reference until told to hold."""
    loop = build_loop(cfg, estimating=False)
    loop.trajectory = None
    return loop


@overload
def build_link(
    cfg: Config,
    url: str,
    *,
    backend: Literal["pymavlink"] = "pymavlink",
    tlog_path: Path | None = None,
    **link_kw: Any,
) -> ProxyLink: ...


@overload
def build_link(
    cfg: Config, url: str, *, backend: str, tlog_path: Path | None = None, **link_kw: Any
) -> Link: ...


def build_link(
    cfg: Config, url: str, *, backend: str = "pymavlink", tlog_path: Path | None = None, **link_kw: Any
) -> Link | ProxyLink:
    """The link to the vehicle at ``url`` (``backend``: ``pymavlink`` or ``mavsdk``) with the
    config's guard and identity. ``ValueError`` for a malformed ``url``. The pymavlink link is
    a :class:`~eso_offboard.link.protocol.ProxyLink` (what the proxy needs); any backend is a
    :class:`~eso_offboard.link.protocol.Link` (what the runner needs)."""
    guard = build_guard(cfg)
    if backend == "mavsdk":
        from eso_offboard.link.mavsdk_backend import MavsdkLink

        return MavsdkLink(url, guard=guard, **link_kw)
    from eso_offboard.link.mavlink import VehicleLink

    return VehicleLink(
        url,
        guard=guard,
        tlog_path=tlog_path,
        source_system=cfg.runner.source_system,
        source_component=cfg.runner.source_component,
        **link_kw,
    )
