"""One live session with a vehicle: config, link, control loop, supervisor, reference and
records, wired once.

``eso-offboard run``, the Python API (:mod:`eso_offboard.api`) and ``eso-offboard proxy`` are
thin clients of a :class:`Session`. It owns a :class:`~eso_offboard.runner.runner.Runner` and
turns the supervisor's typed events (:mod:`eso_offboard.runner.supervisor`) into answers:
:meth:`Session.engage` and :meth:`Session.takeoff` return the :class:`Engaged` /
:class:`TookOff` or the :class:`Refused` that settles the request, the moment the supervisor
decides it (a refusal of unmet preconditions comes back within the call's own event-loop turn).
Clients read the vehicle through the session's view (:attr:`Session.position`,
:attr:`Session.sigma_m_s2`, :meth:`Session.status`, ...), never the loop or the supervisor.

With ``live_reference`` the session flies a :class:`~eso_offboard.core.reference.ReferenceShaper`
fed by :meth:`Session.set_target`, engages only on request (``supervisor.engage = "request"``,
no auto-arm: :meth:`Session.takeoff`), has no end time and hands back when the reference stops
coming (``reference.timeout_s``).
"""

from __future__ import annotations

import asyncio
import dataclasses
import logging
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from eso_offboard.autopilot import Autopilot
from eso_offboard.config import Config
from eso_offboard.core.reference import ReferenceShaper
from eso_offboard.core.vec3 import Quat, Vec3
from eso_offboard.runner.assemble import build_link
from eso_offboard.runner.runner import Runner
from eso_offboard.runner.supervisor import (
    Engaged,
    Event,
    HandedBack,
    Reason,
    Refused,
    Released,
    Request,
    State,
    TookOff,
    Transition,
)
from eso_offboard.runner.telemetry import MAV_SEVERITY_WARNING, StatusLine
from eso_offboard.samples import PositionSample

log = logging.getLogger(__name__)

EngageOutcome = Engaged | Refused
TakeoffOutcome = TookOff | Refused
_ENDED = (State.DONE, State.REFUSED)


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
    """``cfg`` with the supervisor engaging on request only, and no auto-arm."""
    sup = dataclasses.replace(cfg.supervisor, engage="request", auto_arm=False)
    return dataclasses.replace(cfg, supervisor=sup)


class Session:
    """``await run()`` flies until the supervisor is done or :meth:`request_stop`; returns the
    exit status (:mod:`eso_offboard.runner.runner`'s ``EXIT_*``).

    The link is built from ``url`` (``backend``, ``tlog_path`` and ``link_kw`` as for
    :func:`~eso_offboard.runner.assemble.build_link`) unless ``link`` is given. ``gcs_sink``:
    where ground-station messages go instead of the link (the proxy's tee to its planners).
    The other keywords are the :class:`~eso_offboard.runner.runner.Runner`'s.
    """

    def __init__(
        self,
        cfg: Config,
        url: str = "",
        *,
        link: Any = None,
        backend: str = "pymavlink",
        tlog_path: Path | None = None,
        link_kw: dict[str, Any] | None = None,
        live_reference: bool = False,
        gcs_sink: Any = None,
        record_dir: Path | None = None,
        status: StatusLine | None = None,
        setpoint: str = "attitude",
        autopilot: str | None = None,
        install_signals: bool = False,
        exit_on_disengage: bool = True,
        vehicle_timeout_s: float = 10.0,
        track_gate: Callable[[float], bool] | None = None,
        on_open: Callable[[str], None] | None = None,
    ) -> None:
        self.cfg = live_config(cfg) if live_reference else cfg
        self.reference = build_reference(self.cfg) if live_reference else None
        if link is None:
            link = build_link(self.cfg, url, backend=backend, tlog_path=tlog_path, **(link_kw or {}))
        self.link = link
        self.runner = Runner(
            self.cfg,
            link,
            record_dir=record_dir,
            status=status,
            setpoint=setpoint,
            autopilot=autopilot,
            install_signals=install_signals,
            exit_on_disengage=exit_on_disengage,
            vehicle_timeout_s=vehicle_timeout_s,
            track_gate=track_gate,
            on_open=on_open,
            reference=self.reference,
            gcs_sink=gcs_sink,
            on_event=self._on_event,
        )
        self.clock = self.runner.clock
        self._waiters: list[tuple[Request, asyncio.Future[Any]]] = []
        self._watchers: list[tuple[Callable[[Session], bool], asyncio.Future[None]]] = []
        self._running = False

    # -- lifecycle -------------------------------------------------------------------------
    async def run(self) -> int:
        self.clock = asyncio.get_running_loop().time
        self._running = True
        try:
            return await self.runner.run()
        finally:
            self._running = False
            why = self.runner.open_error or f"the session ended ({self._why()})"
            for request, fut in self._waiters:
                if not fut.done():
                    fut.set_result(Refused(request, Reason.STOPPED, why, self.clock()))
            self._waiters.clear()
            self._wake()

    def request_stop(self, reason: str) -> None:
        """Hand back if engaged, and end :meth:`run`."""
        self.runner.request_stop(reason)

    def expect_mode_change(self, what: str) -> bool:
        """Someone with the right to (a planner) asked the vehicle for another mode: stop
        streaming without a hand-back once the vehicle shows it, hand back if it refuses
        (:meth:`~eso_offboard.runner.supervisor.Supervisor.expect_mode_change`). True if it
        counts (engaging or engaged, and no earlier request pending)."""
        sup = self.runner.supervisor
        if sup is None or sup.mode_change_expected or sup.state not in (State.ENGAGING, State.ENGAGED):
            return False
        sup.expect_mode_change(self.clock(), what)
        return True

    @property
    def exit_code(self) -> int | None:
        return self.runner.exit_code

    @property
    def open_error(self) -> str:
        return self.runner.open_error

    # -- requests --------------------------------------------------------------------------
    async def engage(self, timeout_s: float | None = None, on_ground: bool = False) -> EngageOutcome:
        """Ask for OFFBOARD / GUIDED under the supervisor's rules; the event that settles it.
        ``on_ground``: the vehicle is armed and landed, the ESO takes off along the reference
        (:meth:`~eso_offboard.runner.supervisor.Supervisor.request_engage`)."""
        sup = self.runner.supervisor
        now = self.clock()
        if sup is not None and sup.tracking:
            return Engaged(now)
        if sup is None:
            return Refused(Request.ENGAGE, Reason.BUSY, "engage refused: no vehicle identified yet", now)
        self._use_autopilot_speeds()
        fut = self._waiter(Request.ENGAGE)
        self.runner.execute(sup.request_engage(now, on_ground))
        return await self._settled(fut, Request.ENGAGE, timeout_s, "engage")

    def _use_autopilot_speeds(self) -> None:
        """``reference.speed_source: autopilot``: the live reference flies at the speeds the
        vehicle's own position control would (read with the start-up parameters)."""
        ref, sup = self.reference, self.runner.supervisor
        if ref is None or sup is None or self.cfg.reference.speed_source != "autopilot":
            return
        speeds = sup.params.speeds if sup.params is not None else None
        if speeds is None:
            log.info("reference speeds from the config: the autopilot's speed parameters were not all read")
            return
        ref.use_speed_limits(speeds.xy_m_s, speeds.up_m_s, speeds.down_m_s, speeds.acc_xy_m_s2)
        log.info(
            "reference speeds from %s: %.1f m/s horizontal, %.1f up, %.1f down, accel %.1f m/s^2",
            speeds.source, ref.config.max_speed_m_s, ref.config.max_climb_m_s,
            ref.config.max_descent_m_s, ref.limits.accel_horiz_m_s2,
        )  # fmt: skip

    def handback(self, why: Reason, reason: str, kind: str | None = None) -> None:
        """Hand back if engaged (``kind``: ``land``, ``hold``; default the configured one) and
        wait for the next engage request."""
        sup = self.runner.supervisor
        if sup is not None:
            self.runner.execute(sup.request_handback(self.clock(), why, reason, kind))

    async def takeoff(self, altitude_m: float, timeout_s: float | None = None) -> TakeoffOutcome:
        """Arm and take off to ``altitude_m`` (SITL / the mock only); the event that settles it."""
        if self.runner.supervisor is None:
            now = self.clock()
            return Refused(Request.TAKEOFF, Reason.BUSY, "take-off refused: no vehicle identified yet", now)
        fut = self._waiter(Request.TAKEOFF)
        self.runner.request_takeoff(altitude_m)
        return await self._settled(fut, Request.TAKEOFF, timeout_s, "take off")

    async def wait_until(self, ok: Callable[[Session], bool], timeout_s: float) -> bool:
        """Wait for ``ok(session)``, judged at every supervisor event; False at the timeout or
        when the session has ended."""
        if ok(self):
            return True
        fut: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        entry = (ok, fut)
        self._watchers.append(entry)
        try:
            await asyncio.wait_for(fut, timeout_s)
        except TimeoutError:
            return False
        finally:
            if entry in self._watchers:
                self._watchers.remove(entry)
        return ok(self)

    def set_target(
        self,
        pos_ned_m: Vec3 | None,
        vel_ned_m_s: Vec3 | None = None,
        acc_ned_m_s2: Vec3 | None = None,
        yaw_rad: float | None = None,
        yaw_rate_rad_s: float | None = None,
    ) -> bool:
        """A new target for the live reference now; False if it is malformed (not taken)."""
        assert self.reference is not None, "set_target needs live_reference=True"
        return self.reference.set_target(
            self.clock(), pos_ned_m, vel_ned_m_s, acc_ned_m_s2, yaw_rad, yaw_rate_rad_s=yaw_rate_rad_s
        )

    def say(self, text: str, severity: int = MAV_SEVERITY_WARNING) -> None:
        """A STATUSTEXT to the ground station(s)."""
        self.runner.gcs.say(text, severity)

    # -- view ------------------------------------------------------------------------------
    @property
    def state(self) -> State:
        return self.runner.state

    @property
    def tracking(self) -> bool:
        sup = self.runner.supervisor
        return sup is not None and sup.tracking

    @property
    def autopilot(self) -> Autopilot | None:
        return self.runner.autopilot

    @property
    def position(self) -> PositionSample | None:
        """The latest accepted position sample."""
        return self.runner.loop.sample

    @property
    def attitude_q(self) -> Quat | None:
        """The latest accepted attitude (NED -> FRD)."""
        return self.runner.loop.attitude_q

    @property
    def sigma_m_s2(self) -> Vec3:
        """The ESO's live disturbance estimate (NED, m/s^2; zero before engagement)."""
        return self.runner.loop.sigma_m_s2

    @property
    def messages(self) -> Sequence[str]:
        """Refusals and disengagements as text, in order (for humans)."""
        sup = self.runner.supervisor
        return sup.messages if sup is not None else ()

    @property
    def events(self) -> Sequence[Event]:
        """Every verdict and state change of the supervisor, in order."""
        sup = self.runner.supervisor
        return sup.events if sup is not None else ()

    @property
    def last_stop(self) -> HandedBack | Released | None:
        """The latest event that stopped our stream."""
        for ev in reversed(self.events):
            if isinstance(ev, HandedBack | Released):
                return ev
        return None

    def status(self) -> dict[str, Any]:
        """State, mode, errors and counters, as plain values."""
        r, sup = self.runner, self.runner.supervisor
        c = r.loop.last
        ap = r.autopilot
        ref = self.reference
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
            "reference_age_s": ref.age_s(now) if ref else None,
            "reference_holding": ref.holding if ref else None,
            "messages": list(self.messages),
            "setpoints": r.setpoints,
            "blocked": r.blocked,
            "rejected_samples": r.gate.rejected,
            "clipped_references": ref.clipped if ref else 0,
            "rejected_references": ref.rejected if ref else 0,
            "headroom": r.gcs.headroom,
            "t_s": now,
        }

    # -- internals -------------------------------------------------------------------------
    def _why(self) -> str:
        sup = self.runner.supervisor
        if sup is None:
            return self.runner.open_error or "no vehicle"
        return sup.messages[-1] if sup.messages else (sup.reason or sup.state.value)

    def _waiter(self, request: Request) -> asyncio.Future[Any]:
        fut: asyncio.Future[Any] = asyncio.get_running_loop().create_future()
        self._waiters.append((request, fut))
        return fut

    async def _settled(
        self, fut: asyncio.Future[Any], request: Request, timeout_s: float | None, what: str
    ) -> Any:
        if not self._running and not fut.done():
            self._resolve(
                request, Refused(request, Reason.STOPPED, "the session is not running", self.clock())
            )
        try:
            return await asyncio.wait_for(asyncio.shield(fut), timeout_s)
        except TimeoutError:
            self._waiters = [(r, f) for r, f in self._waiters if f is not fut]
            text = f"cannot {what} within {timeout_s:g} s ({self.state.value}: {self._why()})"
            return Refused(request, Reason.TIMEOUT, text, self.clock())

    def _resolve(self, request: Request | None, outcome: Event) -> None:
        """Settle the waiting requests of kind ``request`` (None: all) with ``outcome`` (a
        refusal is re-addressed to each request it ends)."""
        keep: list[tuple[Request, asyncio.Future[Any]]] = []
        for r, fut in self._waiters:
            if fut.done():
                continue
            if request is not None and r is not request:
                keep.append((r, fut))
                continue
            if isinstance(outcome, Refused) and outcome.request is not r:
                outcome = Refused(r, outcome.reason, outcome.text, outcome.t_s)
            fut.set_result(outcome)
        self._waiters = keep

    def _on_event(self, ev: Event) -> None:
        if isinstance(ev, Refused):
            self._resolve(ev.request, ev)
        elif isinstance(ev, Engaged):
            self._resolve(Request.ENGAGE, ev)
        elif isinstance(ev, TookOff):
            self._resolve(Request.TAKEOFF, ev)
        elif isinstance(ev, HandedBack | Released):
            self._resolve(None, Refused(Request.ENGAGE, ev.reason, ev.text, ev.t_s))
        elif isinstance(ev, Transition) and ev.new in _ENDED:
            self._resolve(None, Refused(Request.ENGAGE, Reason.STOPPED, ev.text or ev.new.value, ev.t_s))
        self._wake()

    def _wake(self) -> None:
        for ok, fut in self._watchers:
            if not fut.done() and (not self._running or ok(self)):
                fut.set_result(None)
