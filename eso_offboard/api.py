"""Fly what your code sends: the live-reference Python API.

    async with eso_offboard.connect("udpin://127.0.0.1:14540") as vehicle:
        await vehicle.takeoff(2.0)          # SITL / the mock only
        await vehicle.engage()              # OFFBOARD / GUIDED under the supervisor's rules
        vehicle.set_reference(pos_ned_m=(1.0, 0.0, -2.0), yaw_rad=0.0)
        await vehicle.fly(Waypoints(points_ned_m=(...)))
        print(vehicle.sigma_m_s2, vehicle.status())

:func:`connect` runs the same :class:`~eso_offboard.runner.runner.Runner` and
:class:`~eso_offboard.runner.supervisor.Supervisor` as ``eso-offboard run`` (it identifies the
vehicle, reads its parameters, streams hover setpoints before any mode request), with the
supervisor's ``engage = "request"`` and a :class:`~eso_offboard.core.reference.ReferenceShaper`
as the reference. Every reference goes through the shaper (eased in, feasible, fenced); one that
stops coming is held, then handed back after ``reference.timeout_s``. Leaving the ``async with``
block, normally or by an exception, hands back (hold or land, ``supervisor.handback``).
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable, Sequence
from typing import Any

from eso_offboard.config import Config, load_config
from eso_offboard.core.reference import ReferenceShaper
from eso_offboard.core.vec3 import Vec3
from eso_offboard.runner.assemble import build_link
from eso_offboard.runner.runner import Runner
from eso_offboard.runner.supervisor import State


class VehicleError(RuntimeError):
    """The vehicle cannot do what was asked (refused, disengaged, link lost); the message says why."""


def build_reference(cfg: Config) -> ReferenceShaper:
    """The live-reference shaper with the acceleration budget of ``cfg``'s vehicle and limits."""
    limits = cfg.limits.force_limits(cfg.vehicle)
    lim = cfg.reference.limits(
        limits.max_thrust_n,
        limits.min_thrust_n,
        limits.max_tilt_rad,
        cfg.vehicle.mass_kg,
        cfg.vehicle.gravity_m_s2,
    )
    return ReferenceShaper(cfg.reference, lim)


def live_config(cfg: Config) -> Config:
    """``cfg`` with the supervisor engaging on request only (no auto-arm: :meth:`Vehicle.takeoff`)."""
    import dataclasses

    sup = dataclasses.replace(cfg.supervisor, engage="request", auto_arm=False)
    return dataclasses.replace(cfg, supervisor=sup)


class Vehicle:
    """One vehicle under live references; made by :func:`connect`."""

    def __init__(
        self,
        url: str,
        config: Config | str | None = "default",
        *,
        backend: str = "pymavlink",
        autopilot: str | None = None,
        vehicle_timeout_s: float = 10.0,
        link_factory: Callable[[Config, str], Any] | None = None,
        runner_kw: dict[str, Any] | None = None,
    ) -> None:
        cfg = config if isinstance(config, Config) else load_config(config)
        self.cfg = live_config(cfg)
        self.url = url
        self.reference = build_reference(self.cfg)
        link = (link_factory or (lambda c, u: build_link(c, u, backend=backend)))(self.cfg, url)
        self.runner = Runner(
            self.cfg,
            link,
            autopilot=autopilot,
            exit_on_disengage=False,
            vehicle_timeout_s=vehicle_timeout_s,
            reference=self.reference,
            **(runner_kw or {}),
        )
        self.clock = self.runner.clock
        self._task: asyncio.Task[int] | None = None

    # -- lifecycle -------------------------------------------------------------------------
    async def __aenter__(self) -> Vehicle:
        self._task = asyncio.get_running_loop().create_task(self.runner.run())
        try:
            await self._until(
                lambda s: s.state not in (State.WAIT_VEHICLE, State.WAIT_ESTIMATE),
                self.runner.vehicle_timeout_s + 10.0,
                "identify the vehicle and stream hover setpoints",
            )
        except BaseException:
            await self.close("connect failed")
            raise
        return self

    async def __aexit__(self, exc_type: Any, exc: BaseException | None, tb: Any) -> None:
        await self.close("API exit" if exc is None else f"exception: {exc!r}")

    async def close(self, reason: str = "API exit") -> int | None:
        """Hand back (if engaged) and stop; the runner's exit status."""
        task = self._task
        if task is None:
            return None
        if not task.done():
            self.runner.request_stop(reason)
            try:
                await asyncio.wait_for(asyncio.shield(task), 5.0)
            except TimeoutError:
                task.cancel()
        self._task = None
        return self.runner.exit_code

    # -- helpers ---------------------------------------------------------------------------
    def _why(self) -> str:
        sup = self.runner.supervisor
        if sup is None:
            return self.runner.open_error or "no vehicle"
        return sup.messages[-1] if sup.messages else (sup.reason or sup.state.value)

    async def _until(self, ok: Callable[[Any], bool], timeout_s: float, what: str) -> None:
        t0 = self.clock()
        n0 = len(self.runner.supervisor.messages) if self.runner.supervisor else 0
        while True:
            sup = self.runner.supervisor
            if sup is not None and ok(sup):
                return
            if self._task is None or self._task.done():
                raise VehicleError(f"cannot {what}: the runner stopped ({self._why()})")
            if sup is not None and sup.state in (State.REFUSED, State.DONE, State.IDLE):
                raise VehicleError(f"cannot {what}: {self._why()}")
            if sup is not None and len(sup.messages) > n0 and "refused" in sup.messages[-1]:
                raise VehicleError(f"cannot {what}: {sup.messages[-1]}")
            if self.clock() - t0 > timeout_s:
                raise VehicleError(f"cannot {what} within {timeout_s:g} s ({self._why()})")
            await asyncio.sleep(0.02)

    def _require_tracking(self) -> None:
        sup = self.runner.supervisor
        if sup is None or not sup.tracking:
            state = sup.state.value if sup else "not connected"
            raise VehicleError(f"not engaged ({state}): call engage() first; {self._why()}")

    # -- commands --------------------------------------------------------------------------
    async def takeoff(self, altitude_m: float = 2.0, timeout_s: float | None = None) -> None:
        """Arm and take off to ``altitude_m`` (SITL / the mock only), then stream hover setpoints."""
        if not (math.isfinite(altitude_m) and 0.0 < altitude_m <= 100.0):
            raise ValueError(f"takeoff: altitude_m must be in (0, 100] m, got {altitude_m!r}")
        self.runner.request_takeoff(altitude_m)
        await self._until(lambda s: s.state is State.TAKING_OFF, 2.0, "take off")
        limit = timeout_s if timeout_s is not None else self.cfg.supervisor.takeoff_timeout_s + 5.0
        await self._until(lambda s: s.state in (State.PRESTREAM, State.WAIT_PILOT), limit, "take off")

    async def engage(self, timeout_s: float = 15.0) -> None:
        """Request OFFBOARD / GUIDED (after the prestream, under the supervisor's preconditions)
        and wait until our setpoints fly; :class:`VehicleError` with the reason if refused."""
        sup = self.runner.supervisor
        if sup is not None and sup.tracking:
            return
        self.runner.request_engage()
        await self._until(lambda s: s.tracking, timeout_s, "engage")

    def set_reference(
        self,
        pos_ned_m: Sequence[float] | None = None,
        vel_ned_m_s: Sequence[float] | None = None,
        acc_ned_m_s2: Sequence[float] | None = None,
        yaw_rad: float | None = None,
    ) -> None:
        """A new live reference (NED, m, m/s, m/s^2, rad; missing parts: see the shaper). Keep
        sending: after ``reference.hold_after_s`` it is held, after ``reference.timeout_s`` the
        vehicle is handed back. ``ValueError`` for a non-finite or malformed one."""
        self._require_tracking()
        p = None if pos_ned_m is None else tuple(pos_ned_m)
        v = None if vel_ned_m_s is None else tuple(vel_ned_m_s)
        a = None if acc_ned_m_s2 is None else tuple(acc_ned_m_s2)
        if not self.reference.set_target(self.clock(), p, v, a, yaw_rad):  # type: ignore[arg-type]
            raise ValueError(
                f"set_reference: expected finite 3-vectors and yaw, got pos {p}, vel {v}, acc {a}, "
                f"yaw {yaw_rad}"
            )

    async def hold(self, duration_s: float, rate_hz: float = 20.0) -> None:
        """Keep the latest reference alive for ``duration_s`` (re-sent at ``rate_hz``)."""
        self._require_tracking()
        sh = self.reference
        end = self.clock() + duration_s
        while self.clock() < end:
            self._require_tracking()
            sh.refresh(self.clock())
            await asyncio.sleep(1.0 / rate_hz)

    async def fly(self, trajectory: Any, *, rate_hz: float = 50.0, settle_s: float = 1.0) -> None:
        """Fly ``trajectory`` (anything with ``sample(t_s)`` and ``duration_s``, e.g. a core
        :class:`~eso_offboard.core.trajectories.Waypoints`; positions in local NED) as live
        references, its clock starting now at its ``start_s``; then hold the end point for
        ``settle_s``. :class:`VehicleError` if the vehicle disengages on the way."""
        self._require_tracking()
        duration = float(getattr(trajectory, "duration_s", math.inf))
        t_start = float(getattr(trajectory, "start_s", 0.0))
        t0 = self.clock()
        while True:
            now = self.clock()
            tau = now - t0
            self._require_tracking()
            s = trajectory.sample(t_start + min(tau, duration))
            self.reference.set_target(now, s.pos_ned_m, s.vel_ned_m_s, s.acc_ned_m_s2, s.yaw_rad)
            if tau >= duration + settle_s:
                return
            await asyncio.sleep(1.0 / rate_hz)

    # -- state -----------------------------------------------------------------------------
    @property
    def sigma_m_s2(self) -> Vec3:
        """The ESO's live disturbance estimate (NED, m/s^2; zero before engagement)."""
        return self.runner.loop.sigma_m_s2

    @property
    def pos_ned_m(self) -> Vec3 | None:
        s = self.runner.loop.sample
        return None if s is None else s.pos_ned_m

    def status(self) -> dict[str, Any]:
        """State, mode, errors and counters, as plain values."""
        r, sup = self.runner, self.runner.supervisor
        c = r.loop.last
        ap = r.autopilot
        now = self.clock()
        return {
            "state": sup.state.value if sup else "wait_vehicle",
            "reason": sup.reason if sup else "",
            "mode": ap.mode_name(sup.mode.custom_mode) if sup and sup.mode and ap else None,
            "armed": bool(sup and sup.mode and sup.mode.armed),
            "pos_ned_m": c.pos_ned_m if c else None,
            "ref_pos_ned_m": c.ref.pos_ned_m if c and c.ref else None,
            "err_m": math.dist(c.pos_ned_m, c.ref.pos_ned_m) if c and c.ref else math.nan,
            "sigma_m_s2": r.loop.sigma_m_s2,
            "reference_age_s": self.reference.age_s(now),
            "reference_holding": self.reference.holding,
            "messages": list(sup.messages) if sup else [],
            "setpoints": r.setpoints,
            "blocked": r.blocked,
            "rejected_samples": r.gate.rejected,
            "clipped_references": self.reference.clipped,
            "rejected_references": self.reference.rejected,
            "headroom": r.gcs.headroom,
            "t_s": now,
        }


def connect(url: str, config: Config | str | None = "default", **kw: Any) -> Vehicle:
    """``async with connect(url, config) as vehicle:`` (see the module docstring). ``config``: a
    :class:`~eso_offboard.config.Config`, a YAML path or a bundled config's name. Keyword
    arguments go to :class:`Vehicle` (``backend``, ``autopilot``, ``vehicle_timeout_s``, ...)."""
    return Vehicle(url, config, **kw)
