"""``MockVehicle``: plant + autopilot personality + MAVLink server, driven by one clock.

Two ways to run it, one body (:meth:`MockVehicle._pump`):

- ``start()``: a background thread of its own on the monotonic clock, as an autopilot beside the
  process is. Between events the thread sleeps in ``select``.
- ``start(loop)``: callbacks on an asyncio event loop (a reader on each socket, a timer at the
  next deadline), on that loop's clock. On a simulated-time loop (``eso_offboard``'s lockstep
  loop, or any loop whose ``time()`` is simulated) the vehicle then steps in lockstep with
  everything else on the loop: its physics and streams advance only as the loop's time does.

Either way the physics advances by whole fixed steps (``physics_rate_hz``, 1 kHz by default) to
the clock, lazily, whenever the vehicle wakes: for an incoming datagram (handled at once, after
the physics caught up to its arrival), a sensor sample, a telemetry stream or a held packet.

Estimate: every ``1 / sensor.rate_hz`` the true position/velocity plus Gaussian noise is
sampled. Two paths, as on a real autopilot:

- the autopilot's own controller runs on its estimator's output (PX4 ``mc_pos_control`` on
  EKF2's ``vehicle_local_position``, ``src/modules/ekf2/EKF2.cpp`` publishing the output
  predictor's delay-compensated state; ArduCopter ``AC_PosControl`` on ``AP_InertialNav``): the
  sample reaches it ``Profile.estimator_delay_s`` later (a few ms), at
  ``Profile.estimator_rate_hz`` (the sensor rate unless the profile sets another, e.g. 100 Hz;
  then the estimator draws its own samples);
- LOCAL_POSITION_NED (``time_boot_ms`` = sampling time) reaches the companion ``latency_s``
  after sampling (the age the profile states, the estimator's delay included), through the
  position-stream faults. PX4's stream goes out on a pass of the MAVLink main loop
  (``src/modules/mavlink/mavlink_main.cpp`` ``Mavlink::task_main``: the loop sleeps
  ``_main_loop_delay``, at least ``MAVLINK_MIN_INTERVAL``), ArduPilot's on a pass of the GCS
  loop (``GCS_MAVLINK::update_send``, scheduled in ArduCopter's 400 Hz main loop): the sample's
  publication is rounded up to the next pass (``Autopilot.stream_pass_s``).
"""

from __future__ import annotations

import asyncio
import bisect
import contextlib
import heapq
import logging
import math
import random
import select
import socket
import threading
import time
from collections import deque
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from . import rotation as rot
from .ac_attitude import LOOP_RATE_HZ as ATT_LOOP_HZ
from .ardupilot import ArduPilot
from .autopilot import Autopilot, Estimate
from .faults import Fault, FaultError, as_fault
from .geodesy import ned_to_global
from .link import UdpLink
from .mavserver import MavServer
from .plant import Plant, hover_thrust
from .profile import Profile, load_profile
from .px4 import PX4
from .serial_link import SerialLink
from .truth import Recorder
from .view import Home, Snapshot

# How early a PX4 stream slot counts as due: 0.3 of the mavlink main-loop delay, at its floor
# (mavlink_main.cpp: _main_loop_delay at least MAVLINK_MIN_INTERVAL, 1500 us; PX4.stream_pass_s).
PX4_STREAM_EARLY_S = 0.3 * 1.5e-3

log = logging.getLogger(__name__)

Vec3 = tuple[float, float, float]
MAX_SLEEP_S = 0.02
# A time within this fraction of a step of a step boundary is at it: a setpoint that arrives at
# 3.821 s applies from the step that starts then, whatever the floating point of 3.821 / 0.001.
STEP_TOLERANCE = 1e-6
# On a loop, wake this long after a deadline: the loop's clock minus the start time, in floating
# point, then never lands a rounding error before it (a sample due at 20 ms still pending). A
# microsecond: a simulated-time loop's next tick, nothing on the wall clock.
WAKE_AFTER_S = 1e-6


class MockVehicle:
    """A simulated PX4 or ArduPilot multirotor speaking MAVLink 2 over UDP.

    ``targets``: addresses it sends to (like PX4 SITL's 14540/14550); anyone who sends to
    :attr:`address` is answered too. ``bind``: where it listens (port 0 = a free port).
    ``profile``: ``realistic`` (default), ``ideal``, a YAML path or a :class:`Profile`.
    ``disturbance``: overrides the profile's (``"paper"``, ``"none"``, a mapping or a
    ``DisturbanceProfile``). ``params``: autopilot parameter overrides. ``faults``: list of
    :class:`Fault`, mappings or ``KIND...@START+DUR`` strings (times since start()).
    ``tcp_bind``: also accept MAVLink over TCP there (:attr:`tcp_address` once started).
    ``serial``: instead of UDP, a serial port paced as a UART at ``baud`` with a transmit buffer
    of ``serial_buffer_bytes`` (``""``: a pseudo-terminal pair, its slave's path in
    :attr:`serial_path` once started; else a device path; :mod:`.serial_link`).
    """

    def __init__(
        self,
        autopilot: str = "px4",
        profile: str | Path | Profile | None = "realistic",
        targets: Iterable[tuple[str, int]] = (("127.0.0.1", 14540), ("127.0.0.1", 14550)),
        bind: tuple[str, int] = ("127.0.0.1", 0),
        seed: int = 0,
        record_dir: str | Path | None = None,
        faults: Sequence[Fault | dict[str, Any] | str] = (),
        params: dict[str, float] | None = None,
        disturbance: Any = None,
        tcp_bind: tuple[str, int] | None = None,
        serial: str | None = None,
        baud: int = 921600,
        serial_buffer_bytes: int = 4096,
    ) -> None:
        prof = load_profile(profile)
        if disturbance is not None:
            prof = prof.with_disturbance(disturbance)
        self.profile = prof
        # the estimate's rate and delay (Profile properties), read at every wake
        self._est_rate_hz, self._est_delay_s = prof.estimator_rate_hz, prof.estimator_delay_s
        self.seed = seed
        self._targets = [_checked_addr("target", a, 1) for a in targets]
        bind = _checked_addr("bind", bind, 0)
        tcp_bind = None if tcp_bind is None else _checked_addr("tcp", tcp_bind, 0)
        self._bind = bind
        self._tcp_bind = tcp_bind
        self._serial = serial
        self._baud = baud
        self._serial_buffer_bytes = serial_buffer_bytes
        self.serial_path: str | None = None
        self.tcp_address: tuple[str, int] | None = None
        self._record_dir = record_dir
        self.plant = Plant(prof, seed)
        hover = hover_thrust(prof, prof.motor_quadratic_factor)
        cls: type[Autopilot] = {"px4": PX4, "ardupilot": ArduPilot}.get(autopilot)  # type: ignore[assignment]
        if cls is None:
            raise ValueError(f"autopilot must be 'px4' or 'ardupilot', got {autopilot!r}")
        self.ap: Autopilot = cls(
            hover, prof.tilt_limit_deg, prof.motor_quadratic_factor, prof.offboard_min_stream_s
        )
        # the linearisation first: it moves the hover thrust, which an explicit value then overrides
        for name, value in sorted(
            (params or {}).items(), key=lambda kv: kv[0] != self.ap.linearisation_param
        ):
            self.apply_param(name, value)
        self.ap.home_alt_amsl_m = prof.home_alt_m
        self.ap.home_lat_deg, self.ap.home_lon_deg = prof.home_lat_deg, prof.home_lon_deg
        self.faults: list[Fault] = [self._checked(as_fault(f)) for f in faults]
        self._rng = random.Random(seed)
        self._ts_rng = random.Random(seed + 7919)  # link timing (send_jitter_s, timesync_behind_jitter_s)
        self._est_error = EstimatorError(prof.sensor, seed + 104729)  # SensorProfile.pos_error_m & co.
        self._io = IoRuns(prof.sensor, seed + 15485863)  # SensorProfile.io_period_s & co.
        self._out_held: list[tuple[float, int, bytes]] = []  # frames waiting for their io run
        self._out_seq = 0
        self._ts_read_s: float | None = None  # when the TIMESYNC being answered was read
        self._lock = threading.RLock()
        self._stop_evt = threading.Event()
        self._thread: threading.Thread | None = None
        self._started = False
        self._stopped = False
        self.link: UdpLink | SerialLink | None = None
        self.server: MavServer | None = None
        self.recorder: Recorder | None = None
        self.address: tuple[str, int] = ("", 0)
        self.error: BaseException | None = None
        # clocks: sim time t_s = clock() - _t0; the tlog's wall stamps are _unix_t0 + t_s
        self._clock = time.monotonic
        self._t0 = 0.0
        self._unix_t0 = 0.0
        self._loop: asyncio.AbstractEventLoop | None = None  # start(loop): the loop driving us
        self._timer: asyncio.TimerHandle | None = None
        self._deadline_s = 0.0  # the next deadline _service gave (sim s)
        # datagrams read per wake: all that wait (the thread), or one (a loop calls again while the
        # socket is readable, and an empty read would cost a system call and an exception)
        self._rx_batch: int | None = None
        self._watched: dict[socket.socket, int] = {}  # the sockets the loop reads for us, their fds
        self._dt = 1.0 / prof.physics_rate_hz
        self._steps = 0
        self._boot_s = 0.0
        # the vehicle's boot clock against the mock's (time_boot_ms, TIMESYNC): SITL's runs at
        # its achieved speed-up, not exactly the wall clock's rate (Profile.clock_drift_ppm)
        self._clock_rate = 1.0 + prof.clock_drift_ppm * 1e-6
        self._arm_s: float | None = None
        self._rebooting_until = -1.0
        # sensor
        self._next_sample_s = 0.0
        self._next_truth_s = 0.0
        self._pending: deque[tuple[float, float, Vec3, Vec3]] = deque()  # (pub_t, t, pos, vel)
        # the autopilot's estimator output: (due_t, t, pos, vel, acc)
        self._est_pending: deque[tuple[float, float, Vec3, Vec3, Vec3]] = deque()
        self._next_est_s = 0.0
        self._last_est_t: float | None = None
        self.last_published: tuple[int, Vec3, Vec3] | None = None
        self._pos_out: deque[tuple[float, int, Vec3, Vec3]] = deque()  # position stream after faults
        self._last_pos_emit_s = -math.inf  # when the stream last let a sample through (position_slow)
        self._last_pos_emit: tuple[Vec3, Vec3] | None = None  # its values (position_stuck)
        self._latest_sample: tuple[float, Vec3, Vec3] | None = None  # newest estimate (t, pos, vel)
        self._next_pos_due = 0.0  # explicit-rate stream (SET_MESSAGE_INTERVAL) schedule
        self._pos_last_sent_s = -math.inf  # its MavlinkStream::_last_sent (PX4)
        self._sample_unsent = False  # the newest estimate has not gone out on the stream yet
        self._next_att_s = 0.0  # the autopilot attitude controller's next update (sim s)
        self._att_cmd: Vec3 | None = None  # its latest body-rate command
        self._wake_r, self._wake_w = socket.socketpair()
        self._wake_r.setblocking(False)
        self.loop_stats = {"wakes": 0, "steps": 0, "max_catchup_steps": 0}

    # ---- public API --------------------------------------------------------------------
    def start(self, loop: asyncio.AbstractEventLoop | None = None) -> MockVehicle:
        """Bind and start; return once listening. Without ``loop``: a background thread of its
        own on the monotonic clock. With ``loop``: run as callbacks on that event loop (call from
        its thread, and :meth:`stop` there too), on the loop's clock (module docstring)."""
        if self._started:
            return self
        link: UdpLink | SerialLink
        try:
            if self._serial is not None:
                link = SerialLink(
                    self._serial or None, self._baud, self._serial_buffer_bytes, self.seed
                )
            else:
                link = UdpLink(self._bind, self._targets, self.seed, self._tcp_bind)
        except OSError as exc:  # address in use, unknown host, no permission
            if self._serial:
                raise OSError(f"cannot open the serial port {self._serial}: {exc.strerror or exc}") from exc
            where = f"{self._bind[0]}:{self._bind[1]}" + (
                f" (tcp {self._tcp_bind[0]}:{self._tcp_bind[1]})" if self._tcp_bind else ""
            )
            raise OSError(f"cannot open the link on {where}: {exc.strerror or exc}") from exc
        if self._record_dir is not None:
            try:
                self.recorder = Recorder(self._record_dir)
            except OSError as exc:
                link.close()
                raise OSError(f"record {self._record_dir}: {exc.strerror or exc}") from exc
            link.on_sent = self._record_frame
        self._started = True
        self.link = link
        self.address = self.link.address
        self.tcp_address = self.link.tcp_address
        self.link.faults = [f for f in self.faults if f.kind.startswith("packet_")]
        self.server = _Server(self, self.link_send)
        self.link.on_peer_expired = self.server.forget_peer
        self._unix_t0 = time.time()
        if isinstance(link, SerialLink):
            self.serial_path = link.device
            link.clock = self.sim_time  # paced on the vehicle's clock: the loop's, when on one
            link.settle = loop is not None
        if loop is not None:
            self._loop, self._clock, self._rx_batch = loop, loop.time, 1
            self._t0 = loop.time()
            self._on_loop()
            return self
        self._t0 = time.monotonic()
        self._thread = threading.Thread(
            target=self._run, name=f"mock-{self.ap.name}-{self.address[1]}", daemon=True
        )
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the thread, close the socket, flush the records. Idempotent."""
        if self._stopped:
            return
        self._stopped = True
        self._stop_evt.set()
        with contextlib.suppress(OSError):
            self._wake_w.send(b"x")
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        if self._loop is not None:
            if self._timer is not None:
                self._timer.cancel()
            for fd in self._watched.values():
                self._loop.remove_reader(fd)
            self._watched.clear()
        if self.link is not None:
            self.link.close()
        if self.recorder is not None:
            self.recorder.close()
        self._wake_r.close()
        self._wake_w.close()

    def __enter__(self) -> MockVehicle:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def snapshot(self) -> Snapshot:
        """The true state now (the physics is first stepped up to the wall clock)."""
        if self.error is not None:
            raise RuntimeError(f"mock vehicle loop died: {self.error!r}") from self.error
        with self._lock:
            if self._started and not self._stopped:
                self._advance(self.sim_time())
            return self.state()

    def state(self) -> Snapshot:
        """The true state at the current physics step (no stepping; the server's view)."""
        with self._lock:
            s, ap = self.plant.state, self.ap
            return Snapshot(
                t_s=self._steps * self._dt,
                clock_s=self._t0 + self._steps * self._dt,
                time_boot_ms=self.time_boot_ms(),
                pos_ned_m=s.pos_ned_m,
                vel_ned_m_s=s.vel_ned_m_s,
                acc_ned_m_s2=s.acc_ned_m_s2,
                q_wxyz=s.q_wxyz,
                thrust_n=s.thrust_n,
                armed=ap.armed,
                mode=ap.mode,
                custom_mode=ap.custom_mode,
                landed=s.on_ground,
                sigma_m_s2=s.sigma_ned_m_s2,
                dist_force_n=s.dist_force_ned_n,
                dist_t_s=s.dist_t_s or 0.0,
                rates_frd_rad_s=s.rates_frd_rad_s,
            )

    def inject(self, fault: Fault | dict[str, Any] | str) -> Fault:
        """Add a fault now; its ``start_s`` counts from this call."""
        f = self._checked(as_fault(fault))
        with self._lock:
            f.start_s += self.sim_time()
            self.faults.append(f)
            if self.link is not None and f.kind.startswith("packet_"):
                self.link.faults.append(f)
        self._wake()
        return f

    def set_param(self, name: str, value: float) -> None:
        """Set an autopilot parameter (as a PARAM_SET would); unknown names raise KeyError."""
        with self._lock:
            self.apply_param(name, value)

    def param(self, name: str) -> float:
        with self._lock:
            return self.ap.param(name)

    # ---- helpers used by MavServer -----------------------------------------------------
    @property
    def start_clock_s(self) -> float:
        """The clock at :meth:`start` (``time.monotonic()``, or the loop's): ``t_s`` counts from it."""
        return self._t0

    def sim_time(self) -> float:
        return self._clock() - self._t0

    def time_boot_ms(self) -> int:
        """The boot clock at the current physics step, in whole milliseconds."""
        return self._tb_at(self._steps * self._dt)

    def time_boot_ns(self) -> int:
        """The boot clock now, as read on receiving a message (PX4's ``hrt_absolute_time()``), at
        least 1."""
        sensor = self.profile.sensor
        now = self.sim_time()
        if sensor.receive_loop_s > 0.0:  # read at the main loop's next tick (SensorProfile)
            loop = sensor.receive_loop_s
            now = self._ts_read_s = math.ceil(now / loop - 1e-9) * loop
        t = now - self._boot_s - sensor.timesync_behind_s
        if sensor.timesync_behind_jitter_s > 0.0:  # its own generator: the sensor's stays as it was
            t -= self._ts_rng.uniform(0.0, sensor.timesync_behind_jitter_s)
        return max(1, int(t * self._clock_rate * 1e9))

    def link_send(self, frame: bytes) -> None:
        """Send a frame now, or at the next io run where the profile has them (SensorProfile
        ``io_period_s``: ArduPilot SITL's serial ports; a TIMESYNC answer at the next run after
        the main-loop tick it was read at)."""
        if self.link is None or self._rebooting():
            return
        t = self._steps * self._dt
        if not self._io.on:
            self.link.send(frame, t)
            return
        if self._ts_read_s is not None and _msgid(frame) == TIMESYNC_MSGID:
            t, self._ts_read_s = max(t, self._ts_read_s + self.profile.sensor.reply_delay_s), None
        self._out_seq += 1
        heapq.heappush(self._out_held, (self._io.next_run(t), self._out_seq, frame))

    def _flush_held(self, now_s: float) -> None:
        """The held frames whose io run has come."""
        held, link = self._out_held, self.link
        assert link is not None
        while held and held[0][0] <= now_s:
            _, _, frame = heapq.heappop(held)
            if not self._rebooting():
                link.send(frame, now_s)

    def apply_param(self, name: str, value: float) -> None:
        self.ap.set_param(name, value)
        if name == self.ap.linearisation_param:
            hover = hover_thrust(self.profile, float(value))
            key = "MPC_THR_HOVER" if name == "THR_MDL_FAC" else "MOT_THST_HOVER"
            self.ap.set_param(key, hover)  # the autopilot's hover-thrust estimate converges

    @property
    def home(self) -> Home:
        p = self.profile
        return Home(p.home_lat_deg, p.home_lon_deg, p.home_alt_m)

    def global_position(self, pos_ned_m: Vec3) -> tuple[float, float, float]:
        """(lat_deg, lon_deg, alt_amsl_m) of a local NED position."""
        h = self.home
        return ned_to_global(h.lat_deg, h.lon_deg, h.alt_amsl_m, pos_ned_m)

    def heartbeat_suppressed(self, now_s: float) -> bool:
        return any(f.kind == "heartbeat_stop" and f.active(now_s) for f in self.faults)

    # ---- internals ---------------------------------------------------------------------
    def _checked(self, f: Fault) -> Fault:
        if f.kind == "mode_switch" and f.mode not in self.ap.mode_names():
            known = ", ".join(self.ap.mode_names())
            raise FaultError(f"fault mode_switch: {self.ap.name} has no mode {f.mode!r} (known: {known})")
        return f

    def _motor_cmd(self) -> float:
        """Autopilot thrust -> motor command: angle boost (ArduPilot), then THR_MDL_FAC inversion."""
        ap = self.ap
        thr = ap.thrust
        if thr <= 0.0:
            return 0.0
        if ap.angle_boost:
            thr = thr / max(0.1, rot.body_z_ned(self.plant.state.q_wxyz)[2])
        thr = min(1.0, thr)
        f = ap.param(ap.linearisation_param)
        if f <= 0.0:
            return thr
        return (-(1 - f) + math.sqrt((1 - f) ** 2 + 4 * f * thr)) / (2 * f)

    def _rebooting(self) -> bool:
        return self._steps * self._dt < self._rebooting_until

    def _wake(self) -> None:
        if self._loop is not None:
            if not self._stopped:
                self._loop.call_soon_threadsafe(self._on_loop)
            return
        with contextlib.suppress(OSError):
            self._wake_w.send(b"x")

    def _record_frame(self, data: bytes) -> None:
        assert self.recorder is not None
        self.recorder.frame(data, self._unix_t0 + self._steps * self._dt)

    def _measure(self, t: float, s: Any) -> tuple[Vec3, Vec3]:
        """The estimate's position and velocity of the true state ``s`` at ``t``: the
        estimator's slow error where the profile has one (:class:`EstimatorError`), else the
        sensor's white noise."""
        if self._est_error.on:
            return self._est_error.apply(t, s.pos_ned_m, s.vel_ned_m_s)
        g, sensor = self._rng.gauss, self.profile.sensor
        pn, vn = sensor.pos_noise_m, sensor.vel_noise_m_s
        pos = tuple(x + g(0.0, pn) for x in s.pos_ned_m) if pn > 0 else s.pos_ned_m
        vel = tuple(x + g(0.0, vn) for x in s.vel_ned_m_s) if vn > 0 else s.vel_ned_m_s
        return pos, vel  # type: ignore[return-value]

    def _advance(self, now_s: float) -> None:
        """Step the physics in whole steps up to ``now_s`` (sim seconds since start)."""
        target = int(now_s / self._dt + STEP_TOLERANCE)
        n = target - self._steps
        if n <= 0:
            return
        self.loop_stats["max_catchup_steps"] = max(self.loop_stats["max_catchup_steps"], n)
        self.loop_stats["steps"] += n
        dt, plant, ap, prof = self._dt, self.plant, self.ap, self.profile
        sensor = prof.sensor
        sample_dt = 1.0 / sensor.rate_hz
        est_dt = 1.0 / self._est_rate_hz
        shared = abs(est_dt - sample_dt) < 1e-12  # one sample feeds both paths
        est_delay = self._est_delay_s
        stream_pass = ap.stream_pass_s
        truth_dt = 1.0 / prof.truth_rate_hz
        # the autopilot's outputs hold between its updates, which come between these calls
        motor = self._motor_cmd()
        if ap.armed and self._arm_s is None:
            self._arm_s = self._steps * dt
        elif not ap.armed:
            self._arm_s = None
        q_set = ap.q_sp if ap.ctrl != "rates" else None
        level = ap.ctrl in ("idle", "ground") and q_set is None  # hold level at the current heading
        rates, boost, arm_s = ap.rates_sp, ap.angle_boost, self._arm_s
        # the autopilot's own attitude controller, where it has one (ArduPilot's AC_AttitudeControl):
        # body-rate commands at its loop rate, from the true attitude; relaxed on the ground
        att = ap.att_ctrl
        if att is not None and ap.ctrl in ("idle", "ground"):
            att.reset(None)
            att = None
        att_dt = 1.0 / ATT_LOOP_HZ
        step = plant.step
        rec = self.recorder
        steps = self._steps
        next_sample, next_est, next_truth = self._next_sample_s, self._next_est_s, self._next_truth_s
        measure = self._measure
        for _ in range(n):
            dist_t = None if arm_s is None else steps * dt - arm_s
            if boost:
                motor = self._motor_cmd()
            if att is not None:
                t_now = steps * dt
                if t_now + STEP_TOLERANCE * dt >= self._next_att_s or self._att_cmd is None:
                    self._next_att_s = max(self._next_att_s + att_dt, t_now)
                    self._att_cmd = att.update(
                        att_dt, plant.state.q_wxyz, q_set, None if q_set is not None else rates
                    )
                step(dt, None, self._att_cmd, motor, dist_t)
            else:
                self._att_cmd = None
                q_sp = rot.from_euler(0.0, 0.0, rot.yaw_of(plant.state.q_wxyz)) if level else q_set
                step(dt, q_sp, rates, motor, dist_t)
            steps += 1
            t = steps * dt
            if t >= next_sample:
                next_sample += sample_dt
                s = plant.state
                pos, vel = measure(t, s)
                pub = t + sensor.latency_s
                if sensor.latency_jitter_s > 0.0:  # seeded extra age, never overtaking the previous
                    pub += self._rng.uniform(0.0, sensor.latency_jitter_s)
                    if self._pending:
                        pub = max(pub, self._pending[-1][0])
                if stream_pass > 0.0:  # the next pass of the MAVLink loop
                    pub = math.ceil(pub / stream_pass - STEP_TOLERANCE) * stream_pass
                self._pending.append((pub, t, pos, vel))  # type: ignore[arg-type]
                if shared:
                    self._est_pending.append((t + est_delay, t, pos, vel, s.acc_ned_m_s2))  # type: ignore[arg-type]
            if not shared and t >= next_est:
                next_est += est_dt
                s = plant.state
                pos, vel = measure(t, s)
                self._est_pending.append((t + est_delay, t, pos, vel, s.acc_ned_m_s2))  # type: ignore[arg-type]
            if rec is not None and t >= next_truth:
                next_truth += truth_dt
                self._steps = steps
                self._truth_row(t)
        self._steps = steps
        self._next_sample_s, self._next_est_s, self._next_truth_s = next_sample, next_est, next_truth

    def _truth_row(self, t: float) -> None:
        s, ap = self.plant.state, self.ap
        assert self.recorder is not None
        self.recorder.row(
            (
                f"{t:.4f}",
                self.time_boot_ms(),
                f"{s.dist_t_s or 0.0:.4f}",
                *(f"{v:.6f}" for v in s.pos_ned_m),
                *(f"{v:.6f}" for v in s.vel_ned_m_s),
                *(f"{v:.5f}" for v in s.acc_ned_m_s2),
                *(f"{v:.7f}" for v in s.q_wxyz),
                f"{s.thrust_n:.5f}",
                *(f"{v:.6f}" for v in s.dist_force_ned_n),
                *(f"{v:.6f}" for v in s.sigma_ned_m_s2),
                int(ap.armed),
                ap.custom_mode,
                ap.mode,
                int(s.on_ground),
            )
        )

    def _service(self, now_s: float) -> float:
        """Everything due at ``now_s``: faults, estimates, timers, telemetry. Returns next deadline."""
        ap, server, link = self.ap, self.server, self.link
        assert server is not None and link is not None
        if self.faults:  # faults.py position_lost: the autopilot's own estimate
            ap.position_ok = not any(f.kind == "position_lost" and f.active(now_s) for f in self.faults)
        for f in self.faults:
            if f.fired or f.kind not in ("reboot", "mode_switch", "failsafe") or now_s < f.start_s:
                continue
            f.fired = True
            if f.kind == "reboot":
                self._rebooting_until = now_s + (f.duration_s if f.duration_s is not None else 1.0)
                ap.reboot(now_s)
                self._arm_s = None
            elif f.kind == "mode_switch":
                ap.pilot_mode(f.mode, now_s)
            else:
                ap.failsafe(f.action, now_s, f.text)
        if self._rebooting_until > 0 and now_s >= self._rebooting_until:
            self._rebooting_until = -1.0
            self._boot_s = self._steps * self._dt  # time_boot_ms restarts
        link.due(now_s)
        link.expire(now_s)
        if self._out_held:
            self._flush_held(now_s)
        while self._est_pending and self._est_pending[0][0] <= now_s:
            _, t, pos, vel, acc = self._est_pending.popleft()
            last = self._last_est_t
            dt = t - last if last is not None else 1.0 / self._est_rate_hz
            self._last_est_t = t
            ap.on_ground = self.plant.state.on_ground
            ap.on_estimate(Estimate(t, pos, vel, acc), dt, now_s)
        while self._pending and self._pending[0][0] <= now_s:
            _, t, pos, vel = self._pending.popleft()
            self._latest_sample = (t, pos, vel)
            self._sample_unsent = True
            if server.position_interval_s is None:  # default: every sample goes out
                self._emit_position(now_s, t, pos, vel)
        ap.tick(now_s, self.plant.state.on_ground, self.plant.state.q_wxyz)
        nxt = server.streams_due(now_s)
        pi = server.position_interval_s
        if pi is not None and math.isfinite(pi) and ap.position_stream_on_update:
            nxt = min(nxt, self._position_on_update(now_s, pi))
        elif pi is not None and math.isfinite(pi):
            if now_s >= self._next_pos_due and self._latest_sample is not None:
                self._emit_position(now_s, *self._latest_sample)
                self._next_pos_due = max(self._next_pos_due + pi, now_s)
            nxt = min(nxt, self._next_pos_due)
        while self._pos_out and self._pos_out[0][0] <= now_s:
            _, tb, pos, vel = self._pos_out.popleft()
            self.last_published = (tb, pos, vel)
            server.send_local_position(tb, pos, vel)
        sensor = self.profile.sensor
        shared = self._est_rate_hz == sensor.rate_hz
        for cand in (
            self._pending[0][0] if self._pending else self._next_sample_s + self._dt + sensor.latency_s,
            self._est_pending[0][0]
            if self._est_pending
            else (self._next_sample_s if shared else self._next_est_s) + self._dt + self._est_delay_s,
            self._pos_out[0][0] if self._pos_out else math.inf,
            link.next_deadline() or math.inf,
            self._out_held[0][0] if self._out_held else math.inf,
        ):
            if cand < nxt:
                nxt = cand
        return nxt

    def _position_on_update(self, now_s: float, interval_s: float) -> float:
        """PX4's explicit-rate stream (``mavlink_stream.cpp`` ``MavlinkStream::update``): due once
        more than ``interval - 0.3 main-loop delay`` has passed since ``_last_sent``, it sends only
        an estimate it has not sent; ``_last_sent`` then steps by one interval (by the elapsed time
        after a gap of 1.5 intervals), so an estimate that arrives after its slot goes out at once.
        Returns when the stream is next due, or ``inf`` while it waits for an estimate."""
        since = now_s - self._pos_last_sent_s
        if self._sample_unsent and since > interval_s - PX4_STREAM_EARLY_S:
            assert self._latest_sample is not None
            self._emit_position(now_s, *self._latest_sample)
            self._sample_unsent = False
            self._pos_last_sent_s = self._pos_last_sent_s + interval_s if since < 1.5 * interval_s else now_s
        if not self._sample_unsent:
            return math.inf  # the next estimate's arrival wakes the loop
        return self._pos_last_sent_s + interval_s - PX4_STREAM_EARLY_S

    def _emit_position(self, now_s: float, t: float, pos: Vec3, vel: Vec3) -> None:
        """Apply the position-stream faults to one sample and queue it for LOCAL_POSITION_NED."""
        delay = 0.0
        stuck = False
        for f in self.faults:
            if not f.kind.startswith("position_") or not f.active(now_s):
                continue
            k = f.kind
            if k in ("position_off", "position_lost"):
                return
            if (
                k == "position_intermittent"
                and ((now_s - f.start_s) % f.period_s) >= f.on_fraction * f.period_s
            ):
                return
            if k == "position_slow":
                if now_s - self._last_pos_emit_s < 1.0 / f.rate_hz - 1e-6:
                    return
            elif k == "position_stuck" and self._last_pos_emit is not None:
                pos, vel, stuck = *self._last_pos_emit, True
            elif k == "position_nan":
                pos, vel = (math.nan,) * 3, (math.nan,) * 3  # type: ignore[assignment]
            elif k == "position_jump":
                pos = (pos[0] + f.offset_m[0], pos[1] + f.offset_m[1], pos[2] + f.offset_m[2])
            elif k == "position_delay":
                delay += f.delay_s
        self._last_pos_emit_s = now_s
        if not stuck:
            self._last_pos_emit = (pos, vel)
        sensor = self.profile.sensor
        if sensor.stamp_at_send:  # SensorProfile.stamp_at_send (ArduPilot)
            t = self._steps * self._dt
            if sensor.send_jitter_s > 0.0:
                delay += self._ts_rng.uniform(0.0, sensor.send_jitter_s)
        self._pos_out.append((now_s + delay, self._tb_at(t), pos, vel))

    def _tb_at(self, t: float) -> int:
        """``time_boot_ms`` of sim time ``t``: whole milliseconds, counted from the microsecond
        (a step time such as 3.821 s reads 3821, not 3820 from 3820.9999999999995)."""
        return max(0, int(round((t - self._boot_s) * self._clock_rate * 1e6)) // 1000)

    def _pump(self, readable: bool = True) -> float:
        """One wake: the physics up to now, every datagram that arrived (``readable``: a socket
        may have some; else only the held ones are due), everything due. Returns the next
        deadline (sim seconds). A wake for nothing but attitude setpoints before the deadline
        leaves the timers and streams alone: a setpoint changes nothing they depend on."""
        link, server, rec = self.link, self.server, self.recorder
        assert link is not None and server is not None
        with self._lock:
            self.loop_stats["wakes"] += 1
            now = self.sim_time()
            self._advance(now)
            busy = not readable  # the timer's wake: the deadline, or the MAX_SLEEP_S check
            for data, addr in link.receive(now, self._rx_batch) if readable else link.due(now):
                if self._rebooting():
                    continue
                if rec is not None:
                    rec.frame(data, self._unix_t0 + now)
                busy |= server.handle_datagram(data, addr, now)
            held = link.next_deadline()  # bytes just queued on a paced link: wake when through
            if held is not None and held < self._deadline_s:
                self._deadline_s = held
            if busy or now >= self._deadline_s:
                self._deadline_s = self._service(now)
            return self._deadline_s

    def _run(self) -> None:
        """The thread: pump, then sleep until the next deadline or a datagram."""
        assert self.link is not None
        link = self.link
        try:
            readable = True
            while not self._stop_evt.is_set():
                deadline = self._pump(readable)
                wait = min(MAX_SLEEP_S, deadline - self.sim_time())
                readable = True
                if wait > 0:
                    r, _, _ = select.select([*link.sockets(), self._wake_r], [], [], wait)
                    readable = bool(r)
                    if self._wake_r in r:
                        with contextlib.suppress(OSError):
                            self._wake_r.recv(64)
        except BaseException as exc:  # noqa: BLE001 - surfaced via .error and the log
            self.error = exc
            log.exception("mock vehicle loop died")

    def _on_loop(self, readable: bool = True) -> None:
        """On a loop: pump, watch the sockets (TCP clients come and go), wake at the deadline
        (``readable`` False: the timer's wake, no socket needs reading)."""
        loop, link = self._loop, self.link
        if self._stopped or loop is None or link is None:
            return
        try:
            deadline = self._pump(readable)
        except BaseException as exc:  # noqa: BLE001 - surfaced via .error and the log
            self.error = exc
            log.exception("mock vehicle loop died")
            return
        if link.sockets_changed or not self._watched:
            link.sockets_changed = False
            socks = link.sockets()
            for sock in [k for k in self._watched if k not in socks]:  # closed first: its fd may be reused
                loop.remove_reader(self._watched.pop(sock))
            for sock in socks:
                if sock not in self._watched:
                    self._watched[sock] = sock.fileno()
                    loop.add_reader(sock, self._on_loop)
        now = self.sim_time()
        when = self._t0 + max(now, min(deadline, now + MAX_SLEEP_S)) + WAKE_AFTER_S
        timer = self._timer
        if timer is not None and not timer.cancelled() and timer.when() == when and when > loop.time():
            return  # already set for then
        if timer is not None:
            timer.cancel()
        self._timer = loop.call_at(when, self._on_loop, False)


class _Server(MavServer):
    """The MAVLink server plus the pilot's input: RC_CHANNELS_OVERRIDE and MANUAL_CONTROL go to
    the personality (ArduPilot: GCS_Common.cpp handle_rc_channels_override / handle_manual_control)."""

    def handle(self, msg: Any, now_s: float) -> None:
        t = msg.get_type()
        if t == "RC_CHANNELS_OVERRIDE":
            if self._for_us(msg):
                self.ap.on_rc_override(tuple(getattr(msg, f"chan{i}_raw") for i in range(1, 9)), now_s)
            return
        if t == "MANUAL_CONTROL":
            if msg.target in (0, 1):
                self.ap.on_manual_control(msg.x, msg.y, msg.z, msg.r, now_s)
            return
        super().handle(msg, now_s)


TIMESYNC_MSGID = 111


def _msgid(frame: bytes) -> int:
    """The message id of a MAVLink 1 or 2 frame (-1 if it is neither)."""
    if len(frame) >= 10 and frame[0] == 0xFD:
        return frame[7] | frame[8] << 8 | frame[9] << 16
    if len(frame) >= 6 and frame[0] == 0xFE:
        return frame[5]
    return -1


class IoRuns:
    """The runs of ArduPilot SITL's io procs (SensorProfile ``io_period_s``, ``io_jitter_s``):
    run ``k`` at ``k period + J_k`` on the vehicle's clock, ``J_k`` a seeded uniform within
    +-``io_jitter_s`` (at most half a period), never before the previous run. HAL_SITL
    Scheduler.cpp ``_run_io_procs`` calls each UARTDriver's ``_timer_tick``, which writes the
    bytes the port's buffer gathered to the socket: frames leave in bursts at these runs, not when
    written, on average half a period after. Fitted to eso_circle_calm: the companion's arrivals
    come in bursts 6.04 +- 0.52 ms apart (make_ardusitl_data.py ``link_timing``)."""

    def __init__(self, sensor: Any, seed: int) -> None:
        self.period = sensor.io_period_s
        self.jitter = min(sensor.io_jitter_s, 0.5 * self.period)
        self.on = self.period > 0.0
        self._rng = random.Random(seed)
        self._runs: deque[float] = deque(maxlen=64)
        self._k = -1

    def _next(self) -> float:
        self._k += 1
        t = self._k * self.period
        if self.jitter > 0.0:
            t += self._rng.uniform(-self.jitter, self.jitter)
        if self._runs and t < self._runs[-1]:
            t = self._runs[-1]
        self._runs.append(t)
        return t

    def next_run(self, t: float) -> float:
        """The first run at or after ``t``."""
        runs = self._runs
        while not runs or runs[-1] < t:
            self._next()
        i = bisect.bisect_left(runs, t)
        return runs[i]


class EstimatorError:
    """The autopilot's estimator error on its published position and velocity (SensorProfile
    ``pos_error_m`` & co.): per axis a first-order Gauss-Markov process ``x`` of time constant
    ``tau`` seen through a first-order smoothing ``y`` of time constant ``ts``, advanced exactly
    over the time since its last sample (``x <- a x + sqrt(1 - a^2) s w``, ``a = exp(-dt/tau)``;
    ``y <- b y + (1 - b) x``, ``b = exp(-dt/ts)``), with ``s = std sqrt((tau + ts) / tau)`` so that
    ``y``'s standard deviation is the profile's. ArduCopter's EKF3 (AP_NavEKF3_core.cpp, the output
    predictor that ``LOCAL_POSITION_NED`` reports) drifts slowly against SITL's truth: fitted in
    tests/data/make_ardusitl_data.py (``ekf_error``) to the recorded hover's standard deviation,
    1/e correlation time and sample-to-sample difference. Its own seeded generator, so the other
    draws of a flight stay as they were."""

    def __init__(self, sensor: Any, seed: int) -> None:
        self.pos_std, self.vel_std = tuple(sensor.pos_error_m), tuple(sensor.vel_error_m_s)
        self.on = max(self.pos_std) > 0.0 or max(self.vel_std) > 0.0
        self._tau = (sensor.pos_error_time_constant_s, sensor.vel_error_time_constant_s)
        self._ts = (sensor.pos_error_smoothing_s, sensor.vel_error_smoothing_s)
        self._rng = random.Random(seed)
        self._x = [[0.0] * 3, [0.0] * 3]
        self._y = [[0.0] * 3, [0.0] * 3]
        self._t: float | None = None
        self._out: tuple[Vec3, Vec3] = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

    def _advance(self, t: float) -> None:
        if self._t is None:  # start in the process's steady state
            for k, std in enumerate((self.pos_std, self.vel_std)):
                for i in range(3):
                    self._x[k][i] = self._y[k][i] = self._rng.gauss(0.0, std[i])
            self._t = t
        dt = t - self._t
        if dt > 0.0:
            self._t = t
            for k, std in enumerate((self.pos_std, self.vel_std)):
                tau, ts = self._tau[k], self._ts[k]
                a = math.exp(-dt / tau)
                b = math.exp(-dt / ts) if ts > 0.0 else 0.0
                scale = math.sqrt((tau + ts) / tau * (1.0 - a * a))
                x, y = self._x[k], self._y[k]
                for i in range(3):
                    x[i] = a * x[i] + scale * std[i] * self._rng.gauss(0.0, 1.0)
                    y[i] = b * y[i] + (1.0 - b) * x[i]
        self._out = (tuple(self._y[0]), tuple(self._y[1]))  # type: ignore[assignment]

    def apply(self, t: float, pos: Sequence[float], vel: Sequence[float]) -> tuple[Vec3, Vec3]:
        """``pos`` and ``vel`` at sim time ``t`` with the error of then added."""
        self._advance(t)
        ep, ev = self._out
        return (
            (pos[0] + ep[0], pos[1] + ep[1], pos[2] + ep[2]),
            (vel[0] + ev[0], vel[1] + ev[1], vel[2] + ev[2]),
        )


def _checked_addr(what: str, addr: tuple[str, int], min_port: int) -> tuple[str, int]:
    host, port = addr
    if not isinstance(port, int) or not min_port <= port <= 65535:
        raise ValueError(f"{what} {host}:{port}: port must be {min_port}..65535")
    return host, port


__all__ = ["MockVehicle", "Snapshot"]
