"""The live runner: link + supervisor + control loop on one asyncio event loop.

Timing (QUALITY.md S2/S3): a small thread keeps the fixed-rate clock (absolute deadlines
``t0 + k T`` slept with ``time.sleep``, which is finer than the event loop's millisecond
timeouts) and posts each tick to the loop with ``call_soon_threadsafe``; every piece of state is
touched on the loop thread only. A timer tick runs the supervisor's timeouts and sends a
setpoint from the state predicted to now. A fresh ``LOCAL_POSITION_NED`` is handled inside the
datagram callback: gate, ESO update, setpoint, send, before the callback returns, so its latency
does not wait for the timer. Nothing in either path blocks.

Every timeout reads the injected monotonic clock (``time.monotonic`` by default, QUALITY.md R13);
wall time only names the record folder and stamps tlog frames.
"""

from __future__ import annotations

import asyncio
import dataclasses
import gc
import logging
import math
import os
import signal
import threading
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

from eso_offboard.config import Config
from eso_offboard.core.attitude import yaw_from_quat
from eso_offboard.core.trajectories import trajectory_from_config
from eso_offboard.core.vec3 import Vec3
from eso_offboard.runner.adapters import ArduPilotAdapter, Px4Adapter, adapter_for
from eso_offboard.runner.build import control_loop
from eso_offboard.runner.record import StateRecord
from eso_offboard.runner.status import StatusLine, format_status
from eso_offboard.runner.supervisor import Action, ActionKind, State, Supervisor, SupervisorConfig
from eso_offboard.samples import AttitudeSample, ModeSample, PositionSample, SampleGate, Verdict

log = logging.getLogger(__name__)

EXIT_OK, EXIT_ERROR, EXIT_NO_VEHICLE, EXIT_REFUSED, EXIT_DISENGAGED = 0, 1, 2, 3, 4


class FixedRateTimer:
    """Calls ``post(k)`` on the event loop at ``t0 + k * period_s`` (skipping missed deadlines)."""

    def __init__(
        self, loop: asyncio.AbstractEventLoop, period_s: float, post: Callable[[], None], priority: int = 0
    ) -> None:
        self.loop, self.period_s, self.post, self.priority = loop, period_s, post, priority
        self.missed = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="eso-timer", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()

    def _run(self) -> None:
        set_realtime(self.priority)
        period = self.period_s
        t0 = time.monotonic()
        k = 0
        while not self._stop.is_set():
            k += 1
            deadline = t0 + k * period
            delay = deadline - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            elif -delay > period:
                skipped = int(-delay / period)
                self.missed += skipped
                k += skipped
            try:
                self.loop.call_soon_threadsafe(self.post)
            except RuntimeError:  # loop closed
                return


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

    ``link`` is a :class:`eso_offboard.link.mavlink.VehicleLink` (or the MAVSDK backend with the
    same surface). ``setpoint = "attitude"`` flies our controller; ``"position"`` streams the
    reference as SET_POSITION_TARGET_LOCAL_NED for the autopilot's own cascade (the baseline).
    """

    def __init__(
        self,
        cfg: Config,
        link: Any,
        *,
        clock: Callable[[], float] = time.monotonic,
        record_dir: Path | None = None,
        status: StatusLine | None = None,
        setpoint: str = "attitude",
        autopilot: str | None = None,
        install_signals: bool = False,
        exit_on_disengage: bool = True,
        vehicle_timeout_s: float = 10.0,
        track_gate: Callable[[float], bool] | None = None,
    ) -> None:
        if setpoint not in ("attitude", "position"):
            raise ValueError(f"setpoint must be 'attitude' or 'position', got {setpoint!r}")
        self.cfg, self.rcfg, self.link, self.clock = cfg, cfg.runner, link, clock
        self.setpoint = setpoint
        self.autopilot = autopilot
        self.install_signals = install_signals
        self.exit_on_disengage = exit_on_disengage
        self.vehicle_timeout_s = vehicle_timeout_s
        self.status = status or StatusLine(enabled=False)
        self.control = control_loop(cfg)
        self.trajectory = trajectory_from_config(cfg.trajectory)
        self.gate = SampleGate()
        self.adapter: Px4Adapter | ArduPilotAdapter | None = None
        self.supervisor: Supervisor | None = None
        self.record = StateRecord(record_dir / "states.csv") if record_dir else None
        self.exit_code: int | None = None
        self.finished_s: float | None = None  # monotonic time run() returned
        self.timer_ticks: deque[float] = deque(maxlen=100_000)  # loop-side time of each timer tick
        self.sample_ticks = 0
        self.setpoints = 0
        self.handback_requests = 0
        self.engage_requests = 0
        self._engaged_t0: float | None = None
        self._traj_t0: float | None = None  # when the trajectory clock started (runner time)
        self._hold_pos: Vec3 | None = None
        self.track_gate = track_gate
        r = cfg.runner
        self.duration_s = r.duration_s if r.duration_s > 0 else self.trajectory.duration_s + 0.5 * r.ramp_s
        self._yaw = 0.0
        self._done: asyncio.Future[int] | None = None
        self._tasks: set[asyncio.Task[Any]] = set()
        self._last_gcs_s = -math.inf
        self._last_status_s = -math.inf
        self._timer: FixedRateTimer | None = None

    # -- public ----------------------------------------------------------------------------
    def request_stop(self, reason: str) -> None:
        if self.supervisor is None:
            self._finish(EXIT_OK)
            return
        self._execute(self.supervisor.request_stop(self.clock(), reason))

    def request_engage(self) -> None:
        if self.supervisor is not None:
            self._execute(self.supervisor.request_engage(self.clock()))

    def reference_at(self, now_s: float) -> Vec3 | None:
        """The reference position the controller aims at for ``now_s`` (None before streaming)."""
        if self.control.trajectory is None:
            return None
        return self.control.reference(now_s).pos_ned_m

    @property
    def state(self) -> State:
        return self.supervisor.state if self.supervisor else State.WAIT_VEHICLE

    async def run(self) -> int:
        loop = asyncio.get_running_loop()
        self._done = loop.create_future()
        link = self.link
        link.on_heartbeat = self._on_heartbeat
        link.on_position = self._on_position
        link.on_attitude = self._on_attitude
        link.on_statustext = lambda text, t: log.info("vehicle: %s", text)
        signals = (signal.SIGINT, signal.SIGTERM) if self.install_signals else ()
        try:
            await link.open()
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
                log.error("no vehicle heartbeat on %s within %g s", link.endpoint, self.vehicle_timeout_s)
                return EXIT_NO_VEHICLE
            self._setup_supervisor()
            # Everything allocated so far (pymavlink's dialect tables, numpy, ...) is permanent:
            # move it out of the collector's reach so a full collection cannot stall a tick.
            gc.collect()
            gc.freeze()
            set_realtime(self.rcfg.realtime_priority)  # the event-loop thread
            self._timer = FixedRateTimer(
                loop,
                1.0 / self.rcfg.rate_hz,
                self._on_timer,
                self.rcfg.realtime_priority + 1 if self.rcfg.realtime_priority > 0 else 0,
            )
            self._timer.start()
            self._spawn(self._startup())
            code = await self._done
            await self._drain()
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
    def _setup_supervisor(self) -> None:
        detected = adapter_for(self.link.autopilot)
        if self.autopilot is not None and self.autopilot != detected.name:
            raise RuntimeError(
                f"configured autopilot {self.autopilot!r} but the vehicle reports {detected.name!r}"
            )
        self.adapter = detected
        r = self.rcfg
        self.supervisor = Supervisor(
            detected,
            SupervisorConfig(
                auto_engage=r.engage == "auto",
                auto_arm=r.auto_arm,
                takeoff_alt_m=r.takeoff_alt_m,
                prestream_s=r.prestream_s,
                stale_s=r.stale_s,
                heartbeat_lost_s=r.heartbeat_lost_s,
                precondition_timeout_s=r.precondition_timeout_s,
            ),
        )
        if self.link.last_heartbeat is not None:
            self.supervisor.on_heartbeat(self.link.last_heartbeat, self.link.last_heartbeat_s)

    async def _startup(self) -> None:
        link, adapter, sup = self.link, self.adapter, self.supervisor
        assert adapter is not None and sup is not None
        await link.set_message_interval(32, self.rcfg.position_rate_hz)  # LOCAL_POSITION_NED
        await link.set_message_interval(31, self.rcfg.attitude_rate_hz)  # ATTITUDE_QUATERNION
        values = {name: await link.read_param(name) for name in adapter.param_names}
        check = adapter.check_params(values, self.rcfg.heartbeat_lost_s)
        for note in check.notes:
            log.info("vehicle parameter: %s", note)
        if check.hover_thrust is not None and abs(check.hover_thrust - self.cfg.vehicle.hover_thrust) > 0.05:
            log.warning(
                "vehicle hover thrust %.2f differs from vehicle.hover_thrust %.2f in the config "
                "(the ESO absorbs the difference; calibrate the config)",
                check.hover_thrust,
                self.cfg.vehicle.hover_thrust,
            )
        if check.angle_boost != self.control.thrust_model.angle_boost and adapter.name == "ardupilot":
            self.control.thrust_model = dataclasses.replace(
                self.control.thrust_model, angle_boost=check.angle_boost
            )
        self._execute(sup.on_params(check, self.clock()))
        for msg in sup.messages:
            log.error("%s", msg)

    # -- events (event-loop thread) --------------------------------------------------------
    def _on_heartbeat(self, mode: ModeSample, t_s: float) -> None:
        if self.supervisor is not None:
            self._execute(self.supervisor.on_heartbeat(mode, t_s))

    def _on_attitude(self, s: AttitudeSample, t_s: float) -> None:
        if all(math.isfinite(v) for v in s.q_wxyz):
            self.control.on_attitude(s.q_wxyz, t_s)

    def _on_position(self, s: PositionSample, t_s: float) -> None:
        sup = self.supervisor
        if sup is None:
            return
        verdict = self.gate.check(s)
        if not verdict.accepted:
            return
        try:
            self._execute(sup.on_position(s, t_s, reboot=verdict is Verdict.REBOOT))
            self.control.on_sample(s, t_s, restart=verdict.restarts)
            if self.rcfg.send_on_sample:
                self.sample_ticks += 1
                self._command(t_s, "sample")
            self.control.update_observer()  # after the setpoint left: off the latency path
        except Exception as exc:
            self._fail(exc)

    def _on_timer(self) -> None:
        now = self.clock()
        self.timer_ticks.append(now)
        sup = self.supervisor
        if sup is None or (self._done is not None and self._done.done()):
            return
        try:
            self._execute(sup.tick(now))
            self._command(now, "timer")
            self._visibility(now)
        except Exception as exc:
            self._fail(exc)
            return
        if sup.state is State.DONE:
            self._finish(EXIT_OK)
        elif sup.state is State.REFUSED:
            self._finish(EXIT_REFUSED)
        elif sup.state is State.IDLE and self.exit_on_disengage:
            self._finish(EXIT_DISENGAGED)

    def _fail(self, exc: Exception) -> None:
        """Hand back on any doubt (R9): a bug in a tick stops the flight, it does not fly on."""
        log.exception("control tick failed")
        if self.supervisor is not None:
            self._execute(self.supervisor.request_stop(self.clock(), f"exception: {exc!r}"))
        self._finish(EXIT_ERROR)

    # -- control ---------------------------------------------------------------------------
    def _command(self, now: float, tick: str) -> None:
        sup = self.supervisor
        assert sup is not None
        ctl = self.control
        if not sup.streaming or not sup.fresh(now) or ctl.sample is None:
            return
        if now - ctl.sample_t_s > self.rcfg.stale_s:
            # The supervisor times freshness from arrival; the sample's own (dated) age can be
            # larger when it queued on the way. Never command from data older than stale_s (R5).
            return
        if sup.tracking:
            if self._engaged_t0 != sup.track_t0_s:  # a new engagement: our setpoints fly now
                self._engaged_t0 = sup.track_t0_s
                ctl.start_estimation()
            if self._traj_t0 is None and (self.track_gate is None or self.track_gate(now)):
                assert sup.hover_pos_ned_m is not None
                self._traj_t0 = now
                ctl.track(self.trajectory, sup.hover_pos_ned_m, now, self._yaw, ramp_s=self.rcfg.ramp_s)
                log.info("tracking %s from %s", self.cfg.trajectory.kind, sup.hover_pos_ned_m)
            if self._traj_t0 is not None and now - self._traj_t0 >= self.duration_s:
                self._execute(sup.request_stop(now, "trajectory finished"))
                return
        elif self._hold_pos != sup.hover_pos_ned_m or self._traj_t0 is not None:
            assert sup.hover_pos_ned_m is not None
            self._hold_pos, self._traj_t0 = sup.hover_pos_ned_m, None
            q = ctl.attitude_q
            self._yaw = yaw_from_quat(q) if q is not None else 0.0
            ctl.hold(sup.hover_pos_ned_m, self._yaw)
        cmd = ctl.command(now, defer_observer=tick == "sample")
        if self.setpoint == "attitude":
            sent = self.link.send_attitude_target(cmd.q_wxyz, cmd.thrust)
        else:
            r = cmd.ref
            sent = self.link.send_position_target(
                r.pos_ned_m, r.vel_ned_m_s, r.acc_ned_m_s2, self._yaw + r.yaw_rad
            )
        if sent:
            self.setpoints += 1
        if self.record is not None:
            self.record.write(tick, sup.state.value, cmd)

    def _visibility(self, now: float) -> None:
        c = self.control.last
        sup = self.supervisor
        assert sup is not None
        if (
            c is not None
            and self.rcfg.gcs_rate_hz > 0
            and now - self._last_gcs_s >= 1.0 / self.rcfg.gcs_rate_hz
        ):
            self._last_gcs_s = now
            err = tuple(a - b for a, b in zip(c.pos_ned_m, c.ref.pos_ned_m, strict=True))
            self.link.send_debug_vect("eso_sigma", c.sigma_m_s2)
            self.link.send_debug_vect("trk_err", err)
            self.link.send_named_float("trk_err_m", math.sqrt(sum(e * e for e in err)))
        if self.status.enabled and now - self._last_status_s >= 0.2:
            self._last_status_s = now
            mode = self.adapter.mode_name(sup.mode) if sup.mode and self.adapter else "?"
            err_m = math.dist(c.pos_ned_m, c.ref.pos_ned_m) if c else math.nan
            self.status.show(
                format_status(
                    sup.state.value,
                    mode,
                    sup.track_time_s(now),
                    err_m,
                    self.control.sigma_m_s2,
                    self.setpoints,
                    self.gate.rejected,
                )
            )

    # -- actions ---------------------------------------------------------------------------
    def _execute(self, actions: list[Action]) -> None:
        for a in actions:
            if a.kind is ActionKind.RESET_OBSERVER:
                log.warning("observer reset: %s", a.reason)
                self.control.reset()
                self.gate.reset()
            elif a.kind is ActionKind.ENGAGE:
                self.engage_requests += 1
                self._spawn(self._engage())
            elif a.kind is ActionKind.HANDBACK:
                self.handback_requests += 1
                log.info("handing back (%s): %s", self.rcfg.handback, a.reason)
                self._spawn(self._handback())
            elif a.kind is ActionKind.TAKEOFF:
                self._spawn(self._takeoff())

    def _spawn(self, coro: Any) -> None:
        task = asyncio.get_running_loop().create_task(coro)
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    async def _engage(self) -> None:
        assert self.adapter is not None and self.supervisor is not None
        accepted = await self.link.engage(self.adapter)
        self._execute(self.supervisor.on_engage_result(accepted, self.clock()))

    async def _handback(self) -> None:
        assert self.adapter is not None
        if not await self.link.handback(self.adapter, self.rcfg.handback):
            log.error(
                "hand-back (%s) not acknowledged: the vehicle falls back to its own offboard-loss action",
                self.rcfg.handback,
            )

    async def _takeoff(self) -> None:
        assert self.adapter is not None and self.supervisor is not None
        failure = await self.link.takeoff(self.adapter, self.rcfg.takeoff_alt_m)
        if failure is not None:
            self._execute(self.supervisor.on_takeoff_failed(failure, self.clock()))

    def _finish(self, code: int) -> None:
        if self._done is not None and not self._done.done():
            self.exit_code = code
            self._done.set_result(code)

    async def _drain(self) -> None:
        """Let a pending hand-back finish (bounded: exit within 1 s, R9)."""
        pending = [t for t in self._tasks if not t.done()]
        if pending:
            await asyncio.wait(pending, timeout=0.7)
