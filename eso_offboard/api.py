"""Fly what your code sends: the live-reference Python API.

    async with eso_offboard.connect("udpin://127.0.0.1:14540") as vehicle:
        await vehicle.takeoff(2.0)          # SITL / the mock only
        await vehicle.engage()              # OFFBOARD / GUIDED under the supervisor's rules
        vehicle.set_reference(pos_ned_m=(1.0, 0.0, -2.0), yaw_rad=0.0)
        await vehicle.fly(Waypoints(points_ned_m=(...)))
        print(vehicle.sigma_m_s2, vehicle.status())

:func:`connect` runs the same :class:`~eso_offboard.runner.session.Session` as
``eso-offboard run`` (it identifies the vehicle, reads its parameters, streams hover setpoints
before any mode request), with a live reference: the supervisor's ``engage = "request"`` and a
:class:`~eso_offboard.core.reference.ReferenceShaper`. A refused request raises
:class:`VehicleError` with the supervisor's reason (``err.reason``, a
:class:`~eso_offboard.runner.supervisor.Reason`) as soon as the supervisor decides it. Every
reference goes through the shaper (eased in, feasible, fenced); one that stops coming is held,
then handed back after ``reference.timeout_s``. Leaving the ``async with`` block, normally or by
an exception, hands back (hold or land, ``supervisor.handback``).
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable, Sequence
from typing import Any

from eso_offboard.config import Config, load_config
from eso_offboard.core.vec3 import Vec3
from eso_offboard.link.budget import apply_rate_budget, stop_streams
from eso_offboard.runner.assemble import build_link
from eso_offboard.runner.runner import Runner
from eso_offboard.runner.session import Session
from eso_offboard.runner.supervisor import Reason, Refused, State


class VehicleError(RuntimeError):
    """The vehicle cannot do what was asked (refused, disengaged, link lost); the message says
    why, ``reason`` says it as a :class:`~eso_offboard.runner.supervisor.Reason` (None: the
    session itself could not start)."""

    def __init__(self, text: str, reason: Reason | None = None) -> None:
        super().__init__(text)
        self.reason = reason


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
    ) -> None:
        cfg = config if isinstance(config, Config) else load_config(config)
        # the link's rate budget as `eso-offboard run` decides it (ValueError: refused, in one line)
        cfg = apply_rate_budget(cfg, url, signed=False)
        self.url = url
        link = (link_factory or (lambda c, u: build_link(c, u, backend=backend)))(cfg, url)
        self.session = Session(
            cfg,
            link=link,
            live_reference=True,
            autopilot=autopilot,
            exit_on_disengage=False,
            vehicle_timeout_s=vehicle_timeout_s,
        )
        self.session.runner.stop_streams = stop_streams(cfg, url)  # on a link with a budget
        self.cfg = self.session.cfg
        assert self.session.reference is not None
        self.reference = self.session.reference
        self._task: asyncio.Task[int] | None = None

    @property
    def runner(self) -> Runner:
        """The session's runner (for tests and diagnostics)."""
        return self.session.runner

    def clock(self) -> float:
        return self.session.clock()

    # -- lifecycle -------------------------------------------------------------------------
    async def __aenter__(self) -> Vehicle:
        self._task = asyncio.get_running_loop().create_task(self.session.run())
        try:
            ready = await self.session.wait_until(
                lambda s: s.state not in (State.WAIT_VEHICLE, State.WAIT_ESTIMATE),
                self.session.runner.vehicle_timeout_s + 10.0,
            )
            state = self.session.state
            if not ready or state in (State.REFUSED, State.DONE):
                raise VehicleError(
                    f"cannot identify the vehicle and stream hover setpoints: {self._why()}",
                    self._last_reason(),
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
            self.session.request_stop(reason)
            try:
                await asyncio.wait_for(asyncio.shield(task), 5.0)
            except TimeoutError:
                task.cancel()
        self._task = None
        return self.session.exit_code

    # -- helpers ---------------------------------------------------------------------------
    def _why(self) -> str:
        msgs = self.session.messages
        if msgs:
            return msgs[-1]
        return self.session.open_error or self.session.state.value

    def _last_reason(self) -> Reason | None:
        stop = self.session.last_stop
        return stop.reason if stop is not None else None

    def _require_tracking(self) -> None:
        if not self.session.tracking:
            raise VehicleError(
                f"not engaged ({self.session.state.value}): call engage() first; {self._why()}",
                self._last_reason(),
            )

    @staticmethod
    def _raise(what: str, outcome: Refused) -> None:
        raise VehicleError(f"cannot {what}: {outcome.text}", outcome.reason)

    # -- commands --------------------------------------------------------------------------
    async def takeoff(self, altitude_m: float = 2.0, timeout_s: float | None = None) -> None:
        """Arm and take off to ``altitude_m`` (SITL / the mock only), then stream hover setpoints."""
        if not (math.isfinite(altitude_m) and 0.0 < altitude_m <= 100.0):
            raise ValueError(f"takeoff: altitude_m must be in (0, 100] m, got {altitude_m!r}")
        limit = timeout_s if timeout_s is not None else self.cfg.supervisor.takeoff_timeout_s + 5.0
        outcome = await self.session.takeoff(altitude_m, limit)
        if isinstance(outcome, Refused):
            self._raise("take off", outcome)

    async def engage(self, timeout_s: float = 15.0) -> None:
        """Request OFFBOARD / GUIDED (after the prestream, under the supervisor's preconditions)
        and wait until our setpoints fly; :class:`VehicleError` with the reason if refused."""
        outcome = await self.session.engage(timeout_s)
        if isinstance(outcome, Refused):
            self._raise("engage", outcome)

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
        if not self.session.set_target(p, v, a, yaw_rad):  # type: ignore[arg-type]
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
            tau = self.clock() - t0
            self._require_tracking()
            s = trajectory.sample(t_start + min(tau, duration))
            self.session.set_target(s.pos_ned_m, s.vel_ned_m_s, s.acc_ned_m_s2, s.yaw_rad)
            if tau >= duration + settle_s:
                return
            await asyncio.sleep(1.0 / rate_hz)

    # -- state -----------------------------------------------------------------------------
    @property
    def sigma_m_s2(self) -> Vec3:
        """The ESO's live disturbance estimate (NED, m/s^2; zero before engagement)."""
        return self.session.sigma_m_s2

    @property
    def pos_ned_m(self) -> Vec3 | None:
        s = self.session.position
        return None if s is None else s.pos_ned_m

    def status(self) -> dict[str, Any]:
        """State, mode, errors and counters, as plain values."""
        return self.session.status()


def connect(url: str, config: Config | str | None = "default", **kw: Any) -> Vehicle:
    """``async with connect(url, config) as vehicle:`` (see the module docstring). ``config``: a
    :class:`~eso_offboard.config.Config`, a YAML path or a bundled config's name. Keyword
    arguments go to :class:`Vehicle` (``backend``, ``autopilot``, ``vehicle_timeout_s``, ...).
    ``ValueError`` when the link's rate budget refuses the config's rates (a serial ``url`` too
    slow for them: the message names the rates that fit; ``runner.rate_budget``), as
    ``eso-offboard run`` does; on such a link the autopilot's default streams the runner does
    not read are stopped (:func:`~eso_offboard.link.budget.stop_streams`)."""
    return Vehicle(url, config, **kw)
