"""Estimation and control between the link and the setpoint: pure, times as arguments.

Two kinds of tick share one controller (this is how a fixed rate and a low latency coexist,
QUALITY.md S2/S3):

- **sample tick** (:meth:`ControlLoop.on_sample`, :meth:`ControlLoop.command` with
  ``defer_observer``, then :meth:`ControlLoop.update_observer`): a fresh, accepted
  ``LOCAL_POSITION_NED`` is answered with a setpoint at once (no waiting for the next timer
  tick), then advances the ESO (8) over the vehicle's own ``time_boot_ms`` interval since the
  previous sample with the mean acceleration input applied over that interval;
- **timer tick** (:meth:`ControlLoop.command` alone, at the fixed rate): the state is predicted
  from the last sample to now with the model the ESO uses (``a = sigma^ + g + tau/M``) and a
  setpoint is computed from the prediction. The ESO itself only moves on measurements.

ESO input (DESIGN.md section 1, issue item 2): ``eso_input = "command"`` feeds ``tau/M`` with the
saturated commanded force; ``"applied"`` feeds the commanded thrust along the *measured*
attitude (``ATTITUDE_QUATERNION``), which is what the vehicle really applied while its attitude
loop lags (falls back to the command while no fresh attitude is known).

``ref_lead_s`` takes the feed-forward acceleration of the reference from that much ahead (the
attitude that realises it needs the attitude loop's lag to arrive); position and velocity
references stay at ``now``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from eso_offboard.core.controller import FiniteTimeController
from eso_offboard.core.pipeline import Observer
from eso_offboard.core.saturation import ForceLimits, saturate_force
from eso_offboard.core.setpoint import ThrustModel, attitude_thrust_from_force, force_from_attitude_thrust
from eso_offboard.core.trajectories import Hover, Trajectory, TrajectorySample, anchored
from eso_offboard.core.vec3 import ZERO3, Quat, Vec3
from eso_offboard.runner.ramp import RampedStart
from eso_offboard.samples import PositionSample

ATTITUDE_MAX_AGE_S = 0.1


@dataclass(frozen=True, slots=True)
class Command:
    """One computed setpoint and what produced it (for the record and the GCS)."""

    t_s: float
    q_wxyz: Quat
    thrust: float
    force_ned_n: Vec3
    force_sat_ned_n: Vec3
    sigma_m_s2: Vec3
    ref: TrajectorySample
    pos_ned_m: Vec3  # the state the controller used (measured, predicted to t_s)
    vel_ned_m_s: Vec3


class ControlLoop:
    def __init__(
        self,
        observer: Observer | None,
        controller: FiniteTimeController,
        limits: ForceLimits,
        thrust_model: ThrustModel,
        *,
        eso_input: str = "applied",
        ref_lead_s: float = 0.0,
        predict: bool = True,
    ) -> None:
        if eso_input not in ("applied", "command"):
            raise ValueError(f"eso_input must be 'applied' or 'command', got {eso_input!r}")
        self.observer = observer
        self.controller = controller
        self.limits = limits
        self.thrust_model = thrust_model
        self.eso_input = eso_input
        self.ref_lead_s = ref_lead_s
        self.predict = predict
        self._inv_mass = 1.0 / controller.mass_kg
        self._g = controller.gravity_m_s2
        self.trajectory: Trajectory | RampedStart | None = None
        self.yaw_rad = 0.0
        self.reset()

    def reset(self) -> None:
        """Forget the observer state, the samples and the input history (gap, reboot, hb loss)."""
        if self.observer is not None:
            self.observer.reset()
        self.estimating = False
        self._pending: tuple[PositionSample | None, PositionSample, Vec3, bool] | None = None
        self.sample: PositionSample | None = None
        self.sample_t_s = 0.0  # when the sample was measured, on our clock (see on_sample)
        self._boot_offset_s: float | None = None
        self.attitude_q: Quat | None = None
        self.attitude_t_s = -math.inf
        self.last: Command | None = None
        self._u: Vec3 = ZERO3  # acceleration input tau/M applied since _u_t_s
        self._u_t_s: float | None = None
        self._u_int: list[float] = [0.0, 0.0, 0.0]  # integral of u since the last sample
        self._u_int_s = 0.0

    # -- reference -------------------------------------------------------------------------
    def hold(self, pos_ned_m: Vec3, yaw_rad: float) -> None:
        self.trajectory = Hover(origin_ned_m=pos_ned_m)
        self.yaw_rad = yaw_rad

    def track(
        self,
        trajectory: Trajectory,
        start_pos_ned_m: Vec3,
        start_s: float,
        yaw_rad: float,
        ramp_s: float = 0.0,
    ) -> None:
        """Fly ``trajectory`` from ``start_pos_ned_m`` with its clock starting at ``start_s``
        (eased in over ``ramp_s``, see :mod:`eso_offboard.runner.ramp`)."""
        traj = anchored(trajectory, start_pos_ned_m, start_s)
        self.trajectory = RampedStart(traj, start_s, ramp_s) if ramp_s > 0.0 else traj
        self.yaw_rad = yaw_rad

    def start_estimation(self) -> None:
        """(Re)start the ESO from the latest sample: from now on our setpoints are what the vehicle
        flies, so the command is a valid observer input (before, the autopilot's own controller
        flew and the command would teach the ESO a false disturbance)."""
        self.estimating = True
        if self.observer is not None:
            self.observer.reset()
        if self.sample is not None:  # initialise from the latest sample at the next update
            self._pending = (None, self.sample, ZERO3, True)

    def reference(self, t_s: float) -> TrajectorySample:
        assert self.trajectory is not None
        return self.trajectory.sample(t_s)

    # -- inputs ----------------------------------------------------------------------------
    def on_attitude(self, q_wxyz: Quat, now_s: float) -> None:
        self.attitude_q, self.attitude_t_s = q_wxyz, now_s
        if self.eso_input == "applied" and self.last is not None:
            self._set_input(now_s, self._applied_accel(self.last.thrust, self.last.force_sat_ned_n, now_s))

    def on_sample(self, sample: PositionSample, now_s: float, restart: bool) -> None:
        """Take an accepted sample (``restart``: the ESO restarts from it): date it and queue the
        ESO update over the interval since the previous sample. The update runs in
        :meth:`update_observer`, which :meth:`command` calls first unless told to defer it: the
        runner answers a fresh sample with a setpoint (using the sigma^ of the previous update,
        20 ms old) and advances the ESO after the datagram has left."""
        self._accumulate(now_s)
        if self._u_int_s > 0.0:
            k = 1.0 / self._u_int_s
            u = (self._u_int[0] * k, self._u_int[1] * k, self._u_int[2] * k)
        else:
            u = self._u
        if self._pending is not None:
            self.update_observer()
        self._pending = (self.sample, sample, u, restart)
        self._u_int = [0.0, 0.0, 0.0]
        self._u_int_s = 0.0
        # When was it measured, on our clock? The smallest (arrival - time_boot) seen so far is
        # the least-delayed sample; later ones that queued somewhere are dated back by their extra
        # delay (a late sample at 5 m/s would otherwise cost 5 mm per ms). The bound creeps up by
        # 10 us per sample (0.5 ms/s) so clock drift and a grown base latency are followed.
        offset = now_s - sample.time_boot_ms * 1e-3
        if restart or self._boot_offset_s is None or offset < self._boot_offset_s:
            self._boot_offset_s = offset
        else:
            self._boot_offset_s = min(offset, self._boot_offset_s + 1e-5)
        self.sample = sample
        self.sample_t_s = sample.time_boot_ms * 1e-3 + self._boot_offset_s

    def update_observer(self) -> None:
        """Run the queued ESO update (see :meth:`on_sample`); no-op if none is queued."""
        pending, self._pending = self._pending, None
        obs = self.observer
        if pending is None or obs is None or not self.estimating:
            return
        prev, sample, u, restart = pending
        if restart or prev is None or not obs.initialized:
            obs.initialize(sample.pos_ned_m, sample.vel_ned_m_s)
        else:
            obs.update(
                (sample.time_boot_ms - prev.time_boot_ms) * 1e-3, sample.pos_ned_m, sample.vel_ned_m_s, u
            )

    def _accumulate(self, now_s: float) -> None:
        if self._u_t_s is not None and now_s > self._u_t_s:
            h = now_s - self._u_t_s
            u = self._u
            self._u_int[0] += u[0] * h
            self._u_int[1] += u[1] * h
            self._u_int[2] += u[2] * h
            self._u_int_s += h
        self._u_t_s = now_s

    def _set_input(self, now_s: float, u: Vec3) -> None:
        self._accumulate(now_s)
        self._u = u

    def _applied_accel(self, thrust: float, force_sat: Vec3, now_s: float) -> Vec3:
        im = self._inv_mass
        if (
            self.eso_input == "applied"
            and self.attitude_q is not None
            and now_s - self.attitude_t_s <= ATTITUDE_MAX_AGE_S
        ):
            f = force_from_attitude_thrust(self.attitude_q, thrust, self.thrust_model)
        else:
            f = force_sat
        return (f[0] * im, f[1] * im, f[2] * im)

    # -- output ----------------------------------------------------------------------------
    @property
    def sigma_m_s2(self) -> Vec3:
        obs = self.observer
        return obs.sigma_m_s2 if obs is not None and self.estimating and obs.initialized else ZERO3

    def command(self, now_s: float, defer_observer: bool = False) -> Command:
        """The setpoint for ``now_s`` (needs a sample and a reference)."""
        if not defer_observer:
            self.update_observer()
        s = self.sample
        assert s is not None and self.trajectory is not None
        sigma = self.sigma_m_s2
        p, v = s.pos_ned_m, s.vel_ned_m_s
        age = now_s - self.sample_t_s
        if self.predict and age > 0.0:
            u = self._u
            ax, ay, az = sigma[0] + u[0], sigma[1] + u[1], sigma[2] + u[2] + self._g
            h2 = 0.5 * age * age
            p = (p[0] + v[0] * age + ax * h2, p[1] + v[1] * age + ay * h2, p[2] + v[2] * age + az * h2)
            v = (v[0] + ax * age, v[1] + ay * age, v[2] + az * age)
        ref = self.trajectory.sample(now_s)
        if self.ref_lead_s > 0.0:  # feed-forward acceleration from slightly ahead (attitude lag)
            ref = ref._replace(acc_ned_m_s2=self.trajectory.sample(now_s + self.ref_lead_s).acc_ned_m_s2)
        force = self.controller.force_ned_n(p, v, ref, sigma)
        fs = saturate_force(force, self.limits)
        q, thrust = attitude_thrust_from_force(fs, self.yaw_rad + ref.yaw_rad, self.thrust_model)
        self._set_input(now_s, self._applied_accel(thrust, fs, now_s))
        cmd = Command(now_s, q, thrust, force, fs, sigma, ref, p, v)
        self.last = cmd
        return cmd
