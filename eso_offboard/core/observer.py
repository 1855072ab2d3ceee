"""The Hölder-continuous finite-time extended state observer, eq. (8) of Wang & Sanyal.

Model (7): ``eta' = mu``, ``mu' = sigma + g + tau/M``, ``sigma' = delta``. With position ``eta``
and velocity ``mu`` measured, ``eta~ = eta - eta^``, ``mu~ = mu - mu^`` and the residual
``psi = eta~ + kappa mu~`` (the paper does not print it; it is the linear combination with
coefficients {1, kappa} that turns (10) into (12)), the observer (8) is::

    eta^'   = mu^ + k1 |psi|^(alpha-1) psi
    mu^'    = sigma^ + g + tau/M + mu~/kappa + (k2/kappa) |psi|^(alpha-1) psi
    sigma^' = k3 |psi|^(2 alpha - 2) psi                          1/2 < alpha < 1

with Euclidean vector norms (not per-axis signs). Its error dynamics (12) are
``psi' = kappa sigma~ - (k1+k2)|psi|^(alpha-1) psi``, ``sigma~' = -k3 |psi|^(2alpha-2) psi + delta``.
Only ``(psi, sigma~)`` converge in finite time (Theorem 3); on ``psi = 0`` the remaining error
obeys ``mu~' = -mu~/kappa``, so ``eta~`` and ``mu~`` individually decay exponentially with time
constant ``kappa`` seconds.

Discretisation (``update``)
---------------------------
The Hölder gain ``|psi|^(alpha-1)`` is unbounded as ``psi -> 0``, so explicit Euler chatters in a
band ``|psi| ~ (h/0.08)^(1/(1-alpha))`` for the paper's gains (measured on (12): 3e-7 m and
``|sigma~|`` 3e-5 m/s^2 at h = 4 ms; 1e-3 m and 0.017 m/s^2 at 20 ms). ``update``
instead uses a *linearly implicit* Euler step: over a sub-step of length ``h`` the Hölder gain
``gamma = |psi_pred|^(alpha-1)`` is frozen at the explicit prediction ``psi_pred`` and the
resulting linear system is solved in closed form (it reduces to one scalar division because
``eta^ + kappa mu^`` does not depend on ``mu^``)::

    psi+    = psi_pred / (1 + h (k1+k2) gamma + h^2 kappa k3 gamma^2)
    sigma^+ = sigma^ + h k3 gamma^2 psi+
    mu^+    = (mu^ + h (sigma^+ + g + u + mu+/kappa + (k2/kappa) gamma psi+)) / (1 + h/kappa)
    eta^+   = eta+ + kappa (mu+ - mu^+) - psi+

where ``eta+, mu+`` is the measurement at the end of the sub-step, interpolated between the
previous and the new sample (cubic Hermite in position using both velocities, linear in
velocity), and the measured velocity is integrated with the trapezoidal rule. Properties:
unconditionally stable for every ``h`` (each frozen-gain step is a contraction); no discrete
chattering band (as ``psi -> 0`` the step converges super-linearly to exactly 0 instead of
overshooting); exact for a plant with piecewise-constant acceleration (a correct estimate is a
fixed point); ``psi = 0`` gives exact zeros, never NaN.

Sub-stepping rule: a period ``dt`` is split into ``n = ceil(dt / max_substep_s)`` equal
sub-steps, at most ``max_substeps`` (then ``h = dt / max_substeps``). Stability does not depend
on ``h``; accuracy does: the effective bandwidth of (12) at error scale ``r`` is about
``22 r^(alpha-1)`` rad/s for the paper's gains, and ``h`` at or below ~5 ms keeps the implicit
step's damping error small for errors above a centimetre. The default ``max_substep_s = 5 ms``
gives one sub-step at 250 Hz and four at 50 Hz.

Bounded Hölder gain (``ball_m = r0``)
-------------------------------------
In (8) the injection gains ``|psi|^(alpha-1)`` and ``|psi|^(2alpha-2)`` grow without bound as
``psi -> 0``; linearised at error scale ``r`` the error system (12) has its poles at
``r^(alpha-1)`` times the roots of ``s^2 + (k1+k2) s + kappa k3``, natural frequency
``omega(r) = sqrt(kappa k3) r^(alpha-1)``. A loop whose applied force lags the modelled one by
``tau_u`` (motor lag, sample delay, half a sample period) supports a bandwidth of order
``1/tau_u`` only, so at the amplitude ``r*`` where ``omega(r*) ~ 1/tau_u`` the unbounded gain
settles into a limit cycle. With ``r0 > 0`` the norm is regularised as the controller
regularises its own (a square added under the power)::

    gamma(psi) = (|psi|^2 + r0^2)^((alpha-1)/2)
    eta^'   = mu^ + k1 gamma psi
    mu^'    = sigma^ + g + tau/M + mu~/kappa + (k2/kappa) gamma psi
    sigma^' = k3 gamma^2 psi

For ``|psi| >> r0`` this is (8) (finite-time convergence towards the ball, Theorem 3 on the
homogeneous approximation at infinity, degree ``alpha-1``); for ``|psi| << r0`` it is linear
with the fixed bandwidth ``omega(r0)`` (the homogeneous approximation at 0 has degree 0: the
field is homogeneous in the bi-limit sense). ``V = (k3/kappa) W(psi) + |sigma~|^2/2`` with
``W' (r) = gamma(r)^2 r`` generalises (13) and keeps ``V' = -(k3/kappa)(k1+k2) gamma^3 |psi|^2
<= 0``. ``r0 = 0`` is (8) exactly. The step above is unchanged: the frozen gain is
``gamma(psi_pred)``.

Applied-force model (``input_lag_s``, ``input_delay_s``)
-------------------------------------------------------
The loop passes the commanded thrust (along the measured attitude) as ``tau/M``; the vehicle
realises its magnitude through the motor lag, and a sample reaches the loop some time after the
state it carries, so the interval the loop closes at its arrival ends that much after the
measured one. :class:`AppliedInput` turns the input into the acceleration actually applied
over the measured interval (delayed window, first-order lag on the magnitude); the linear ESO
(:mod:`eso_offboard.core.linear_eso`) holds the same model with the same parameters. The
mismatch between applied and modelled force is what (7) would otherwise lump into ``sigma``,
and ``sigma^`` fed back through the controller closes a loop around the lag; with the model,
only the residual mismatch remains. See :func:`gains_for_loop` for the rule tying both to the
loop.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from eso_offboard.core.params import ParamError, bounded, check_params
from eso_offboard.core.vec3 import ZERO3, Vec3, as_vec3


@dataclass(frozen=True, slots=True)
class ESOParams:
    """Gains of the Hölder ESO (8). Paper Section V: alpha 0.8, kappa 5, k1 10, k2 30, k3 100."""

    alpha: float = bounded(0.8, gt=0.5, lt=1.0, doc="Hölder exponent, 1/2 < alpha < 1")
    kappa: float = bounded(5.0, gt=0.0, doc="weight of mu~ in psi = eta~ + kappa mu~ (s)")
    k1: float = bounded(10.0, gt=0.0, doc="position injection gain")
    k2: float = bounded(30.0, gt=0.0, doc="velocity injection gain")
    k3: float = bounded(100.0, gt=0.0, doc="disturbance injection gain")
    max_substep_s: float = bounded(0.005, gt=0.0, doc="longest integration sub-step (s)")
    max_substeps: int = bounded(16, ge=1, doc="cap on sub-steps per update")
    ball_m: float = bounded(0.0, ge=0.0, doc="r0: radius of the linear ball |psi| < r0 (m); 0 = paper")
    input_lag_s: float = bounded(0.0, ge=0.0, doc="first-order lag of the thrust magnitude in tau/M (s)")
    input_delay_s: float = bounded(0.0, ge=0.0, le=1.0, doc="age of a sample at its arrival (s)")

    def __post_init__(self) -> None:
        check_params(self)


def lag_budget_s(motor_lag_s: float, delay_s: float, sample_period_s: float, delay_margin_s: float) -> float:
    """``tau_u = motor_lag + delay + delay_margin + period / 2``: the lag between a force and its
    measurement that the bandwidth rules (:func:`gains_for_loop`, the linear ESO's
    ``linear_gains_for_loop``) budget for."""
    return motor_lag_s + delay_s + delay_margin_s + 0.5 * sample_period_s


def gains_for_loop(
    motor_lag_s: float,
    delay_s: float,
    sample_period_s: float,
    base: ESOParams | None = None,
    ball_m: float = 0.02,
    beta: float = 1.5,
    delay_margin_s: float = 0.02,
) -> ESOParams:
    """Gains of (8) with the bounded gain for a loop with motor lag ``motor_lag_s``, nominal
    sample delay ``delay_s`` and sample period ``sample_period_s``, keeping the shape of ``base``
    (its ``alpha``, ``kappa`` and the ratios ``k1 : k2 : sqrt(k3)``).

    Derivation. Inside the ball the error system (12) is linear with characteristic polynomial
    ``s^2 + (k1+k2) gamma0 s + kappa k3 gamma0^2``, ``gamma0 = r0^(alpha-1)``: natural frequency
    ``omega(r0) = sqrt(kappa k3) r0^(alpha-1)``, damping ``(k1+k2) / (2 sqrt(kappa k3))``
    (independent of ``r0``). Outside it ``omega(|psi|) < omega(r0)``: the ball's edge is where
    the observer is fastest. The loop around the lag (``sigma^`` fed back through the force the
    vehicle realises late) tolerates a bandwidth of order ``1 / tau_u``, ``tau_u`` the lag
    between a force and its measurement that the input model does not remove, so the rule is

        tau_u  = motor_lag + delay + delay_margin + period / 2
        omega0 = beta / tau_u
        c      = omega0 / (sqrt(kappa k3) r0^(alpha-1))         (base gains)
        k1, k2, k3 -> c k1, c k2, c^2 k3

    The substitution ``t -> t / c``, ``sigma~ -> c sigma~`` maps (12) with the base gains onto
    (12) with the scaled ones, so the scaling multiplies every frequency by ``c`` and keeps the
    damping and the homogeneity of (12). ``delay_margin_s`` covers a delay above the nominal
    one; the ESO input models the nominal lag and delay (``input_lag_s = motor_lag_s``,
    ``input_delay_s = delay_s``).
    """
    b = base if base is not None else ESOParams()
    if not (
        motor_lag_s >= 0.0
        and delay_s >= 0.0
        and delay_margin_s >= 0.0
        and sample_period_s > 0.0
        and ball_m > 0.0
        and beta > 0.0
    ):
        raise ParamError("gains_for_loop", "need lags >= 0, sample_period_s > 0, ball_m > 0, beta > 0")
    tau_u = lag_budget_s(motor_lag_s, delay_s, sample_period_s, delay_margin_s)
    omega0 = beta / tau_u
    c = omega0 / (math.sqrt(b.kappa * b.k3) * ball_m ** (b.alpha - 1.0))
    return dataclasses.replace(
        b,
        k1=b.k1 * c,
        k2=b.k2 * c,
        k3=b.k3 * c * c,
        ball_m=ball_m,
        input_lag_s=motor_lag_s,
        input_delay_s=delay_s,
    )


def ball_for_noise(kappa_s: float, pos_noise_m: float, vel_noise_m_s: float) -> float:
    """The ball radius ``r0`` for a measurement with per-axis noise ``pos_noise_m`` and
    ``vel_noise_m_s``: ``sqrt(3) (pos_noise + kappa vel_noise)``, the size of the residual
    ``psi = eta~ + kappa mu~`` that the noise alone produces. Inside it the residual is mostly
    noise, and the growing Hölder gain would amplify exactly that; outside it (8) acts."""
    if not (kappa_s > 0.0 and pos_noise_m >= 0.0 and vel_noise_m_s >= 0.0):
        raise ParamError("ball_for_noise", "need kappa > 0 and noise levels >= 0")
    return math.sqrt(3.0) * (pos_noise_m + kappa_s * vel_noise_m_s)


def holder_power(v: Sequence[float], beta: float) -> Vec3:
    """``|v|^(beta-1) v`` (magnitude ``|v|^beta``, direction of ``v``); exactly 0 at ``v = 0``."""
    x, y, z = v[0], v[1], v[2]
    n2 = x * x + y * y + z * z
    if n2 == 0.0:
        return ZERO3
    f = n2 ** (0.5 * (beta - 1.0))
    return (f * x, f * y, f * z)


def bounded_holder_power(v: Sequence[float], beta: float, r0: float) -> Vec3:
    """``(|v|^2 + r0^2)^((beta-1)/2) v``: :func:`holder_power` for ``r0 = 0``, linear (gain
    ``r0^(beta-1)``) for ``|v| << r0``, ``|v|^(beta-1) v`` for ``|v| >> r0``."""
    if r0 <= 0.0:
        return holder_power(v, beta)
    x, y, z = v[0], v[1], v[2]
    f = (x * x + y * y + z * z + r0 * r0) ** (0.5 * (beta - 1.0))
    return (f * x, f * y, f * z)


class AppliedInput:
    """The applied-force model of an observer's input ``tau/M`` (module docstring): a window
    ``delay_s`` back in the input history and a first-order lag ``lag_s`` on the magnitude. The
    Hölder ESO and the linear ESO hold one each, from the same two parameters, so both are
    given the same information about the vehicle."""

    __slots__ = ("lag_s", "delay_s", "_hist", "_lag_mag")

    def __init__(self, lag_s: float = 0.0, delay_s: float = 0.0) -> None:
        self.lag_s = lag_s
        self.delay_s = delay_s
        self._hist: deque[tuple[float, float, float, float]] = deque()
        self._lag_mag: float | None = None

    @property
    def on(self) -> bool:
        """Whether the input is modelled at all (both 0: it is passed through unchanged)."""
        return self.lag_s > 0.0 or self.delay_s > 0.0

    def reset(self) -> None:
        """Forget the input history and the lag's state."""
        self._hist.clear()
        self._lag_mag = None

    def apply(self, dt_s: float, accel_input_ned_m_s2: Sequence[float]) -> Vec3:
        """The acceleration the vehicle applied over the interval, from the input over it.

        ``delay_s``: the window is taken that much earlier in the input history (a sample's
        measurement interval ends ``delay_s`` before the update that carries it; before the
        history starts the oldest input stands). ``lag_s``: the magnitude goes through a
        first-order lag (the motor response); the mean over the interval of the lagged
        magnitude, exact for a piecewise-constant input, scales the vector. Both 0: the input
        unchanged. Called once per observer update; it advances the input history.
        """
        ux, uy, uz = accel_input_ned_m_s2
        d = self.delay_s
        if d > 0.0:
            hist = self._hist
            hist.append((dt_s, ux, uy, uz))
            lo, hi = d, d + dt_s  # the window, in time before the end of this interval
            acc = [0.0, 0.0, 0.0]
            back = 0.0
            covered = 0.0
            for hdt, hx, hy, hz in reversed(hist):
                a, b = max(lo, back), min(hi, back + hdt)
                if b > a:
                    w = b - a
                    acc[0] += w * hx
                    acc[1] += w * hy
                    acc[2] += w * hz
                    covered += w
                back += hdt
                if back >= hi:
                    break
            if covered < dt_s:  # before the history: the oldest input
                w = dt_s - covered
                _, hx, hy, hz = hist[0]
                acc[0] += w * hx
                acc[1] += w * hy
                acc[2] += w * hz
            ux, uy, uz = acc[0] / dt_s, acc[1] / dt_s, acc[2] / dt_s
            total = sum(h[0] for h in hist)
            while len(hist) > 1 and total - hist[0][0] >= hi:
                total -= hist.popleft()[0]
        tau = self.lag_s
        if tau > 0.0:
            mag = math.sqrt(ux * ux + uy * uy + uz * uz)
            m0 = mag if self._lag_mag is None else self._lag_mag
            a = math.exp(-dt_s / tau)
            mean = mag + (m0 - mag) * (tau / dt_s) * (1.0 - a)
            self._lag_mag = mag + (m0 - mag) * a
            if mag > 0.0:
                k = mean / mag
                ux, uy, uz = ux * k, uy * k, uz * k
        return (ux, uy, uz)


class ModelledInput:
    """The Observer protocol's ``input_delay_s`` / ``set_input_delay`` for an observer whose
    ``params`` carry ``input_delay_s`` and whose input goes through an :class:`AppliedInput`
    ``_input`` (the Hölder and the linear ESO)."""

    __slots__ = ()
    params: Any
    _input: AppliedInput

    @property
    def input_delay_s(self) -> float:
        """The modelled age of a sample at its arrival (0: no delay modelled)."""
        return self.params.input_delay_s

    def set_input_delay(self, delay_s: float) -> None:
        """A new ``input_delay_s`` (a measured sample age) from the next update on; the input
        history is kept, so the window only moves."""
        self.params = dataclasses.replace(self.params, input_delay_s=delay_s)
        self._input.delay_s = self.params.input_delay_s


class HolderESO(ModelledInput):
    """Hölder-continuous finite-time ESO (8), 3-D, NED, SI units.

    ``update(dt_s, pos, vel, accel_input)`` takes the applied acceleration input ``tau/M``
    *without* gravity (the observer adds ``g = (0, 0, gravity_m_s2)`` itself).
    """

    __slots__ = (
        "params",
        "gravity_m_s2",
        "initialized",
        "_ex",
        "_ey",
        "_ez",
        "_mx",
        "_my",
        "_mz",
        "_sx",
        "_sy",
        "_sz",
        "_pe",
        "_pm",
        "_k",
        "_input",
    )

    def __init__(self, params: ESOParams | None = None, gravity_m_s2: float = 9.8) -> None:
        self.params = params if params is not None else ESOParams()
        if not (math.isfinite(gravity_m_s2) and gravity_m_s2 >= 0.0):
            raise ParamError("gravity_m_s2", f"must be finite and >= 0, got {gravity_m_s2!r}")
        self.gravity_m_s2 = float(gravity_m_s2)
        p = self.params
        # per-update constants, computed once: kappa, 1/kappa, k1+k2, k3, k2/kappa, (alpha-1)/2, ...
        self._k = (
            p.kappa, 1.0 / p.kappa, p.k1 + p.k2, p.k3, p.k2 / p.kappa, 0.5 * (p.alpha - 1.0),
            p.max_substep_s, p.max_substeps, self.gravity_m_s2, p.ball_m * p.ball_m,
        )  # fmt: skip
        self._input = AppliedInput(p.input_lag_s, p.input_delay_s)
        self.reset()

    def reset(self) -> None:
        """Back to uninitialised; the next ``initialize`` or ``update`` starts afresh."""
        self.initialized = False
        self._ex = self._ey = self._ez = 0.0
        self._mx = self._my = self._mz = 0.0
        self._sx = self._sy = self._sz = 0.0
        self._pe: Vec3 = ZERO3
        self._pm: Vec3 = ZERO3
        self._input.reset()

    def initialize(
        self, pos_ned_m: Sequence[float], vel_ned_m_s: Sequence[float], sigma_m_s2: Sequence[float] = ZERO3
    ) -> None:
        """Start from a measurement: ``eta^ = eta``, ``mu^ = mu``, ``sigma^ = sigma_m_s2``."""
        e = as_vec3(pos_ned_m, "pos_ned_m")
        m = as_vec3(vel_ned_m_s, "vel_ned_m_s")
        s = as_vec3(sigma_m_s2, "sigma_m_s2")
        self._ex, self._ey, self._ez = e
        self._mx, self._my, self._mz = m
        self._sx, self._sy, self._sz = s
        self._pe, self._pm = e, m
        self._input.reset()
        self.initialized = True

    def model_input(self, dt_s: float, accel_input_ned_m_s2: Sequence[float]) -> Vec3:
        """The acceleration the vehicle applied over the interval (:meth:`AppliedInput.apply`).
        Called once per :meth:`update`; it advances the input history."""
        return self._input.apply(dt_s, accel_input_ned_m_s2)

    def update(
        self,
        dt_s: float,
        pos_ned_m: Sequence[float],
        vel_ned_m_s: Sequence[float],
        accel_input_ned_m_s2: Sequence[float],
    ) -> None:
        """Integrate (8) over ``dt_s`` up to the new measurement (see the module docstring).

        An uninitialised observer is initialised from the measurement instead. Raises
        ``ValueError`` on ``dt_s <= 0`` or a non-finite input (the state is left unchanged).
        """
        ex1, ey1, ez1 = pos_ned_m
        mx1, my1, mz1 = vel_ned_m_s
        ux, uy, uz = accel_input_ned_m_s2
        chk = dt_s + ex1 + ey1 + ez1 + mx1 + my1 + mz1 + ux + uy + uz
        if not (dt_s > 0.0 and chk - chk == 0.0):
            raise ValueError(
                f"HolderESO.update: need dt_s > 0 and finite inputs, got dt_s={dt_s!r}, "
                f"pos={tuple(pos_ned_m)}, vel={tuple(vel_ned_m_s)}, accel={tuple(accel_input_ned_m_s2)}"
            )
        if not self.initialized:
            self.initialize((ex1, ey1, ez1), (mx1, my1, mz1))
            return
        kap, ik, ksum, k3, k2k, gexp, max_h, max_n, grav, r0sq = self._k
        if self._input.on:
            ux, uy, uz = self._input.apply(dt_s, (ux, uy, uz))
        n = math.ceil(dt_s / max_h)
        if n > max_n:
            n = max_n
        h = dt_s / n
        hk = h * kap
        hK = h * ksum
        hk3 = h * k3
        c3 = hk * hk3
        hk2k = h * k2k
        den_b = 1.0 / (1.0 + h * ik)
        ux1 = ux
        uy1 = uy
        uz1 = uz + grav
        a_x, a_y, a_z = self._ex, self._ey, self._ez
        b_x, b_y, b_z = self._mx, self._my, self._mz
        c_x, c_y, c_z = self._sx, self._sy, self._sz
        ex0, ey0, ez0 = self._pe
        mx0, my0, mz0 = self._pm
        dmx, dmy, dmz = (mx1 - mx0) / n, (my1 - my0) / n, (mz1 - mz0) / n
        for i in range(1, n + 1):
            if i == n:
                ex, ey, ez, mx, my, mz = ex1, ey1, ez1, mx1, my1, mz1
            else:  # cubic Hermite position, linear velocity: exact for constant acceleration
                s = i / n
                s2 = s * s
                w01 = s2 * (3.0 - 2.0 * s)
                w10 = dt_s * (s2 * s - 2.0 * s2 + s)
                w11 = dt_s * (s2 * s - s2)
                ex = ex0 + w01 * (ex1 - ex0) + w10 * mx0 + w11 * mx1
                ey = ey0 + w01 * (ey1 - ey0) + w10 * my0 + w11 * my1
                ez = ez0 + w01 * (ez1 - ez0) + w10 * mz0 + w11 * mz1
                mx, my, mz = mx0 + i * dmx, my0 + i * dmy, mz0 + i * dmz
            # explicit prediction of psi at the end of the sub-step (Hölder terms excluded)
            px = ex + kap * mx - a_x - kap * b_x - h * (mx - 0.5 * dmx) - hk * (c_x + ux1)
            py = ey + kap * my - a_y - kap * b_y - h * (my - 0.5 * dmy) - hk * (c_y + uy1)
            pz = ez + kap * mz - a_z - kap * b_z - h * (mz - 0.5 * dmz) - hk * (c_z + uz1)
            n2 = px * px + py * py + pz * pz + r0sq
            if n2 == 0.0:
                gam = 0.0
            else:
                gam = n2**gexp  # (|psi_pred|^2 + r0^2)^((alpha-1)/2)
                f = 1.0 / (1.0 + hK * gam + c3 * gam * gam)
                px *= f
                py *= f
                pz *= f
            g3 = hk3 * gam * gam
            c_x += g3 * px
            c_y += g3 * py
            c_z += g3 * pz
            g2 = hk2k * gam
            b_x = (b_x + h * (c_x + ux1 + mx * ik) + g2 * px) * den_b
            b_y = (b_y + h * (c_y + uy1 + my * ik) + g2 * py) * den_b
            b_z = (b_z + h * (c_z + uz1 + mz * ik) + g2 * pz) * den_b
            a_x = ex + kap * (mx - b_x) - px
            a_y = ey + kap * (my - b_y) - py
            a_z = ez + kap * (mz - b_z) - pz
        self._ex, self._ey, self._ez = a_x, a_y, a_z
        self._mx, self._my, self._mz = b_x, b_y, b_z
        self._sx, self._sy, self._sz = c_x, c_y, c_z
        self._pe = (ex1, ey1, ez1)
        self._pm = (mx1, my1, mz1)

    def derivatives(
        self, pos_ned_m: Sequence[float], vel_ned_m_s: Sequence[float], accel_input_ned_m_s2: Sequence[float]
    ) -> tuple[Vec3, Vec3, Vec3]:
        """The continuous right-hand side of (8), ``(eta^', mu^', sigma^')``, at the current state."""
        p = self.params
        e, m = as_vec3(pos_ned_m, "pos_ned_m"), as_vec3(vel_ned_m_s, "vel_ned_m_s")
        u = as_vec3(accel_input_ned_m_s2, "accel_input_ned_m_s2")
        eh, mh, sh = self.pos_ned_m, self.vel_ned_m_s, self.sigma_m_s2
        g = (0.0, 0.0, self.gravity_m_s2)
        psi = tuple(e[i] - eh[i] + p.kappa * (m[i] - mh[i]) for i in range(3))
        h1 = bounded_holder_power(psi, p.alpha, p.ball_m)
        h2 = bounded_holder_power(psi, 2.0 * p.alpha - 1.0, p.ball_m)
        deta = tuple(mh[i] + p.k1 * h1[i] for i in range(3))
        dmu = tuple(sh[i] + g[i] + u[i] + (m[i] - mh[i]) / p.kappa + p.k2 / p.kappa * h1[i] for i in range(3))
        dsig = tuple(p.k3 * h2[i] for i in range(3))
        return deta, dmu, dsig  # type: ignore[return-value]

    @property
    def pos_ned_m(self) -> Vec3:
        """Position estimate eta^ (m, NED)."""
        return (self._ex, self._ey, self._ez)

    @property
    def vel_ned_m_s(self) -> Vec3:
        """Velocity estimate mu^ (m/s, NED)."""
        return (self._mx, self._my, self._mz)

    @property
    def sigma_m_s2(self) -> Vec3:
        """Disturbance estimate sigma^ (m/s^2, NED): the lumped unknown acceleration (7)."""
        return (self._sx, self._sy, self._sz)

    @property
    def pos_residual_m(self) -> Vec3:
        """eta~ = eta - eta^ against the latest measurement (m)."""
        e = self._pe
        return (e[0] - self._ex, e[1] - self._ey, e[2] - self._ez)

    @property
    def vel_residual_m_s(self) -> Vec3:
        """mu~ = mu - mu^ against the latest measurement (m/s)."""
        m = self._pm
        return (m[0] - self._mx, m[1] - self._my, m[2] - self._mz)

    @property
    def psi(self) -> Vec3:
        """psi = eta~ + kappa mu~ against the latest measurement (m)."""
        (ex, ey, ez), (mx, my, mz), k = self.pos_residual_m, self.vel_residual_m_s, self.params.kappa
        return (ex + k * mx, ey + k * my, ez + k * mz)
