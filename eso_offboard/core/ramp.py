"""A smooth start for any trajectory: its clock is eased in from rest.

Starting the paper's helix (24) at full speed from a hover asks for a 5 m/s velocity step,
which saturates a 35-degree-tilt vehicle and can throw it off the helix for good. The live runner
therefore runs the trajectory on a warped clock ``tau(t)`` whose rate rises smoothly from 0 to 1
over ``ramp_s`` (``tau' = 3x^2 - 2x^3``, ``x = t / ramp_s``), then ``tau = t - ramp_s / 2``: the
reference starts at rest where the vehicle hovers and, after the ramp, is the original trajectory
delayed by ``ramp_s / 2``. Velocity and acceleration follow by the chain rule, so the
feed-forward stays exact: ``v = p'(tau) tau'``, ``a = p''(tau) tau'^2 + p'(tau) tau''``.
"""

from __future__ import annotations

from dataclasses import dataclass

from eso_offboard.core.trajectories import Trajectory, TrajectorySample


@dataclass(frozen=True)
class RampedStart:
    inner: Trajectory
    start_s: float
    ramp_s: float

    def warp(self, t_s: float) -> tuple[float, float, float]:
        """``(tau, tau', tau'')`` at runner time ``t_s``."""
        t = t_s - self.start_s
        T = self.ramp_s
        if t <= 0.0:
            return 0.0, 0.0, 0.0
        if t >= T or T <= 0.0:
            return t - 0.5 * T, 1.0, 0.0
        x = t / T
        return T * (x**3 - 0.5 * x**4), 3.0 * x * x - 2.0 * x**3, (6.0 * x - 6.0 * x * x) / T

    def sample(self, t_s: float) -> TrajectorySample:
        tau, d1, d2 = self.warp(t_s)
        p, v, a, yaw = self.inner.sample(self.inner.start_s + tau)
        d1s = d1 * d1
        return TrajectorySample(
            p,
            (v[0] * d1, v[1] * d1, v[2] * d1),
            (a[0] * d1s + v[0] * d2, a[1] * d1s + v[1] * d2, a[2] * d1s + v[2] * d2),
            yaw,
        )
