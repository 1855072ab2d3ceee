"""The attitude an ArduPilot vehicle will actually fly for an attitude command: a pure model of
``AC_AttitudeControl``'s input shaping, and the state predictor built on it. Pure: no I/O.

ArduCopter does not jump to a commanded attitude (``libraries/AC_AttitudeControl/AC_AttitudeControl.cpp``,
``input_quaternion`` with ATC_RATE_FF_ENAB on, the default). It keeps an *attitude target*
``q_t`` and a rate target ``w_t`` (body frame of the target) and, every main-loop update of
``dt`` (400 Hz, SCHED_LOOP_RATE), per axis ``i`` with the attitude error ``e`` from the
target to the command (the rotation vector of ``q_t^-1 q_cmd``)::

    w_want_i = sqrt_controller(e_i, 1 / ATC_INPUT_TC, A_i, dt)      (input_shaping_angle)
    w_want_i = clip(w_want_i, +-R_i)                                   (ATC_RATE_*_MAX, yaw: ATC_SLEW_YAW)
    w_t_i   += clip(w_want_i - w_t_i, +-A_i dt)                        (input_shaping_ang_vel)
    q_t      = q_t exp(w_t dt / 2)                                     (attitude_controller_run_quat)

with ``A_i`` the axis' acceleration limit (ATC_ACCEL_R_MAX, _P_MAX, _Y_MAX, cdeg/s^2) and
``sqrt_controller`` that of ``libraries/AP_Math/control.cpp``: linear with gain ``p`` within
``A / p^2`` of zero, ``sqrt(2 A (|e| - A / (2 p^2)))`` beyond, never more than ``|e| / dt``.
So a small step is followed as a first-order lag of time constant ATC_INPUT_TC once the rate
target has slewed up at ``A`` (110 000 cdeg/s^2 by default: 19.2 rad/s^2), and a large one at
constant deceleration. The angle loop (ATC_ANG_*_P) then drives the vehicle onto the target with
the target's rate as feed-forward, so the vehicle's attitude is the target's up to the rate
loop's own error, which this model leaves out.

:class:`AttitudeShaping` runs that model on the commands the loop sends (nothing measured), and
:func:`shaped_prediction` uses it where the lag hurts the position loop. With the vehicle's
acceleration ``a = L(s) a_cmd + d`` behind a first-order lag ``L = 1 / (1 + T s)``
(``T`` = ATC_INPUT_TC) and a feedback ``a_cmd = -Kp p_f - Kd v_f`` on the predicted state::

    p_f = p + T v,      v_f = v + T a                  (a: the acceleration the shaped attitude gives)

the closed loop's characteristic polynomial is ``(1 + T s)(s^2 + Kd s + Kp)``: the lag no longer
enters the position loop's poles (the Smith predictor of a lag in front of a double integrator,
written with the model's acceleration instead of its integral, so that a constant disturbance
gives no offset: at rest ``a = 0`` whatever ``d``). The controller (23) is evaluated on
``(p_f, v_f)`` against the reference extrapolated the same way (:func:`shaped_reference`: the
error ``e_f = e + T e_v``, ``e_vf = e_v + T e_a``, so a vehicle on its reference is predicted on
it) with the feed-forward acceleration ``T`` ahead; ``p_f`` takes the ESO's model-based velocity,
``v_f`` the measured one plus the model's noise-free acceleration.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from eso_offboard.core.params import bounded, check_params
from eso_offboard.core.trajectories import TrajectorySample
from eso_offboard.core.vec3 import Quat, Vec3

LOOP_RATE_HZ = 400.0  # ArduCopter's SCHED_LOOP_RATE default: the attitude controller's update rate
_CDEG = math.pi / 18000.0  # centidegrees -> rad
# the parameters :meth:`ShapingParams.from_ardupilot` reads (AC_AttitudeControl.cpp var_info)
ARDUPILOT_PARAMS = (
    "ATC_INPUT_TC",
    "ATC_ACCEL_R_MAX",
    "ATC_ACCEL_P_MAX",
    "ATC_ACCEL_Y_MAX",
    "ATC_RATE_FF_ENAB",
    "ATC_RATE_R_MAX",
    "ATC_RATE_P_MAX",
    "ATC_RATE_Y_MAX",
    "ATC_SLEW_YAW",
)


@dataclass(frozen=True, slots=True)
class ShapingParams:
    """``AC_AttitudeControl``'s input shaping, in SI units (see the module docstring)."""

    input_tc_s: float = bounded(0.15, ge=0.01, le=1.0, doc="ATC_INPUT_TC (s)")
    accel_max_rad_s2: tuple[float, float, float] = bounded(
        (110000.0 * _CDEG, 110000.0 * _CDEG, 27000.0 * _CDEG), ge=0.0, doc="ATC_ACCEL_R/P/Y_MAX (0: none)"
    )
    rate_max_rad_s: tuple[float, float, float] = bounded(
        (0.0, 0.0, 6000.0 * _CDEG), ge=0.0, doc="ATC_RATE_R/P/Y_MAX, yaw with ATC_SLEW_YAW (0: none)"
    )
    loop_rate_hz: float = bounded(LOOP_RATE_HZ, ge=50.0, le=4000.0, doc="the attitude controller's rate")

    def __post_init__(self) -> None:
        object.__setattr__(self, "accel_max_rad_s2", tuple(float(x) for x in self.accel_max_rad_s2))
        object.__setattr__(self, "rate_max_rad_s", tuple(float(x) for x in self.rate_max_rad_s))
        check_params(self)

    @classmethod
    def from_ardupilot(cls, values: Mapping[str, float | None]) -> ShapingParams | None:
        """The shaping the vehicle's parameters give, or None when there is none to model or it
        is not known: ATC_RATE_FF_ENAB 0 (the target is the command itself) or ATC_INPUT_TC,
        ATC_ACCEL_R_MAX or ATC_ACCEL_P_MAX not read. The others default as in ArduCopter. A
        value that is not finite counts as not read and the rest are held to the ranges above
        (a vehicle's odd PARAM_VALUE must not stop the parameter checks it goes through)."""

        def read(name: str) -> float | None:
            v = values.get(name)
            return None if v is None or not math.isfinite(v) else float(v)

        def num(name: str, default: float) -> float:
            v = read(name)
            return default if v is None else max(0.0, v)

        tc, ar, ap = read("ATC_INPUT_TC"), read("ATC_ACCEL_R_MAX"), read("ATC_ACCEL_P_MAX")
        if tc is None or ar is None or ap is None or read("ATC_RATE_FF_ENAB") == 0.0:
            return None
        rates = [math.radians(num(n, 0.0)) for n in ("ATC_RATE_R_MAX", "ATC_RATE_P_MAX", "ATC_RATE_Y_MAX")]
        slew = num("ATC_SLEW_YAW", 6000.0) * _CDEG
        if slew > 0.0:
            rates[2] = min(rates[2], slew) if rates[2] > 0.0 else slew
        accel = (max(0.0, ar) * _CDEG, max(0.0, ap) * _CDEG, num("ATC_ACCEL_Y_MAX", 27000.0) * _CDEG)
        rate = (rates[0], rates[1], rates[2])
        return cls(input_tc_s=min(1.0, max(0.01, tc)), accel_max_rad_s2=accel, rate_max_rad_s=rate)


def sqrt_controller(error: float, p: float, accel_max: float, dt_s: float) -> float:
    """``AP_Math/control.cpp`` ``sqrt_controller``: the rate that brings ``error`` to zero with
    gain ``p`` near zero and deceleration ``accel_max`` beyond ``accel_max / p^2``, limited to
    ``|error| / dt_s`` (no overshoot within one update)."""
    if accel_max <= 0.0:
        rate = error * p
    elif p <= 0.0:
        rate = math.copysign(math.sqrt(2.0 * accel_max * abs(error)), error)
    else:
        linear = accel_max / (p * p)
        if error > linear:
            rate = math.sqrt(2.0 * accel_max * (error - 0.5 * linear))
        elif error < -linear:
            rate = -math.sqrt(2.0 * accel_max * (-error - 0.5 * linear))
        else:
            rate = error * p
    if dt_s > 0.0:
        lim = abs(error) / dt_s
        rate = max(-lim, min(lim, rate))
    return rate


def _mul(a: Quat, b: Quat) -> Quat:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def _rotvec(q: Quat) -> Vec3:
    """The rotation vector (axis times angle, rad) of unit quaternion ``q``, angle in [0, pi]."""
    w, x, y, z = q
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    if s < 1e-12:
        return (2.0 * x, 2.0 * y, 2.0 * z)
    k = 2.0 * math.atan2(s, w) / s
    return (x * k, y * k, z * k)


def _rotated(q: Quat, w: Vec3, dt_s: float) -> Quat:
    """``q`` turned by body rate ``w`` over ``dt_s`` (``q exp(w dt / 2)``), normalised."""
    ax, ay, az = w[0] * dt_s, w[1] * dt_s, w[2] * dt_s
    angle = math.sqrt(ax * ax + ay * ay + az * az)
    if angle < 1e-12:
        return q
    s = math.sin(0.5 * angle) / angle
    r = _mul(q, (math.cos(0.5 * angle), ax * s, ay * s, az * s))
    n = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2] + r[3] * r[3])
    return (r[0] / n, r[1] / n, r[2] / n, r[3] / n)


class AttitudeShaping:
    """The attitude target ``AC_AttitudeControl`` shapes from the commands (module docstring).

    :meth:`update` advances the target over ``dt_s`` towards the command that was flown over that
    interval, in steps of the controller's period; :attr:`target` is the attitude the vehicle is
    flying now (NED -> FRD, as the commands), :attr:`rate_rad_s` its rate target."""

    __slots__ = ("params", "target", "rate_rad_s", "_step_s", "_p", "_lin", "_acc", "_rmax")

    def __init__(self, params: ShapingParams) -> None:
        self.params = params
        self._step_s = 1.0 / params.loop_rate_hz
        self._p = 1.0 / params.input_tc_s
        self._acc = params.accel_max_rad_s2
        self._lin = tuple(a / (self._p * self._p) for a in self._acc)
        self._rmax = params.rate_max_rad_s
        self.reset()

    def reset(self, q_wxyz: Quat | None = None) -> None:
        """Relax onto ``q_wxyz`` (None: the first command), no rate target
        (``relax_attitude_controllers``)."""
        self.target: Quat | None = q_wxyz
        self.rate_rad_s: list[float] = [0.0, 0.0, 0.0]

    def update(self, dt_s: float, q_cmd: Quat) -> Quat:
        """Advance by ``dt_s`` with ``q_cmd`` commanded throughout; the target at the end."""
        q = self.target
        if q is None:
            self.target = q_cmd
            return q_cmd
        n = int(dt_s / self._step_s + 0.5)
        if n <= 0:
            return q
        h = dt_s / n
        p, acc, lin, rmax, w = self._p, self._acc, self._lin, self._rmax, self.rate_rad_s
        cw, cx, cy, cz = q_cmd
        for _ in range(n):
            qw, qx, qy, qz = q  # error q^-1 q_cmd, as a rotation vector in the target's frame
            err = _rotvec(
                (
                    qw * cw + qx * cx + qy * cy + qz * cz,
                    qw * cx - qx * cw - qy * cz + qz * cy,
                    qw * cy + qx * cz - qy * cw - qz * cx,
                    qw * cz - qx * cy + qy * cx - qz * cw,
                )
            )
            for i in range(3):
                e, a = err[i], acc[i]
                if a > 0.0 and e > lin[i]:
                    want = math.sqrt(2.0 * a * (e - 0.5 * lin[i]))
                elif a > 0.0 and e < -lin[i]:
                    want = -math.sqrt(2.0 * a * (-e - 0.5 * lin[i]))
                else:
                    want = e * p
                lim = abs(e) / h
                want = lim if want > lim else (-lim if want < -lim else want)
                r = rmax[i]
                if r > 0.0:
                    want = r if want > r else (-r if want < -r else want)
                if a > 0.0:
                    step = a * h
                    d = want - w[i]
                    w[i] += step if d > step else (-step if d < -step else d)
                else:
                    w[i] = want
            q = _rotated(q, (w[0], w[1], w[2]), h)
        self.target = q
        return q


def shaped_prediction(
    pos_ned_m: Vec3,
    vel_ned_m_s: Vec3,
    model_vel_ned_m_s: Vec3,
    accel_ne_m_s2: tuple[float, float],
    horizon_s: float,
) -> tuple[Vec3, Vec3]:
    """The state the controller (23) acts on when the vehicle's horizontal acceleration follows
    the command through the shaping's first-order lag ``T = horizon_s`` (module docstring)::

        p_f = p + T v_m,    v_f = v + T a        (north and east; down unchanged)

    ``v`` the measured velocity, ``v_m`` a model-based one (the ESO's ``mu^``: the displacement
    over the horizon is the model's, as in a Smith predictor, without the measured velocity's
    noise), ``a`` the vehicle's horizontal acceleration (the last command's thrust along the
    shaped attitude plus the ESO's ``sigma^`` through the same lag), zero at rest. The thrust is
    not shaped (ATC_INPUT_TC shapes the attitude only): down is left as measured."""
    p, v, vm, a, t = pos_ned_m, vel_ned_m_s, model_vel_ned_m_s, accel_ne_m_s2, horizon_s
    return (p[0] + t * vm[0], p[1] + t * vm[1], p[2]), (v[0] + t * a[0], v[1] + t * a[1], v[2])


def shaped_reference(
    ref: TrajectorySample, acc_now_ned_m_s2: Vec3, feedforward_ned_m_s2: Vec3, horizon_s: float
) -> TrajectorySample:
    """``ref`` extrapolated as :func:`shaped_prediction` extrapolates the state (north and east:
    ``r + T r'``, ``r' + T r''`` with ``r''`` its acceleration now), the feed-forward
    acceleration ``feedforward_ned_m_s2`` (taken ``T`` ahead: what the lagged tilt must realise
    then); down and the yaw as they are."""
    p, v, a, f, t = ref.pos_ned_m, ref.vel_ned_m_s, acc_now_ned_m_s2, feedforward_ned_m_s2, horizon_s
    return ref._replace(
        pos_ned_m=(p[0] + t * v[0], p[1] + t * v[1], p[2]),
        vel_ned_m_s=(v[0] + t * a[0], v[1] + t * a[1], v[2]),
        acc_ned_m_s2=(f[0], f[1], ref.acc_ned_m_s2[2]),
    )
