"""The control loop: position samples and a fixed-rate timer in, setpoints out. Pure.

One object holds everything between an accepted sample and a setpoint, so the live runner, the
replay, the paper simulation and the benchmarks all run the same code:

- **sample tick** (:meth:`ControlLoop.on_sample`): the sample is dated on the caller's clock, the
  ESO (8) is advanced over the vehicle's own ``time_boot_ms`` interval since the previous sample
  with the mean acceleration input applied over that interval (:class:`InputAccumulator`), and a
  setpoint is computed at once. With ``defer_observer`` the setpoint uses the previous estimate
  and the ESO update waits for :meth:`ControlLoop.update_observer` (the live runner sends first);
- **timer tick** (:meth:`ControlLoop.on_timer`): the state is predicted from the last sample to
  now with the model the ESO uses (``a = sigma^ + g + tau/M``) and a setpoint is computed from the
  prediction. The ESO itself moves only on measurements.

Every tick returns a :class:`Setpoint` whose ``valid`` says whether it may be flown (a setpoint
from a sample older than ``stale_s``, before any sample or without a reference is not).

Velocity blend (``velocity_blend_rad_s``): the observer is given the measured velocity blended
with the derivative of the measured position below that crossover
(:mod:`eso_offboard.core.velocity_blend`); the controller keeps the measured velocity.

Thrust scale (``hover_thrust_tau_s``): a hover-thrust error (the configured ``hover_thrust`` off,
a payload, a sagging battery) scales every force the vehicle applies. The ESO absorbs it in
``sigma_z``, but the tilt follows the direction of the compensated force, so the loop's gain is
off by the same factor on every axis (the realised thrust 1.2x the modelled: a 1.2x stiffer loop,
more of the sensor noise flown). As PX4 learns ``MPC_THR_HOVER`` (``mc_hover_thrust_estimator``),
the loop learns ``thrust_scale``, realised over modelled thrust, from the ESO's vertical residual
``sigma_z / u_z`` with the time constant ``hover_thrust_tau_s``: the setpoint asks for
``F / thrust_scale`` and the ESO's input is ``thrust_scale`` times the modelled force, so the ESO
keeps only what the scale does not explain, and the gain is the modelled one again.

Time-scaling (``time_scaling``, :mod:`eso_offboard.core.time_scaling`): a trajectory given to
:meth:`ControlLoop.track` runs on its own clock ``s(t)``, whose rate drops below 1 only while the
feed-forward of (23), the reference's acceleration plus ``sigma^``, needs more than
``time_scale.share`` of the tilt / thrust budget of the saturation stage; the reference is then
``r(s)``, ``r'(s) s'``, ``r''(s) s'^2 + r'(s) s''``. At full speed it is the trajectory itself.
Held points and live references (:meth:`hold`, :meth:`follow`) are never time-scaled.

ESO input (``LoopConfig.eso_input``): ``"command"`` feeds ``tau/M`` with the saturated commanded
force; ``"applied"`` with the commanded thrust along the *measured* attitude
(:meth:`ControlLoop.on_attitude`), which is what the vehicle applies while its attitude loop lags
(the command while no fresh attitude is known); ``"external"`` only with what the caller gives to
:meth:`ControlLoop.set_input` (the replay: the logged thrust).

Attitude shaping (``attitude_shaping``, :mod:`eso_offboard.core.attitude_shaping`; off unless
set to ``vehicle``): an autopilot that shapes the attitude command (ArduPilot's
``AC_AttitudeControl``: ATC_INPUT_TC, ATC_ACCEL_*_MAX, read from the vehicle at start-up,
:meth:`ControlLoop.set_attitude_shaping`) flies the tilt a first-order lag ``T`` = ATC_INPUT_TC
(and slower under its acceleration limit) behind the command. The loop then runs the shaping on
its own commands and evaluates (23) on the horizontal state predicted ``T`` ahead, ``p + T mu^``
and ``v + T a`` (``a``: the last thrust along the shaped attitude plus ``sigma^`` through the
same lag), against the reference extrapolated alike (``r + T r'``, ``r' + T r''``, its
feed-forward ``T`` ahead at least): the lag leaves the position loop's poles, which become
``(1 + T s)(s^2 + Kd s + Kp)``. The price is the low-frequency disturbance rejection: the
residual disturbance ``(1 - L) d`` the lagged compensation leaves moves the vehicle
``(1 + Kd T)`` times as far (docs/robustness.md 2.8). The vertical axis (the thrust is not
shaped), the setpoint's reported reference and an autopilot that reports no shaping (PX4) are
as without.

Sample dating: a sample's measurement time on the caller's clock is its ``time_boot_ms`` plus the
smallest ``arrival - time_boot`` offset seen so far (the least-delayed sample). Later samples that
queued on the way are dated back by their extra delay. The bound creeps up by 10 us per sample
(0.5 ms/s at 50 Hz) so clock drift and a grown base latency are followed. A constant latency is
invisible to that bound: ``sample_latency_s`` (known for the vehicle) dates every sample that
much earlier, so the timer ticks predict over it.

Measured latency (``measure_latency``): once the caller knows the vehicle's clock on its own
(``clock_offset_s``, from TIMESYNC: :mod:`eso_offboard.timesync`), a sample was measured at
``time_boot + clock_offset_s`` on our clock: each sample is dated so, its own jitter included,
and the timer ticks predict over its true age. The running mean of the ages at arrival
(:data:`AGE_SMOOTHING` per sample, ``sample_age_s``) is the observer's input delay where it
models one (``input_delay_s``, :meth:`Observer.set_input_delay`; the Hölder and the linear ESO
alike): the quantity the class rule sets from the nominal latency
(:func:`eso_offboard.core.observer.gains_for_loop`), now the vehicle's own. The
clock is known to within ``clock_offset_error_s`` (half the round trip it was measured over) and
``time_boot_ms`` to its millisecond, so a sample of next to no latency can measure a slightly
negative age: within that it is dated at its arrival (age 0). An age above ``stale_s / 2``
says the clock is wrong, not the link: that sample is dated as without a clock (counted in
``ignored``). An age below that error says more: the sample arrived before it was stamped on
that clock, so the TIMESYNC clock is not the one ``time_boot_ms`` counts (ArduPilot SITL: its
TIMESYNC answer reads the port's receive-time constraint, several ms before the moment,
``GCS_Common.cpp`` ``timesync_receive_timestamp_ns``). From that sample on, until :meth:`reset`,
every sample is dated as without a clock and the observer keeps its configured input delay:
dated sample by sample instead, the two datings are ``sample_latency_s`` apart and the estimate
jumps between them (counted in ``ignored["clock_contradicted"]``).
"""

from __future__ import annotations

import dataclasses
import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple, Protocol

from eso_offboard.core.attitude_shaping import (
    AttitudeShaping,
    ShapingParams,
    shaped_prediction,
    shaped_reference,
)
from eso_offboard.core.controller import FiniteTimeController
from eso_offboard.core.fence import Fence
from eso_offboard.core.linear_eso import LinearESO, LinearESOParams
from eso_offboard.core.observer import ESOParams, HolderESO
from eso_offboard.core.params import bounded
from eso_offboard.core.ramp import RampedStart
from eso_offboard.core.saturation import ForceLimits, saturate_force
from eso_offboard.core.setpoint import ThrustModel, attitude_thrust_from_force, force_from_attitude_thrust
from eso_offboard.core.time_scaling import TimeScale, TimeScalingParams, feasible_rate, scaled
from eso_offboard.core.trajectories import Hover, Trajectory, TrajectorySample, anchored
from eso_offboard.core.vec3 import ZERO3, Quat, Vec3
from eso_offboard.core.velocity_blend import VelocityBlend
from eso_offboard.samples import PositionSample

ESO_INPUTS = ("applied", "command", "external")
SHAPING_MODES = ("vehicle", "off")
_LEVEL: Quat = (1.0, 0.0, 0.0, 0.0)
_DATING_CREEP_S = 1e-5
AGE_SMOOTHING = 0.02  # weight of a new sample in the mean age (~50 samples, 1 s at 50 Hz)
_DELAY_STEP_S = 0.001  # the ESO's input delay follows the mean age in steps of this
_BOOT_MS_S = 0.001  # time_boot_ms resolution: how far a sample's stamp may be off its moment
THRUST_SCALE_RANGE = (0.5, 2.0)  # the learned realised / modelled thrust stays within this
_SCALE_STEP_MAX = 0.02  # largest relative change of the scale in one sample interval


class Observer(Protocol):
    """What :class:`~eso_offboard.core.observer.HolderESO` and
    :class:`~eso_offboard.core.linear_eso.LinearESO` share."""

    initialized: bool

    def initialize(
        self, pos_ned_m: Sequence[float], vel_ned_m_s: Sequence[float], sigma_m_s2: Sequence[float] = ZERO3
    ) -> None: ...

    def reset(self) -> None: ...

    def update(
        self,
        dt_s: float,
        pos_ned_m: Sequence[float],
        vel_ned_m_s: Sequence[float],
        accel_input_ned_m_s2: Sequence[float],
    ) -> None: ...

    @property
    def sigma_m_s2(self) -> Vec3: ...

    @property
    def input_delay_s(self) -> float:
        """The sample age the applied-force model assumes (0: none modelled)."""
        ...

    def set_input_delay(self, delay_s: float) -> None:
        """The measured sample age, from the next update on."""
        ...


@dataclass(frozen=True)
class ObserverConfig:
    """The ``observer`` config section. ``kind``: ``holder`` (eq. 8), ``linear`` (the
    bandwidth-parameterised baseline) or ``none`` (no disturbance estimate)."""

    kind: str = bounded("holder", choices=("holder", "linear", "none"))
    holder: ESOParams = field(default_factory=ESOParams)
    linear: LinearESOParams = field(default_factory=LinearESOParams)

    def build(self, gravity_m_s2: float) -> Observer | None:
        """The observer ``kind`` names (None for ``none``)."""
        if self.kind == "holder":
            return HolderESO(self.holder, gravity_m_s2=gravity_m_s2)
        if self.kind == "linear":
            return LinearESO(self.linear, gravity_m_s2=gravity_m_s2)
        return None


@dataclass(frozen=True)
class LoopConfig:
    """The ``loop`` config section."""

    eso_input: str = bounded("applied", choices=ESO_INPUTS)
    ref_lead_s: float = bounded(0.0, ge=0.0, le=0.5, doc="feed-forward acceleration taken this far ahead")
    predict: bool = True  # timer ticks predict the state from the last sample to now
    stale_s: float = bounded(0.2, gt=0.0, le=2.0, doc="a sample older than this gives no valid setpoint")
    attitude_max_age_s: float = bounded(0.1, gt=0.0, le=1.0, doc="older attitude: use the command")
    ramp_s: float = bounded(3.0, ge=0.0, le=60.0, doc="a tracked trajectory is eased in over this time")
    sample_latency_s: float = bounded(
        0.0, ge=0.0, le=0.5, doc="known age of a sample at arrival: dated that much earlier"
    )
    measure_latency: bool = True  # with the vehicle's clock known (TIMESYNC), measure that age
    velocity_blend_rad_s: float = bounded(
        0.0, ge=0.0, le=100.0, doc="the observer's velocity is the position's derivative below this (rad/s)"
    )
    hover_thrust_tau_s: float = bounded(
        0.0, ge=0.0, le=60.0, doc="learn the realised / modelled thrust over this time constant (0: off)"
    )
    time_scaling: bool = True  # a tracked trajectory's clock slows where its feed-forward does not fit
    attitude_shaping: str = bounded(
        "off",
        choices=SHAPING_MODES,
        doc="vehicle: predict over the attitude shaping the vehicle reports (ArduPilot ATC_*); off: never",
    )
    time_scale: TimeScalingParams = field(default_factory=TimeScalingParams)


class Setpoint(NamedTuple):
    """One tick's result. Only a ``valid`` one may be sent (``reason`` says why not otherwise);
    an invalid one carries a non-finite thrust so that no guard lets it through."""

    valid: bool
    reason: str
    t_s: float
    q_wxyz: Quat
    thrust: float
    force_ned_n: Vec3  # (23), before saturation
    force_sat_ned_n: Vec3  # after saturation: what the setpoint realises
    sigma_m_s2: Vec3  # the disturbance estimate used
    ref: TrajectorySample | None
    pos_ned_m: Vec3  # the state the controller used (measured, predicted to t_s)
    vel_ned_m_s: Vec3


def _new_setpoint(values: tuple) -> Setpoint:  # type: ignore[type-arg]
    """``Setpoint(*values)`` without the keyword handling of the generated ``__new__``."""
    return tuple.__new__(Setpoint, values)  # type: ignore[type-var, return-value]


def _invalid(t_s: float, reason: str) -> Setpoint:
    return Setpoint(False, reason, t_s, _LEVEL, math.nan, ZERO3, ZERO3, ZERO3, None, ZERO3, ZERO3)


class InputAccumulator:
    """A piecewise-constant acceleration input ``tau/M`` (NED, m/s^2, gravity excluded) and its
    mean over an interval: eq. (8) takes one ``tau/M`` per update, and the vehicle applied several
    over the interval between two samples."""

    __slots__ = ("value", "_t_s", "_ix", "_iy", "_iz", "_span_s")

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.value: Vec3 = ZERO3
        self._t_s: float | None = None
        self._ix = self._iy = self._iz = 0.0
        self._span_s = 0.0

    def set(self, t_s: float, accel_ned_m_s2: Vec3) -> None:
        """From ``t_s`` on the input is ``accel_ned_m_s2``."""
        last = self._t_s
        if last is None:
            self._t_s = t_s
        elif t_s > last:
            h = t_s - last
            v = self.value
            self._ix += v[0] * h
            self._iy += v[1] * h
            self._iz += v[2] * h
            self._span_s += h
            self._t_s = t_s
        self.value = accel_ned_m_s2

    def take_mean(self, t_s: float) -> Vec3:
        """The mean input since the previous take (the current value if no time passed)."""
        last = self._t_s
        if last is None or t_s <= last:
            if last is None:
                self._t_s = t_s
            span = self._span_s
            mean = self.value if span <= 0.0 else (self._ix / span, self._iy / span, self._iz / span)
        else:
            h = t_s - last
            v = self.value
            span = self._span_s + h
            mean = ((self._ix + v[0] * h) / span, (self._iy + v[1] * h) / span, (self._iz + v[2] * h) / span)
            self._t_s = t_s
        self._ix = self._iy = self._iz = 0.0
        self._span_s = 0.0
        return mean


class ControlLoop:
    """Observer (optional) + controller (23) + saturation + force-to-setpoint, driven by samples
    and timer ticks (module docstring). ``estimating=False`` keeps the ESO off until
    :meth:`start_estimation` (the live runner: before engagement the autopilot's own controller
    flies, and our command would teach the ESO a false disturbance)."""

    def __init__(
        self,
        observer: Observer | None,
        controller: FiniteTimeController,
        limits: ForceLimits,
        thrust_model: ThrustModel,
        config: LoopConfig | None = None,
        *,
        estimating: bool = True,
    ) -> None:
        self.observer = observer
        self.controller = controller
        self.limits = limits
        self.thrust_model = thrust_model
        self.config = config if config is not None else LoopConfig()
        self._estimating_default = estimating
        self._inv_mass = 1.0 / controller.mass_kg
        self._g = controller.gravity_m_s2
        self.trajectory: Trajectory | RampedStart | None = None
        self.yaw_rad = 0.0
        self.input = InputAccumulator()
        self.ignored: Counter[str] = Counter()  # samples the loop dropped itself, by reason
        self.observer_errors = 0
        self.fence: Fence | None = None  # clips every reference sample
        self.clipped = 0  # setpoints whose reference the fence clipped
        self.clock_offset_s: float | None = None  # our clock minus the vehicle's (caller: TIMESYNC)
        self.clock_offset_error_s = 0.0  # how far off that offset may be (caller: half its round trip)
        self.time_scale: TimeScale | None = None  # the tracked trajectory's clock (time_scaling)
        self.shaping: AttitudeShaping | None = None  # the vehicle's attitude shaping (set_attitude_shaping)
        self.reset()

    @property
    def config(self) -> LoopConfig:
        return self._config

    @config.setter
    def config(self, config: LoopConfig) -> None:
        self._config = config
        # the hot path reads these (a frozen dataclass attribute costs a dict lookup each time)
        self._stale_s, self._predict, self._lead_s = config.stale_s, config.predict, config.ref_lead_s
        self._external = config.eso_input == "external"
        self._applied = config.eso_input == "applied"
        self.blend = VelocityBlend(config.velocity_blend_rad_s)
        self._scale_tau_s = 0.0 if self._external else config.hover_thrust_tau_s
        self._mass = self.controller.mass_kg

    def reset(self) -> None:
        """Forget the observer state, the samples and the input history (gap, reboot, link loss)."""
        if self.observer is not None:
            self.observer.reset()
        self.estimating = self._estimating_default
        self._pending: tuple[float, PositionSample, Vec3, bool] | None = None  # (dt_s, ...) of _update
        self.sample: PositionSample | None = None
        self.sample_t_s = -math.inf  # when the sample was measured, on the caller's clock
        self._boot_offset_s: float | None = None
        self._clock_contradicted = False  # a sample arrived before its stamp on the TIMESYNC clock
        self.sample_age_s: float | None = None  # measured mean age at arrival (module docstring)
        self.attitude_q: Quat | None = None
        self.attitude_t_s = -math.inf
        self.last: Setpoint | None = None  # the last valid setpoint
        self.input.reset()
        self.blend.reset()
        self.thrust_scale = 1.0  # learned realised / modelled thrust (module docstring)
        self._reset_shaping()

    # -- reference -------------------------------------------------------------------------
    def hold(self, pos_ned_m: Vec3, yaw_rad: float, fence: Fence | None = None) -> None:
        """Hover at ``pos_ned_m`` with yaw ``yaw_rad``, references clipped to ``fence``."""
        self.trajectory = Hover(origin_ned_m=pos_ned_m)
        self.yaw_rad = yaw_rad
        self.fence = fence
        self.time_scale = None

    def track(
        self,
        trajectory: Trajectory,
        start_pos_ned_m: Vec3,
        start_s: float,
        yaw_rad: float,
        ramp_s: float | None = None,
        fence: Fence | None = None,
    ) -> None:
        """Fly ``trajectory`` from ``start_pos_ned_m`` with its clock starting at ``start_s``,
        eased in over ``ramp_s`` (default ``config.ramp_s``; see :mod:`eso_offboard.core.ramp`),
        references clipped to ``fence``. With ``config.time_scaling`` its clock slows where the
        feed-forward does not fit the budget (:mod:`eso_offboard.core.time_scaling`)."""
        ramp = self.config.ramp_s if ramp_s is None else ramp_s
        traj = anchored(trajectory, start_pos_ned_m, start_s)
        self.trajectory = RampedStart(traj, start_s, ramp) if ramp > 0.0 else traj
        self.yaw_rad = yaw_rad
        self.fence = fence
        self.time_scale = None
        if self.config.time_scaling:
            self.time_scale = TimeScale(self.config.time_scale)
            self.time_scale.reset(start_s)

    def follow(self, reference: Trajectory, fence: Fence | None = None) -> None:
        """Fly a live reference as it is (no anchoring, no ramp: it shapes itself), its yaw absolute."""
        self.trajectory, self.yaw_rad, self.fence = reference, 0.0, fence
        self.time_scale = None

    def set_clock_offset(self, offset_s: float | None, error_s: float | None) -> None:
        """Our clock minus the vehicle's (TIMESYNC; None: unknown) and how far off it may be
        (half the round trip it was measured over), for dating samples (module docstring)."""
        self.clock_offset_s, self.clock_offset_error_s = offset_s, error_s or 0.0

    def set_angle_boost(self, on: bool) -> None:
        """The autopilot scales thrust with tilt itself (ArduPilot ``ATC_ANGLE_BOOST``): the
        force-to-setpoint mapping must not do it twice."""
        if on != self.thrust_model.angle_boost:
            self.thrust_model = dataclasses.replace(self.thrust_model, angle_boost=on)

    def set_attitude_shaping(self, params: ShapingParams | None) -> None:
        """The vehicle's attitude shaping (ArduPilot ``AC_AttitudeControl``, read from its
        parameters: :meth:`ShapingParams.from_ardupilot`), or None: none to model. With
        ``config.attitude_shaping = "vehicle"`` the controller then acts on the state predicted
        over it (module docstring, *Attitude shaping*); ``"off"`` ignores it."""
        on = params is not None and self._config.attitude_shaping == "vehicle"
        self.shaping = AttitudeShaping(params) if on and params is not None else None
        self._reset_shaping()

    def _reset_shaping(self) -> None:
        sh = getattr(self, "shaping", None)
        if sh is not None:
            sh.reset(None)
        self._shaping_t_s: float | None = None  # when the shaping model was last advanced
        self._shaping_cmd: tuple[Quat, float] | None = None  # the command it flies (q, thrust)
        self._shaping_sigma: Vec3 | None = None  # sigma^ through the shaping lag

    def start_estimation(self) -> None:
        """(Re)start the ESO from the latest sample: from now on our setpoints are flown."""
        self.estimating = True
        self._reset_shaping()
        if self.observer is not None:
            self.observer.reset()
        if self.sample is not None:
            self._pending = (0.0, self.sample, ZERO3, True)

    def reference(self, t_s: float) -> TrajectorySample | None:
        """The reference for ``t_s`` (on the trajectory's clock as it runs now: time-scaling)."""
        traj, ts = self.trajectory, self.time_scale
        if traj is None:
            return None
        if ts is None:
            return traj.sample(t_s)
        s, rate, accel = ts.at(t_s)
        return scaled(traj.sample(s), rate, accel)

    @property
    def time_rate(self) -> float:
        """The tracked trajectory's clock rate ``s'`` (1: full speed, or not time-scaled)."""
        ts = self.time_scale
        return 1.0 if ts is None else ts.rate

    # -- inputs ----------------------------------------------------------------------------
    def on_attitude(self, q_wxyz: Quat, now_s: float) -> None:
        """The measured attitude (NED -> FRD); a non-finite one is ignored."""
        if not all(math.isfinite(v) for v in q_wxyz):
            self.ignored["attitude_non_finite"] += 1
            return
        self.attitude_q, self.attitude_t_s = q_wxyz, now_s
        last = self.last
        if self._applied and last is not None:
            self.input.set(now_s, self._applied_accel(last.thrust, last.force_sat_ned_n, now_s))

    def set_input(self, now_s: float, accel_ned_m_s2: Vec3) -> None:
        """The applied acceleration from ``now_s`` on (for ``eso_input = "external"``)."""
        self.input.set(now_s, accel_ned_m_s2)

    def on_sample(
        self, sample: PositionSample, now_s: float, *, restart: bool = False, defer_observer: bool = False
    ) -> Setpoint:
        """Take a sample that arrived at ``now_s`` (``restart``: the ESO restarts from it) and
        answer with a setpoint. A sample not newer than the previous one is dropped (counted in
        ``ignored``) unless it restarts the loop."""
        prev = self.sample
        if not restart and prev is not None and sample.time_boot_ms <= prev.time_boot_ms:
            why = "duplicate" if sample.time_boot_ms == prev.time_boot_ms else "out_of_order"
            self.ignored[why] += 1
            return _invalid(now_s, why)
        u = self.input.take_mean(now_s)
        if self._pending is not None:
            self.update_observer()
        fresh = restart or prev is None
        dt = 0.0 if prev is None else (sample.time_boot_ms - prev.time_boot_ms) * 1e-3
        obs_sample = sample
        if self.observer is not None:  # the blend is the observer's input only
            if fresh:
                self.blend.reset()
            vb = self.blend.blend(dt, sample.pos_ned_m, sample.vel_ned_m_s)
            if vb is not sample.vel_ned_m_s:
                obs_sample = PositionSample(sample.time_boot_ms, sample.pos_ned_m, vb)
        if defer_observer:
            self._pending = (dt, obs_sample, u, fresh)
        else:
            self._update(dt, obs_sample, u, fresh)
        offset = now_s - sample.time_boot_ms * 1e-3
        bound = self._boot_offset_s
        if restart or bound is None or offset < bound:
            bound = offset
        else:
            bound = min(offset, bound + _DATING_CREEP_S)
        self._boot_offset_s = bound
        self.sample = sample
        self.sample_t_s = self._measured_at(sample, now_s, bound)
        return self._command(now_s)

    def _measured_at(self, sample: PositionSample, now_s: float, bound_s: float) -> float:
        """When the sample was measured, on our clock (module docstring): by the vehicle's
        clock if it is known, not contradicted and the age plausible, else by the least-delayed
        arrival less ``sample_latency_s``."""
        cfg, offset = self._config, self.clock_offset_s
        tb = sample.time_boot_ms * 1e-3
        if not cfg.measure_latency or offset is None:
            return tb + bound_s - cfg.sample_latency_s
        if self._clock_contradicted:
            self.ignored["clock_contradicted"] += 1
            return tb + bound_s - cfg.sample_latency_s
        age = now_s - (tb + offset)
        if age < 0.0:
            if age < -(self.clock_offset_error_s + _BOOT_MS_S):
                # arrived before it was stamped on that clock: not the samples' clock
                self._clock_contradicted = True
                self.ignored["clock_contradicted"] += 1
                return tb + bound_s - cfg.sample_latency_s
            age = 0.0  # within what the clock can tell: it arrived as it was measured
        if age > 0.5 * cfg.stale_s:
            self.ignored["age_implausible"] += 1
            return tb + bound_s - cfg.sample_latency_s
        prev = self.sample_age_s
        mean = self.sample_age_s = age if prev is None else prev + AGE_SMOOTHING * (age - prev)
        obs = self.observer
        if obs is not None and obs.input_delay_s > 0.0:
            if abs(obs.input_delay_s - mean) >= _DELAY_STEP_S:
                obs.set_input_delay(max(_DELAY_STEP_S, round(mean / _DELAY_STEP_S) * _DELAY_STEP_S))
        return now_s - age

    def update_observer(self) -> None:
        """Run the queued ESO update (see :meth:`on_sample`); no-op if none is queued. A
        non-finite input restarts the ESO from the sample (counted in ``observer_errors``)."""
        pending, self._pending = self._pending, None
        if pending is not None:
            self._update(*pending)

    def _update(self, dt_s: float, sample: PositionSample, u: Vec3, restart: bool) -> None:
        obs = self.observer
        if obs is None or not self.estimating:
            return
        if restart or not obs.initialized:
            obs.initialize(sample.pos_ned_m, sample.vel_ned_m_s)
            return
        try:
            obs.update(dt_s, sample.pos_ned_m, sample.vel_ned_m_s, u)
        except ValueError:
            self.observer_errors += 1
            obs.reset()
            obs.initialize(sample.pos_ned_m, sample.vel_ned_m_s)
            return
        if self._scale_tau_s > 0.0 and u[2] < -0.5 * self._g:  # thrust well up: the scale shows in z
            step = dt_s / self._scale_tau_s * obs.sigma_m_s2[2] / u[2]
            step = max(-_SCALE_STEP_MAX, min(_SCALE_STEP_MAX, step))
            lo, hi = THRUST_SCALE_RANGE
            self.thrust_scale = max(lo, min(hi, self.thrust_scale * (1.0 + step)))

    def _applied_accel(self, thrust: float, force_sat: Vec3, now_s: float) -> Vec3:
        im = self._inv_mass
        q = self.attitude_q
        if self._applied and q is not None and now_s - self.attitude_t_s <= self._config.attitude_max_age_s:
            f = force_from_attitude_thrust(q, thrust, self.thrust_model)
            im *= self.thrust_scale  # the modelled force of the sent thrust, as realised
        else:
            f = force_sat  # what the setpoint was computed to realise
        return (f[0] * im, f[1] * im, f[2] * im)

    # -- output ----------------------------------------------------------------------------
    @property
    def sigma_m_s2(self) -> Vec3:
        obs = self.observer
        return obs.sigma_m_s2 if obs is not None and self.estimating and obs.initialized else ZERO3

    def fresh(self, now_s: float) -> bool:
        """A sample measured within ``stale_s`` of ``now_s`` (dated, see the module docstring)."""
        return now_s - self.sample_t_s <= self.config.stale_s

    def on_timer(self, now_s: float) -> Setpoint:
        """The setpoint for ``now_s`` from the state predicted from the last sample."""
        self.update_observer()
        return self._command(now_s)

    def _command(self, now_s: float) -> Setpoint:
        s = self.sample
        if s is None:
            return _invalid(now_s, "no sample")
        traj = self.trajectory
        if traj is None:
            return _invalid(now_s, "no reference")
        age = now_s - self.sample_t_s
        if age > self._stale_s:
            return _invalid(now_s, "stale")
        obs = self.observer
        sigma = obs.sigma_m_s2 if obs is not None and self.estimating and obs.initialized else ZERO3
        p, v = s.pos_ned_m, s.vel_ned_m_s
        if self._predict and age > 0.0:
            u = self.input.value
            ax, ay, az = sigma[0] + u[0], sigma[1] + u[1], sigma[2] + u[2] + self._g
            h2 = 0.5 * age * age
            p = (p[0] + v[0] * age + ax * h2, p[1] + v[1] * age + ay * h2, p[2] + v[2] * age + az * h2)
            v = (v[0] + ax * age, v[1] + ay * age, v[2] + az * age)
        horizon, pc, vc = 0.0, p, v
        if self.shaping is not None:  # the state the shaped tilt takes it to (attitude_shaping.py)
            lag = self.shaping.params.input_tc_s
            t0 = self._shaping_t_s
            a = self._shaped_accel(now_s)
            sf = self._shaping_sigma
            if sf is None or t0 is None:
                sf = sigma
            elif now_s > t0:  # sigma^ through the same lag as the command that compensates it
                k = min(1.0, (now_s - t0) / lag)
                sf = (sf[0] + k * (sigma[0] - sf[0]), sf[1] + k * (sigma[1] - sf[1]), sf[2])
            self._shaping_sigma = sf
            if a is not None:
                # the displacement over the horizon from the ESO's model-based velocity where it
                # has one (the measured velocity's noise times the horizon otherwise)
                vm = obs.vel_ned_m_s if isinstance(obs, HolderESO | LinearESO) and obs.initialized else v
                horizon = lag
                pc, vc = shaped_prediction(p, v, vm, (a[0] + sf[0], a[1] + sf[1]), horizon)
        ts = self.time_scale
        if ts is None:
            ref = traj.sample(now_s)
            acc_now = ref.acc_ned_m_s2
            if self._lead_s > 0.0:  # feed-forward acceleration from slightly ahead (attitude lag)
                ref = ref._replace(acc_ned_m_s2=traj.sample(now_s + self._lead_s).acc_ned_m_s2)
            if horizon > self._lead_s:  # the feed-forward from at least the shaping's lag ahead
                ff = traj.sample(now_s + horizon).acc_ned_m_s2
            path_acc = ZERO3
        else:  # the trajectory on its own clock s(t) (core/time_scaling.py)
            s_t, rate, accel = ts.advance(now_s)
            raw = traj.sample(s_t)
            ref = scaled(raw, rate, accel)
            acc_now = ref.acc_ned_m_s2
            path_acc = raw.acc_ned_m_s2
            if self._lead_s > 0.0:
                ahead = traj.sample(s_t + rate * self._lead_s)
                path_acc = ahead.acc_ned_m_s2
                ref = ref._replace(acc_ned_m_s2=scaled(ahead, rate, accel).acc_ned_m_s2)
            if horizon > self._lead_s:
                ff = scaled(traj.sample(s_t + rate * horizon), rate, accel).acc_ned_m_s2
        if self.fence is not None:
            ref, clipped = self.fence.clip(ref)
            self.clipped += clipped
            if clipped:
                acc_now = ref.acc_ned_m_s2
        ref_c = ref
        if horizon > 0.0:  # the reference predicted as the state is (attitude_shaping.py)
            ff_now = ff if horizon > self._lead_s else ref.acc_ned_m_s2
            ref_c = shaped_reference(ref, acc_now, ff_now, horizon)
        force = self.controller.force_ned_n(pc, vc, ref_c, sigma)
        fs = saturate_force(force, self.limits)
        if ts is not None:  # the rate for the next interval: the feed-forward within the budget
            tp = self._config.time_scale
            used = sigma if self.controller.use_disturbance_estimate else ZERO3
            ts.steer(feasible_rate(path_acc, used, self.limits, self._mass, self._g, tp.share, tp.min_rate))
        k = self.thrust_scale
        f_ask = fs if k == 1.0 else (fs[0] / k, fs[1] / k, fs[2] / k)
        q, thrust = attitude_thrust_from_force(f_ask, self.yaw_rad + ref.yaw_rad, self.thrust_model)
        if not self._external:
            self.input.set(now_s, self._applied_accel(thrust, fs, now_s))
        if self.shaping is not None:
            self._shaping_cmd = (q, thrust)
        sp = _new_setpoint((True, "", now_s, q, thrust, force, fs, sigma, ref, p, v))
        self.last = sp
        return sp

    def _shaped_accel(self, now_s: float) -> Vec3 | None:
        """The acceleration (NED, m/s^2, gravity and sigma^ excluded) the vehicle flies now: the
        last command's thrust along the attitude the shaping model reached from the commands
        (None before a command of ours was flown)."""
        sh, cmd, t0 = self.shaping, self._shaping_cmd, self._shaping_t_s
        assert sh is not None
        self._shaping_t_s = now_s
        if cmd is None or not self.estimating:
            if self.attitude_q is not None:  # the vehicle flies its own command: start from it
                sh.reset(self.attitude_q)
            self._shaping_cmd = None
            return None
        q_cmd, thrust = cmd
        if sh.target is None:
            sh.reset(self.attitude_q if self.attitude_q is not None else q_cmd)
        q = sh.update(now_s - t0, q_cmd) if t0 is not None and now_s > t0 else sh.target
        assert q is not None
        f = force_from_attitude_thrust(q, thrust, self.thrust_model)
        im = self._inv_mass * self.thrust_scale
        return (f[0] * im, f[1] * im, f[2] * im)
