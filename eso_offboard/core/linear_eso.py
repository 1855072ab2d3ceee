"""Linear extended state observer, the baseline to compare the Hölder ESO (8) against.

The classic bandwidth-parameterised third-order ESO on each axis (Gao's parameterisation: all
three observer poles at ``-w``, gains ``3w, 3w^2, w^3``) driven by the position measurement::

    eta^'   = mu^ + 3w (eta - eta^)
    mu^'    = sigma^ + g + tau/M + 3w^2 (eta - eta^)
    sigma^' = w^3 (eta - eta^)

The velocity measurement is used to initialise the observer and for the sub-step interpolation
only (the classic form feeds back position alone). Same interface as
:class:`~eso_offboard.core.observer.HolderESO`, and the same information: ``tau/M`` goes through
the same applied-force model (:class:`~eso_offboard.core.observer.AppliedInput`: the motor lag
``input_lag_s`` and the sample's age ``input_delay_s``, which the loop replaces with the measured
age as it does the Hölder ESO's).

Bandwidth rule (:func:`linear_gains_for_loop`): ``w = beta / tau_u`` with the same lag budget
``tau_u`` as the Hölder ESO's rule (:func:`~eso_offboard.core.observer.gains_for_loop`) and a
factor ``beta`` of its own per vehicle class (:data:`LINEAR_BETA`).

Discretisation: backward (implicit) Euler per sub-step, solved in closed form
(``eps+ = (eta+ - eta^ - h mu^ - h^2 (sigma^ + g + u)) / (1 + w h)^3``), so the step is stable for
every ``h``; sub-stepping rule as for the Hölder ESO: ``n = ceil(dt / max_substep_s)`` capped at
``max_substeps``, with the measurement interpolated (cubic Hermite position, linear velocity).
For a constant acceleration the disturbance estimate is exact at steady state and the velocity
estimate lags by ``h a / 2``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

from eso_offboard.core.observer import AppliedInput, ModelledInput, lag_budget_s
from eso_offboard.core.params import ParamError, bounded, check_params
from eso_offboard.core.vec3 import ZERO3, Vec3, as_vec3


@dataclass(frozen=True, slots=True)
class LinearESOParams:
    """Bandwidth ``w`` (rad/s): observer gains ``3w, 3w^2, w^3``; the applied-force model as
    :class:`~eso_offboard.core.observer.ESOParams`'s."""

    bandwidth_rad_s: float = bounded(10.0, gt=0.0, doc="observer bandwidth w (rad/s)")
    max_substep_s: float = bounded(0.005, gt=0.0, doc="longest integration sub-step (s)")
    max_substeps: int = bounded(16, ge=1, doc="cap on sub-steps per update")
    input_lag_s: float = bounded(0.0, ge=0.0, doc="first-order lag of the thrust magnitude in tau/M (s)")
    input_delay_s: float = bounded(0.0, ge=0.0, le=1.0, doc="age of a sample at its arrival (s)")

    def __post_init__(self) -> None:
        check_params(self)


LINEAR_BETA: dict[str, float] = {"micro": 1.6, "quad250": 1.2, "racer": 0.8, "quad2kg": 1.6, "hexa8kg": 2.5}
"""Bandwidth factor ``beta`` of the linear ESO per bundled vehicle class (``w = beta / tau_u``):
the best of a sweep over ``beta`` with the class flown against the mock
(``scripts/benchmarks/linear_eso_sweep.py``, docs/robustness.md section 3)."""


def linear_gains_for_loop(
    motor_lag_s: float,
    delay_s: float,
    sample_period_s: float,
    beta: float = 1.2,
    delay_margin_s: float = 0.02,
    base: LinearESOParams | None = None,
) -> LinearESOParams:
    """The linear ESO's parameters for a loop with motor lag ``motor_lag_s``, nominal sample
    delay ``delay_s`` and sample period ``sample_period_s``: ``w = beta / tau_u`` with the lag
    budget ``tau_u`` of the Hölder rule (:func:`~eso_offboard.core.observer.lag_budget_s`), and
    the same input model (``input_lag_s = motor_lag_s``, ``input_delay_s = delay_s``). All three
    poles of the linear error system sit at ``-w``, so ``w`` is its bandwidth, as ``omega0`` is the
    Hölder ESO's inside its ball."""
    if not (
        motor_lag_s >= 0.0
        and delay_s >= 0.0
        and delay_margin_s >= 0.0
        and sample_period_s > 0.0
        and beta > 0.0
    ):
        raise ParamError("linear_gains_for_loop", "need lags >= 0, sample_period_s > 0, beta > 0")
    tau_u = lag_budget_s(motor_lag_s, delay_s, sample_period_s, delay_margin_s)
    return dataclasses.replace(
        base if base is not None else LinearESOParams(),
        bandwidth_rad_s=beta / tau_u,
        input_lag_s=motor_lag_s,
        input_delay_s=delay_s,
    )


class LinearESO(ModelledInput):
    """Linear ESO with the same interface as :class:`HolderESO` (``psi`` is ``eta~`` here)."""

    __slots__ = ("params", "gravity_m_s2", "initialized", "_a", "_b", "_c", "_pe", "_pm", "_input")

    def __init__(self, params: LinearESOParams | None = None, gravity_m_s2: float = 9.8) -> None:
        self.params = params if params is not None else LinearESOParams()
        if not (math.isfinite(gravity_m_s2) and gravity_m_s2 >= 0.0):
            raise ParamError("gravity_m_s2", f"must be finite and >= 0, got {gravity_m_s2!r}")
        self.gravity_m_s2 = float(gravity_m_s2)
        self._input = AppliedInput(self.params.input_lag_s, self.params.input_delay_s)
        self.reset()

    def model_input(self, dt_s: float, accel_input_ned_m_s2: Sequence[float]) -> Vec3:
        """The acceleration the vehicle applied over the interval (``AppliedInput.apply``)."""
        return self._input.apply(dt_s, accel_input_ned_m_s2)

    def reset(self) -> None:
        self.initialized = False
        self._a = [0.0, 0.0, 0.0]
        self._b = [0.0, 0.0, 0.0]
        self._c = [0.0, 0.0, 0.0]
        self._pe: Vec3 = ZERO3
        self._pm: Vec3 = ZERO3
        self._input.reset()

    def initialize(
        self, pos_ned_m: Sequence[float], vel_ned_m_s: Sequence[float], sigma_m_s2: Sequence[float] = ZERO3
    ) -> None:
        e = as_vec3(pos_ned_m, "pos_ned_m")
        m = as_vec3(vel_ned_m_s, "vel_ned_m_s")
        s = as_vec3(sigma_m_s2, "sigma_m_s2")
        self._a, self._b, self._c = list(e), list(m), list(s)
        self._pe, self._pm = e, m
        self._input.reset()
        self.initialized = True

    def update(
        self,
        dt_s: float,
        pos_ned_m: Sequence[float],
        vel_ned_m_s: Sequence[float],
        accel_input_ned_m_s2: Sequence[float],
    ) -> None:
        """Integrate over ``dt_s`` up to the new measurement; same contract as ``HolderESO.update``."""
        e1 = as_vec3(pos_ned_m, "pos_ned_m", finite=False)
        m1 = as_vec3(vel_ned_m_s, "vel_ned_m_s", finite=False)
        u = as_vec3(accel_input_ned_m_s2, "accel_input_ned_m_s2", finite=False)
        chk = dt_s + sum(e1) + sum(m1) + sum(u)
        if not (dt_s > 0.0 and chk - chk == 0.0):
            raise ValueError(
                f"LinearESO.update: need dt_s > 0 and finite inputs, got dt_s={dt_s!r}, "
                f"pos={e1}, vel={m1}, accel={u}"
            )
        if not self.initialized:
            self.initialize(e1, m1)
            return
        if self._input.on:
            u = self._input.apply(dt_s, u)
        p = self.params
        n = min(math.ceil(dt_s / p.max_substep_s), p.max_substeps)
        h = dt_s / n
        w = p.bandwidth_rad_s
        inv = 1.0 / (1.0 + w * h) ** 3
        l1, l2, l3 = 3.0 * w, 3.0 * w * w, w**3
        e0, m0 = self._pe, self._pm
        v = (u[0], u[1], u[2] + self.gravity_m_s2)
        for ax in range(3):
            a, b, c = self._a[ax], self._b[ax], self._c[ax]
            for i in range(1, n + 1):
                s = i / n
                s2 = s * s
                e = (
                    e0[ax]
                    + s2 * (3.0 - 2.0 * s) * (e1[ax] - e0[ax])
                    + dt_s * ((s2 * s - 2.0 * s2 + s) * m0[ax] + (s2 * s - s2) * m1[ax])
                )
                eps = (e - a - h * b - h * h * (c + v[ax])) * inv
                c = c + h * l3 * eps
                b = b + h * (c + v[ax] + l2 * eps)
                a = a + h * (b + l1 * eps)
            self._a[ax], self._b[ax], self._c[ax] = a, b, c
        self._pe, self._pm = e1, m1

    @property
    def pos_ned_m(self) -> Vec3:
        return (self._a[0], self._a[1], self._a[2])

    @property
    def vel_ned_m_s(self) -> Vec3:
        return (self._b[0], self._b[1], self._b[2])

    @property
    def sigma_m_s2(self) -> Vec3:
        return (self._c[0], self._c[1], self._c[2])

    @property
    def pos_residual_m(self) -> Vec3:
        return (self._pe[0] - self._a[0], self._pe[1] - self._a[1], self._pe[2] - self._a[2])

    @property
    def vel_residual_m_s(self) -> Vec3:
        return (self._pm[0] - self._b[0], self._pm[1] - self._b[1], self._pm[2] - self._b[2])

    @property
    def psi(self) -> Vec3:
        """The innovation the linear ESO feeds back: ``eta~``."""
        return self.pos_residual_m
