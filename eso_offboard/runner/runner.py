"""The live runner: link + supervisor + control loop on one asyncio event loop.

The runner decides nothing: it pumps events from the link into the gate, the loop and the
supervisor, and carries out the supervisor's actions.

Timing: the fixed-rate timer is scheduled on the event loop at absolute deadlines ``t0 + k T``;
every piece of state is touched on the loop thread only. A timer tick runs the supervisor's
timeouts and sends a setpoint from the state predicted to now. A fresh ``LOCAL_POSITION_NED`` is
handled inside the datagram callback: gate, setpoint, send, then the ESO update, before the
callback returns, so its latency does not wait for the timer. Nothing in either path blocks.

Every time comes from the running event loop's clock (:mod:`eso_offboard.clock`): the
monotonic clock in flight, simulated time in lockstep with the mock; wall time only names the
record folder.
"""

from __future__ import annotations

import asyncio
import dataclasses
import gc
import logging
import math
import os
import signal
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

from eso_offboard.autopilot import Autopilot, CommandResult, UnsupportedAutopilot, autopilot_for
from eso_offboard.clock import now_s
from eso_offboard.config import Config
from eso_offboard.core.attitude import yaw_from_quat
from eso_offboard.core.attitude_shaping import ARDUPILOT_PARAMS as SHAPING_PARAMS
from eso_offboard.core.fence import FencedTrajectory
from eso_offboard.core.loop import Setpoint
from eso_offboard.core.reference import ReferenceShaper
from eso_offboard.factory import build_trajectory
from eso_offboard.link.protocol import Link
from eso_offboard.runner.assemble import build_attitude_gate, build_gate, build_live_loop, build_supervisor
from eso_offboard.runner.record import StateRecord
from eso_offboard.runner.supervisor import Action, ActionKind, Event, State, Supervisor
from eso_offboard.runner.telemetry import (
    MAV_SEVERITY_INFO,
    MAV_SEVERITY_WARNING,
    GroundStation,
    StatusLine,
    format_status,
)
from eso_offboard.samples import AttitudeSample, ModeSample, PositionSample, Verdict

log = logging.getLogger(__name__)
# an explicit refusal of a hand-back (not a missing answer: the command may have gone through)
_REFUSED = (
    CommandResult.TEMPORARILY_REJECTED, CommandResult.DENIED, CommandResult.UNSUPPORTED, CommandResult.FAILED
)  # fmt: skip

EXIT_OK, EXIT_ERROR, EXIT_NO_VEHICLE, EXIT_REFUSED, EXIT_DISENGAGED = 0, 1, 2, 3, 4
STALL_S = 0.05  # a timer tick this late after the previous one: our own stall


class FixedRateTimer:
    """Calls ``post()`` on ``loop`` at ``t0 + k * period_s`` of the loop's clock, skipping
    deadlines already missed by more than a period (counted in :attr:`missed`)."""

    def __init__(self, loop: asyncio.AbstractEventLoop, period_s: float, post: Callable[[], None]) -> None:
        self.loop, self.period_s, self.post = loop, period_s, post
        self.missed = 0
        self._t0 = 0.0
        self._k = 0
        self._handle: asyncio.TimerHandle | None = None

    def start(self) -> None:
        self._t0 = self.loop.time()
        self._schedule()

    def stop(self) -> None:
        if self._handle is not None:
            self._handle.cancel()
            self._handle = None

    def _schedule(self) -> None:
        self._k += 1
        late = self.loop.time() - (self._t0 + self._k * self.period_s)
        if late > self.period_s:
            skipped = int(late / self.period_s)
            self.missed += skipped
            self._k += skipped
        self._handle = self.loop.call_at(self._t0 + self._k * self.period_s, self._fire)

    def _fire(self) -> None:
        self._schedule()
        self.post()


def set_realtime(priority: int) -> None:
    """Give the calling thread SCHED_FIFO ``priority`` (0: leave it alone). Needs CAP_SYS_NICE
    (root, or ``setcap cap_sys_nice+ep`` on the interpreter); without it a warning, no failure."""
    if priority <= 0:
        return
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError) as exc:
        log.warning("realtime priority %d not granted (%s): running with normal scheduling", priority, exc)


class Runner:
    """One flight: connect, supervise, control, hand back. ``await run()`` returns an exit code.

    ``link`` implements :class:`~eso_offboard.link.protocol.Link`. ``setpoint = "attitude"`` flies
    our controller; ``"position"`` streams the reference as SET_POSITION_TARGET_LOCAL_NED for the
    autopilot's own cascade (the baseline). ``track_gate(now)``: tracking starts only once it is
    true (e.g. to align a disturbance's phase in simulation). ``reference``: a live reference
    (:class:`~eso_offboard.core.reference.ReferenceShaper`) is flown instead of the configured
    trajectory, for as long as it keeps coming (``reference.timeout_s``), with no end time.
    ``gcs_sink``: where the ground-station messages go (default ``link``; the proxy adds its
    planners). ``on_event``: called with each supervisor
    :data:`~eso_offboard.runner.supervisor.Event` as it happens.
    """

    def __init__(
        self,
        cfg: Config,
        link: Link,
        *,
        record_dir: Path | None = None,
        status: StatusLine | None = None,
        setpoint: str = "attitude",
        autopilot: str | None = None,
        install_signals: bool = False,
        exit_on_disengage: bool = True,
        vehicle_timeout_s: float = 10.0,
        track_gate: Callable[[float], bool] | None = None,
        on_open: Callable[[str], None] | None = None,
        reference: ReferenceShaper | None = None,
        gcs_sink: Any = None,
        on_event: Callable[[Event], None] | None = None,
    ) -> None:
        if setpoint not in ("attitude", "position"):
            raise ValueError(f"setpoint must be 'attitude' or 'position', got {setpoint!r}")
        self.cfg, self.rcfg, self.link = cfg, cfg.runner, link
        self.clock: Callable[[], float] = now_s  # the running loop's (eso_offboard.clock); bound in run()
        self.setpoint = setpoint
        self.autopilot_name = autopilot
        self.install_signals = install_signals
        self.exit_on_disengage = exit_on_disengage
        self.vehicle_timeout_s = vehicle_timeout_s
        self.track_gate = track_gate
        self.on_open = on_open
        self.reference = reference
        self.on_event = on_event
        self.open_error = ""  # why the link could not be opened
        self.status = status or StatusLine(enabled=False)
        self.loop = build_live_loop(cfg)
        if setpoint == "position" and self.loop.config.time_scaling:
            # the autopilot's own cascade flies the reference: our budget does not time it
            self.loop.config = dataclasses.replace(self.loop.config, time_scaling=False)
        self.gate = build_gate(cfg)
        self.attitude_gate = build_attitude_gate(cfg)
        self.trajectory = build_trajectory(cfg)
        self.gcs = GroundStation(
            gcs_sink if gcs_sink is not None else link,
            self.rcfg.gcs_rate_hz,
            self.loop.limits,
            cfg.vehicle.mass_kg,
            cfg.vehicle.gravity_m_s2,
        )
        self.autopilot: Autopilot | None = None
        self.supervisor: Supervisor | None = None
        self.record = StateRecord(record_dir / "states.csv") if record_dir else None
        self.exit_code: int | None = None
        self.finished_s: float | None = None  # the clock when run() returned
        self.timer_ticks: deque[float] = deque(maxlen=100_000)  # loop-side time of each timer tick
        self.sample_ticks = 0
        self.stalls = 0  # stalls of this process (timer ticks skipped until the sockets are read)
        self._io_wait = False
        self.setpoints = 0  # sent
        self.blocked = 0  # refused by the link's guard
        self.handback_failed = False
        self._stopped_idle = False
        self._yaw = 0.0
        self._done: asyncio.Future[int] | None = None
        self._tasks: set[asyncio.Task[Any]] = set()
        self._last_status_s = -math.inf
        self._messages_said = 0
        self._transitions_said = 0
        self._timer: FixedRateTimer | None = None
        # the vehicle's checked parameters (Autopilot.param_names) as last reported; checked
        # again at every report once the start-up reads are done (_params_live)
        self.param_values: dict[str, float | None] = {}
        self._params_live = False
        # Disengaged after a fault with exit_on_disengage off, the run waits for a re-engage
        # request (SIGUSR1); with this set (run --duration: the tracking time) it waits no longer
        # than the flight would have lasted: until this long after tracking began, or after the
        # fault if it never tracked, then ends with EXIT_DISENGAGED
        self.disengaged_limit_s: float | None = None
        # Message ids the autopilot is asked to stop on this link at start-up (interval -1): the
        # default streams nobody reads here, on a link with a rate budget
        # (eso_offboard.link.budget.stop_streams; set by `run` and the API, never by the proxy,
        # whose planners read the vehicle's telemetry); ``streams_stopped``: those it accepted
        self.stop_streams: tuple[int, ...] = ()
        self.streams_stopped: list[int] = []
        self._track_began_s: float | None = None
        self._disengaged_until_s: float | None = None

    # -- public ----------------------------------------------------------------------------
    def request_stop(self, reason: str) -> None:
        sup = self.supervisor
        if sup is None:
            self._finish(EXIT_OK)
            return
        self._stopped_idle = sup.state is State.IDLE  # stopped while disengaged after a fault
        self._execute(sup.request_stop(self.clock(), reason))

    def request_engage(self) -> None:
        if self.supervisor is not None:
            self._execute(self.supervisor.request_engage(self.clock()))

    def execute(self, actions: list[Action]) -> None:
        """Carry out supervisor actions decided outside the runner's own events (the proxy)."""
        self._execute(actions)

    def request_takeoff(self, altitude_m: float) -> None:
        """Arm and take off to ``altitude_m`` (SITL / the mock only), see the supervisor."""
        if self.supervisor is not None:
            self._execute(self.supervisor.request_takeoff(self.clock(), altitude_m))

    def reference_at(self, now_s: float) -> tuple[float, float, float] | None:
        """The reference position the controller aims at for ``now_s`` (None before streaming)."""
        ref = self.loop.reference(now_s)
        return None if ref is None else ref.pos_ned_m

    @property
    def state(self) -> State:
        return self.supervisor.state if self.supervisor else State.WAIT_VEHICLE

    async def run(self) -> int:
        loop = asyncio.get_running_loop()
        self.clock = loop.time  # the same clock as now_s, without looking the loop up each time
        self._done = loop.create_future()
        link = self.link
        link.on_heartbeat = self._on_heartbeat
        link.on_position = self._on_position
        link.on_attitude = self._on_attitude
        link.on_alive = self._on_alive
        link.on_other_sender = self._on_other_sender
        link.on_param_value = self._on_param_value  # type: ignore[attr-defined]
        link.on_statustext = lambda text, t: log.info("vehicle: %s", text)
        signals = (signal.SIGINT, signal.SIGTERM) if self.install_signals else ()
        try:
            try:
                await link.open()
            except OSError as exc:
                self.open_error = f"cannot open {link.endpoint}: {exc.strerror or exc}"
                log.error("%s", self.open_error)
                return EXIT_NO_VEHICLE
            if self.on_open is not None:
                self.on_open(link.local_url)
            for sig in signals:
                loop.add_signal_handler(sig, self.request_stop, sig.name)
            if self.install_signals:
                loop.add_signal_handler(signal.SIGUSR1, self.request_engage)
            waiting = loop.create_task(link.wait_vehicle(self.vehicle_timeout_s))
            await asyncio.wait((waiting, self._done), return_when=asyncio.FIRST_COMPLETED)
            if self._done.done():  # stopped (signal) before a vehicle appeared
                waiting.cancel()
                return self._done.result()
            if not waiting.result():
                refused = getattr(link, "identify_error", None)
                if refused:
                    self.open_error = refused
                    log.error("%s", refused)
                    return EXIT_REFUSED
                log.error("no vehicle heartbeat on %s within %g s", link.endpoint, self.vehicle_timeout_s)
                return EXIT_NO_VEHICLE
            if not self._setup_supervisor():
                return EXIT_REFUSED
            # Everything allocated so far (pymavlink's dialect tables, numpy, ...) is permanent:
            # move it out of the collector's reach so a full collection cannot stall a tick.
            gc.collect()
            gc.freeze()
            set_realtime(self.rcfg.realtime_priority)  # the event-loop thread, which runs the timer
            self._timer = FixedRateTimer(loop, 1.0 / self.rcfg.rate_hz, self._on_timer)
            self._timer.start()
            self._spawn(self._startup())
            code = await self._done
            await self._drain()
            if code == EXIT_OK and self.handback_failed:
                code = self.exit_code = EXIT_ERROR
            return code
        finally:
            if self._timer is not None:
                self._timer.stop()
            for sig in (*signals, *((signal.SIGUSR1,) if self.install_signals else ())):
                loop.remove_signal_handler(sig)
            for t in self._tasks:
                t.cancel()
            link.close()
            if self.record is not None:
                self.record.close()
            self.status.end()
            self.finished_s = self.clock()

    # -- setup -----------------------------------------------------------------------------
    def _setup_supervisor(self) -> bool:
        try:
            detected = autopilot_for(self.link.autopilot)
        except UnsupportedAutopilot as exc:
            log.error("%s", exc)
            return False
        if self.autopilot_name is not None and self.autopilot_name != detected.name:
            log.error(
                "configured autopilot %r but the vehicle reports %r", self.autopilot_name, detected.name
            )
            return False
        self.autopilot = detected
        self.supervisor = build_supervisor(
            self.cfg,
            detected,
            self.track_gate,
            live_reference=self.reference is not None,
            on_event=self.on_event,
        )
        if self.link.last_heartbeat is not None and self.link.last_heartbeat_s is not None:
            self.supervisor.on_heartbeat(self.link.last_heartbeat, self.link.last_heartbeat_s)
        return True

    async def _startup(self) -> None:
        link, ap, sup = self.link, self.autopilot, self.supervisor
        assert ap is not None and sup is not None
        for msg_id in self.stop_streams:
            result = await link.set_message_interval(msg_id, 0.0)  # interval -1: stop it
            if result is CommandResult.ACCEPTED:
                self.streams_stopped.append(msg_id)
            elif result is CommandResult.NO_ANSWER:  # no autopilot answers: ask no further
                break
        if self.stop_streams:
            log.info(
                "asked the autopilot to stop %d of %d default streams we do not read on this link (%s)",
                len(self.streams_stopped),
                len(self.stop_streams),
                ", ".join(map(str, self.streams_stopped)) or "none accepted",
            )
        await link.set_message_interval(32, self.rcfg.position_rate_hz)  # LOCAL_POSITION_NED
        await link.set_message_interval(31, self.rcfg.attitude_rate_hz)  # ATTITUDE_QUATERNION
        if ap.rc_report_rate_hz > 0.0:  # the RC state the hand-back's hold mode is chosen from
            await link.set_message_interval(65, ap.rc_report_rate_hz)  # RC_CHANNELS
            await link.set_message_interval(1, ap.rc_report_rate_hz)  # SYS_STATUS
        values = self.param_values  # a report that came meanwhile (on_param_value) is newer
        for name in ap.param_names:
            value = await link.read_param(name)
            if value is not None or name not in values:
                values[name] = value
        check = ap.check_params(dict(values))
        self._params_live = True
        for note in check.notes:
            log.info("vehicle parameter: %s", note)
        hover = self.cfg.vehicle.hover_thrust
        if check.hover_thrust is not None and abs(check.hover_thrust - hover) > 0.05:
            log.warning(
                "vehicle hover thrust %.2f differs from vehicle.hover_thrust %.2f in the config "
                "(loop.hover_thrust_tau_s learns the difference; calibrate the config)",
                check.hover_thrust,
                hover,
            )
        if check.angle_boost is not None:
            self.loop.set_angle_boost(check.angle_boost)
        self.loop.set_attitude_shaping(check.shaping)  # None: the autopilot shapes none we model
        if self.loop.shaping is not None:
            tc = self.loop.shaping.params.input_tc_s
            log.info("predicting over the vehicle's attitude shaping (ATC_INPUT_TC %.3f s)", tc)
        self._execute(sup.on_params(check, self.clock()))

    # -- events (event-loop thread) --------------------------------------------------------
    def _on_alive(self, t_s: float) -> None:
        if self.supervisor is not None:
            self.supervisor.on_alive(t_s)

    def _on_heartbeat(self, mode: ModeSample, t_s: float) -> None:
        if self.supervisor is not None:
            self._execute(self.supervisor.on_heartbeat(mode, t_s))

    def _on_param_value(self, name: str, value: float, t_s: float) -> None:
        """The vehicle reported a parameter (PARAM_VALUE: our read, or anyone's PARAM_SET): a
        checked one is checked again, so a change that removes a precondition (the offboard-loss
        failsafe, say) hands back at once, whoever made it."""
        ap, sup = self.autopilot, self.supervisor
        if ap is None or sup is None or name not in ap.param_names:
            return
        old = self.param_values.get(name)
        self.param_values[name] = value
        if not self._params_live:
            return  # the start-up check reads it
        if old != value:
            was = "?" if old is None else f"{old:g}"
            log.warning("vehicle parameter %s changed: %s -> %g", name, was, value)
        check = ap.check_params(dict(self.param_values))
        if old != value and name in SHAPING_PARAMS:  # the model of the vehicle's shaping follows
            self.loop.set_attitude_shaping(check.shaping)
        self._execute(sup.on_params(check, t_s))

    def _on_other_sender(self, who: str, t_s: float) -> None:
        if self.supervisor is not None:
            self._execute(self.supervisor.on_other_sender(who, t_s))

    def _on_attitude(self, s: AttitudeSample, t_s: float) -> None:
        if self.attitude_gate.check(s, t_s).accepted:
            self.loop.on_attitude(s.q_wxyz, t_s)

    def _on_position(self, s: PositionSample, t_s: float) -> None:
        sup = self.supervisor
        if sup is None:
            return
        verdict = self.gate.check(s, t_s, heartbeat_s=self.link.last_heartbeat_s)
        if not verdict.accepted:
            return
        try:
            if self.reference is not None:
                self.reference.advance(t_s)
            self.loop.set_clock_offset(self.link.clock_offset_s, self.link.clock_offset_error_s)
            sp = self.loop.on_sample(s, t_s, restart=verdict.restarts, defer_observer=True)
            self._execute(sup.on_position(s, self.loop.sample_t_s, reboot=verdict is Verdict.REBOOT))
            if self.rcfg.send_on_sample:
                self.sample_ticks += 1
                self._send(sp, "sample")
            self.loop.update_observer()  # after the setpoint left: off the latency path
        except Exception as exc:
            self._fail(exc)

    def _on_timer(self) -> None:
        now = self.clock()
        last = self.timer_ticks[-1] if self.timer_ticks else now
        self.timer_ticks.append(now)
        sup = self.supervisor
        if sup is None or (self._done is not None and self._done.done()):
            return
        if now - last > STALL_S:
            # This process did not run for a while (a VM pause, a long collection, a blocked
            # loop): the vehicle's samples of that time wait in the socket, and the event loop
            # reads them only after the ticks queued meanwhile. Judging staleness before then
            # would blame the vehicle for our stall: wait until the loop has polled its sockets.
            self.stalls += 1
            self._io_wait = True
            aio = asyncio.get_running_loop()
            aio.call_soon(aio.call_soon, self._io_polled)  # two hops: after the next poll's callbacks
        if self._io_wait:
            return
        try:
            if self.reference is not None:
                self.reference.advance(now)
                sup.on_reference(self.reference.updated_s)
            self._execute(sup.tick(now))
            self._send(self.loop.on_timer(now), "timer")
            self._show(now)
        except Exception as exc:
            self._fail(exc)
            return
        self._bound_disengaged(now)
        if sup.state is State.DONE and not self._pending_handback():
            self._finish(EXIT_DISENGAGED if self._stopped_idle else EXIT_OK)
        elif sup.state is State.REFUSED:
            self._finish(EXIT_REFUSED)
        elif sup.state is State.IDLE and self.exit_on_disengage and not self._pending_handback():
            self._finish(EXIT_DISENGAGED)

    def _bound_disengaged(self, now: float) -> None:
        """End a run left disengaged (after a fault, or the vehicle lost) once
        :attr:`disengaged_limit_s` says the flight would have been over."""
        sup, limit = self.supervisor, self.disengaged_limit_s
        if sup is None or limit is None or self.exit_on_disengage:
            return
        if sup.state not in (State.IDLE, State.WAIT_VEHICLE):
            self._disengaged_until_s = None
            return
        if self._disengaged_until_s is None:
            began, self._track_began_s = self._track_began_s, None
            self._disengaged_until_s = began + limit if began is not None else now + limit
        if now >= self._disengaged_until_s and not self._pending_handback():
            self._stopped_idle = True
            log.warning("still disengaged when the flight would have ended (--duration): stopping")
            self._execute(sup.request_stop(now, "disengaged until the end of the flight's duration"))

    def _io_polled(self) -> None:
        self._io_wait = False

    def _fail(self, exc: Exception) -> None:
        """Hand back on any doubt: a bug in a tick stops the flight, it does not fly on."""
        log.exception("control tick failed")
        if self.supervisor is not None:
            self._execute(self.supervisor.request_stop(self.clock(), f"exception: {exc!r}"))
        self._finish(EXIT_ERROR)

    # -- output ----------------------------------------------------------------------------
    def _send(self, sp: Setpoint, tick: str) -> None:
        sup = self.supervisor
        if not sp.valid or sup is None or not sup.streaming:
            return
        if self.setpoint == "attitude":
            sent = self.link.send_attitude_target(sp.q_wxyz, sp.thrust)
        else:
            r = sp.ref
            assert r is not None
            sent = self.link.send_position_target(
                r.pos_ned_m, r.vel_ned_m_s, r.acc_ned_m_s2, self.loop.yaw_rad + r.yaw_rad
            )
        if sent:
            self.setpoints += 1
        else:
            self.blocked += 1
        if self.record is not None:
            self.record.write(tick, sup.state.value, sp)

    def _show(self, now: float) -> None:
        sup = self.supervisor
        assert sup is not None
        # telemetry of our own setpoints only: after a hand-back the loop's last one is stale, and
        # the observer, fed forces nobody applies, would report a disturbance that is not there
        sp = self.loop.last if sup.streaming else None
        self.gcs.tick(now, sp, self.loop.time_rate if self.loop.time_scale is not None else None)
        while self._transitions_said < len(sup.transitions):
            self.gcs.say(sup.transitions[self._transitions_said], MAV_SEVERITY_INFO)
            self._transitions_said += 1
        while self._messages_said < len(sup.messages):
            self.gcs.say(sup.messages[self._messages_said], MAV_SEVERITY_WARNING)
            self._messages_said += 1
        if self.status.enabled and now - self._last_status_s >= 0.2:
            self._last_status_s = now
            ap = self.autopilot
            mode = ap.mode_name(sup.mode.custom_mode) if sup.mode and ap else "?"
            c = self.loop.last
            err_m = math.dist(c.pos_ned_m, c.ref.pos_ned_m) if c and c.ref else math.nan
            self.status.show(
                format_status(
                    sup.state.value,
                    mode,
                    sup.track_time_s(now),
                    err_m,
                    self.loop.sigma_m_s2,
                    self.setpoints,
                    self.gate.rejected,
                    self.blocked,
                    self.loop.clipped,
                )
            )

    # -- actions ---------------------------------------------------------------------------
    def _execute(self, actions: list[Action]) -> None:
        for a in actions:
            kind = a.kind
            if kind is ActionKind.RESET_OBSERVER:
                log.warning("observer reset: %s", a.reason)
                self.loop.reset()
                self.gate.reset()
                self.attitude_gate.reset()
            elif kind is ActionKind.START_ESTIMATION:
                self.loop.start_estimation()
            elif kind is ActionKind.HOLD:
                assert a.pos_ned_m is not None
                q = self.loop.attitude_q
                self._yaw = yaw_from_quat(q) if q is not None else 0.0
                self.loop.hold(a.pos_ned_m, self._yaw, self.supervisor.fence if self.supervisor else None)
            elif kind is ActionKind.TRACK:
                assert a.pos_ned_m is not None
                self._track(a.pos_ned_m)
            elif kind is ActionKind.ENGAGE:
                self._spawn(self._engage())
            elif kind is ActionKind.HANDBACK:
                log.info("handing back (%s): %s", a.handback, a.reason)
                self._log_thrust_scale()
                self._spawn(self._handback(a.handback), handback=True)
            elif kind is ActionKind.TAKEOFF:
                self._spawn(self._takeoff(a.altitude_m))

    def _log_thrust_scale(self) -> None:
        k, m = self.loop.thrust_scale, self.loop.thrust_model
        if k != 1.0:
            log.info(
                "learned thrust scale %.3f: the vehicle hovers near thrust %.3f (vehicle.hover_thrust %.3f)",
                k,
                m.curve_inverse(m.curve(m.hover_thrust) / k),
                m.hover_thrust,
            )

    def _track(self, start_ned_m: tuple[float, float, float]) -> None:
        now = self.clock()
        self._track_began_s = now
        sup = self.supervisor
        assert sup is not None
        fence = sup.fence
        ref = self.reference
        if ref is not None:  # the live reference starts at rest where we hover
            ref.start(start_ned_m, now, self._yaw, fence=fence)
            self.loop.follow(ref, fence)
            log.info("tracking the live reference from %s", start_ned_m)
            return
        self.loop.track(self.trajectory, start_ned_m, now, self._yaw, fence=fence)
        log.info("tracking %s from %s for %.1f s", self.cfg.trajectory.kind, start_ned_m, sup.duration_s)
        if fence is not None and self.loop.trajectory is not None:
            leaves = FencedTrajectory(self.loop.trajectory, fence).leaves(now, now + sup.duration_s)
            if leaves is not None:
                text = (
                    f"the {self.cfg.trajectory.kind} leaves limits.fence after {leaves - now:.1f} s: clipped"
                )
                log.warning(text)
                self.gcs.say(text, MAV_SEVERITY_WARNING)

    def _spawn(self, coro: Any, handback: bool = False) -> None:
        task = asyncio.get_running_loop().create_task(coro)
        task.handback = handback  # type: ignore[attr-defined]
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    def _pending_handback(self) -> bool:
        return any(getattr(t, "handback", False) and not t.done() for t in self._tasks)

    async def _engage(self) -> None:
        assert self.autopilot is not None and self.supervisor is not None
        result = await self.link.engage(self.autopilot)
        self._execute(self.supervisor.on_engage_result(result, self.clock()))

    async def _handback(self, kind: str) -> None:
        assert self.autopilot is not None
        mode, why = self.autopilot.handback_choice(kind, getattr(self.link, "rc", None), self.clock())
        log.info("hand-back to %s: %s", mode, why)
        self.gcs.say(f"hand-back to {mode}: {why}", MAV_SEVERITY_INFO)
        result = await self.link.handback(self.autopilot, kind)
        fallback = self.autopilot.handback_fallback() if kind != "land" else None
        if result in _REFUSED and fallback is not None:  # e.g. BRAKE without a position
            text = f"hand-back to {mode} refused ({result.name}): {fallback} instead"
            log.warning("%s", text)
            self.gcs.say(text, MAV_SEVERITY_WARNING)
            kind, result = fallback, await self.link.handback(self.autopilot, fallback)
        if not result.accepted:
            self.handback_failed = True
            log.error(
                "hand-back (%s) not acknowledged (%s): the vehicle falls back to its offboard-loss action",
                kind,
                result.name,
            )

    async def _takeoff(self, altitude_m: float | None = None) -> None:
        assert self.autopilot is not None and self.supervisor is not None
        alt = self.supervisor.cfg.takeoff_alt_m if altitude_m is None else altitude_m
        result, detail = await self.link.takeoff(self.autopilot, alt)
        if result is not CommandResult.ACCEPTED:
            self._execute(self.supervisor.on_takeoff_failed(detail, self.clock()))

    def _finish(self, code: int) -> None:
        if self._done is not None and not self._done.done():
            self.exit_code = code
            self._done.set_result(code)

    async def _drain(self) -> None:
        """Let a pending hand-back finish (bounded: exit within 1 s)."""
        pending = [t for t in self._tasks if not t.done()]
        if pending:
            await asyncio.wait(pending, timeout=0.7)
