"""An ArduCopter-style position controller (``AC_PosControl``), the GUIDED mode's own.

A model written from the structure of ArduPilot's ``libraries/AC_AttitudeControl/AC_PosControl.cpp``
(with ``libraries/AP_Math/control.cpp`` for the shaping and the square-root controller, and
``libraries/PID/AC_P_2D``, ``AC_PID_2D``, ``AC_PID_Basic``, ``AC_PID`` for the loops), in SI units
(ArduPilot's are cm; the gains below are unit-free except where said):

- the target (position, velocity, acceleration from the companion) is not followed directly: a
  desired state is *shaped* towards it with limited acceleration and jerk
  (``input_pos_vel_accel_xy`` / ``_z`` -> ``shape_pos_vel_accel``: a square-root controller on the
  position error gives a velocity, one on the velocity error an acceleration, plus the target's
  velocity and acceleration; the acceleration then moves at most ``jerk * dt`` per update), the
  limits WPNAV_ACCEL / WPNAV_ACCEL_Z and PSC_JERK_XY / PSC_JERK_Z;
- position: ``sqrt_controller`` P (PSC_POSXY_P, PSC_POSZ_P) on the error to the desired position,
  the error held within the leash the speed limits give, plus the desired velocity;
- velocity: PID horizontally (``AC_PID_2D``: PSC_VELXY_P / _I / _D, the error low-passed at
  PSC_VELXY_FLTE, its derivative at PSC_VELXY_FLTD, the integrator within PSC_VELXY_IMAX and held
  while the output is limited), P vertically (PSC_VELZ_P, error at PSC_VELZ_FLTE), plus the desired
  acceleration;
- acceleration: horizontally a lean angle within ANGLE_MAX (``get_thrust_vector`` /
  ``input_thrust_vector_heading``: the tilt from the horizontal acceleration against gravity);
  vertically a PID on the *measured* vertical acceleration (PSC_ACCZ_P / _I, error at
  PSC_ACCZ_FLTE, integrator within PSC_ACCZ_IMAX) whose output, in thousandths of throttle per
  cm/s/s, adds to MOT_THST_HOVER (``update_z_controller``), then the throttle low-pass of
  ``set_throttle_out`` (POSCONTROL_THROTTLE_CUTOFF_FREQ_HZ, 2 Hz) and the angle boost
  (``AC_AttitudeControl_Multi::get_throttle_boosted``: divided by cos(tilt), at most x2).

Defaults (``DEFAULT_PARAMS``) are ArduCopter's (the ``POSCONTROL_*`` defaults of AC_PosControl.cpp,
WPNAV_ACCEL / _ACCEL_Z of AC_WPNav.cpp). Works per estimate sample with its ``dt_s``.
"""

from __future__ import annotations

import math

from . import rotation as rot
from .cascade import NAN, CascadeSetpoint

Vec3 = tuple[float, float, float]
GRAVITY = 9.80665  # GRAVITY_MSS
THROTTLE_CUTOFF_HZ = 2.0  # POSCONTROL_THROTTLE_CUTOFF_FREQ_HZ
TIME_CONSTANT_RATIO = 4.0  # CONTROL_TIME_CONSTANT_RATIO (AP_Math/control.h)

DEFAULT_PARAMS: dict[str, float] = {
    "PSC_POSXY_P": 1.0,
    "PSC_VELXY_P": 2.0,
    "PSC_VELXY_I": 1.0,
    "PSC_VELXY_D": 0.5,
    "PSC_VELXY_IMAX": 1000.0,  # cm/s/s
    "PSC_VELXY_FLTE": 5.0,  # Hz
    "PSC_VELXY_FLTD": 5.0,
    "PSC_POSZ_P": 1.0,
    "PSC_VELZ_P": 5.0,
    "PSC_VELZ_FLTE": 5.0,
    "PSC_ACCZ_P": 0.5,
    "PSC_ACCZ_I": 1.0,
    "PSC_ACCZ_D": 0.0,
    "PSC_ACCZ_IMAX": 800.0,  # thousandths of throttle
    "PSC_ACCZ_FLTE": 20.0,
    "PSC_JERK_XY": 5.0,  # m/s/s/s
    "PSC_JERK_Z": 5.0,
    "WPNAV_ACCEL": 250.0,  # cm/s/s
    "WPNAV_ACCEL_Z": 100.0,
}


def _alpha(dt_s: float, cutoff_hz: float) -> float:
    """A first-order low-pass's step weight (``calc_lowpass_alpha_dt``); 1 = no filter."""
    if cutoff_hz <= 0.0 or dt_s <= 0.0:
        return 1.0
    rc = 1.0 / (2.0 * math.pi * cutoff_hz)
    return dt_s / (dt_s + rc)


def sqrt_controller(error: float, p: float, second_ord_lim: float, dt_s: float) -> float:
    """``AP_Math/control.cpp sqrt_controller``: linear ``p error`` near zero, the square root
    of a constant deceleration ``second_ord_lim`` beyond ``second_ord_lim / p^2``, never more
    than the error in one step."""
    if second_ord_lim <= 0.0:
        out = error * p
    elif p == 0.0:
        out = math.copysign(math.sqrt(2.0 * second_ord_lim * abs(error)), error)
    else:
        lin = second_ord_lim / (p * p)
        if abs(error) > lin:
            out = math.copysign(math.sqrt(2.0 * second_ord_lim * (abs(error) - 0.5 * lin)), error)
        else:
            out = error * p
    if dt_s > 0.0 and abs(out) > abs(error) / dt_s:
        out = error / dt_s
    return out


def sqrt_controller_2d(err: tuple[float, float], p: float, lim: float, dt_s: float) -> tuple[float, float]:
    """The same on a horizontal vector's length (``sqrt_controller`` for ``Vector2f``)."""
    n = math.hypot(err[0], err[1])
    if n <= 0.0:
        return (0.0, 0.0)
    out = sqrt_controller(n, p, lim, dt_s) / n
    return (err[0] * out, err[1] * out)


def _limit2(v: tuple[float, float], vmax: float) -> tuple[float, float]:
    n = math.hypot(v[0], v[1])
    if n > vmax > 0.0:
        return (v[0] / n * vmax, v[1] / n * vmax)
    return v


def inv_sqrt_controller(output: float, p: float, d_max: float) -> float:
    """``AP_Math/control.cpp inv_sqrt_controller``: the error for which ``sqrt_controller``
    gives ``output``."""
    if d_max > 0.0 and p == 0.0:
        return output * output / (2.0 * d_max)
    if d_max <= 0.0 and p != 0.0:
        return output / p
    if d_max <= 0.0 and p == 0.0:
        return 0.0
    lin_v = d_max / p
    if output > lin_v:
        return output * output / (2.0 * d_max) + d_max / (2.0 * p * p)
    return output / p


class ACPosControl:
    """``AC_PosControl`` equivalent: ``update`` -> (q_wxyz setpoint, throttle 0..1).

    ``params``: the autopilot's parameter values by ArduPilot name (``DEFAULT_PARAMS`` for the
    missing ones), plus ``MOT_THST_HOVER``, ``ANGLE_MAX`` (centidegrees), ``WPNAV_SPEED`` /
    ``_UP`` / ``_DN`` (cm/s) and, per update, the navigator's speed cap ``MPC_XY_VEL_MAX`` (m/s).
    """

    def __init__(self, params: dict[str, float]) -> None:
        self.params = params
        self.reset()

    def reset(self) -> None:
        self._init = False
        self.pos_des = [0.0, 0.0, 0.0]
        self.vel_des = [0.0, 0.0, 0.0]
        self.acc_des = [0.0, 0.0, 0.0]
        self._vel_err = [0.0, 0.0]  # filtered (FLTE)
        self._vel_err_d = [0.0, 0.0]  # derivative, filtered (FLTD)
        self._vel_int = [0.0, 0.0]  # m/s/s
        self._limit_xy = (0.0, 0.0)  # direction the acceleration was limited in (0: not)
        self._vz_err = 0.0
        self._acc_err = 0.0
        self._acc_int = 0.0  # thousandths of throttle
        self._thr_limited = 0  # +1 at the top, -1 at the bottom
        self._throttle = None  # type: float | None
        self.thr_sp: Vec3 = (0.0, 0.0, 0.0)

    def _g(self, name: str) -> float:
        v = self.params.get(name)
        return float(DEFAULT_PARAMS[name] if v is None else v)

    def _shape(
        self, i: int, pos_in: float, vel_in: float, acc_in: float, acc_max: float, jerk: float, dt: float
    ) -> None:
        """One axis of ``shape_pos_vel_accel`` (NaN position: velocity shaping only) and the
        desired state's advance (``update_pos_vel_accel``)."""
        kpa = jerk / acc_max
        kpv = kpa / TIME_CONSTANT_RATIO
        vel_t = (
            0.0
            if math.isnan(pos_in)
            else sqrt_controller(
                pos_in - self.pos_des[i], kpv, acc_max * (1.0 - 1.0 / TIME_CONSTANT_RATIO), dt
            )
        )
        vel_t += vel_in
        acc_t = sqrt_controller(vel_t - self.vel_des[i], kpa, jerk, dt)
        acc_t = max(-acc_max, min(acc_max, acc_t)) + acc_in
        step = jerk * dt
        self.acc_des[i] += max(-step, min(step, acc_t - self.acc_des[i]))
        self.pos_des[i] += self.vel_des[i] * dt + 0.5 * self.acc_des[i] * dt * dt
        self.vel_des[i] += self.acc_des[i] * dt

    def update(
        self,
        dt_s: float,
        pos_ned_m: Vec3,
        vel_ned_m_s: Vec3,
        sp: CascadeSetpoint,
        acc_ned_m_s2: Vec3 | None = None,
        att_q: rot.Quat | None = None,
    ) -> tuple[rot.Quat, float]:
        """One update on an estimate sample (``acc_ned_m_s2``: the IMU's acceleration; ``att_q``:
        the attitude estimate, for the angle boost)."""
        g = self._g
        dt = max(dt_s, 1e-4)
        hover = g("MOT_THST_HOVER")
        angle_max = math.radians(g("ANGLE_MAX") / 100.0)
        acc_lean_max = GRAVITY * math.tan(angle_max)
        speed_xy = g("WPNAV_SPEED") / 100.0
        cap = self.params.get("MPC_XY_VEL_MAX")
        if cap is not None:
            speed_xy = min(speed_xy, float(cap))
        speed_up, speed_dn = g("WPNAV_SPEED_UP") / 100.0, g("WPNAV_SPEED_DN") / 100.0
        acc_xy_max = g("WPNAV_ACCEL") / 100.0
        acc_z_max = g("WPNAV_ACCEL_Z") / 100.0
        xy_on = not (math.isnan(sp.pos_ned_m[0]) and math.isnan(sp.vel_ned_m_s[0]))
        if not self._init:  # init_xy_controller / init_z_controller: start from the vehicle's state
            self.pos_des = list(pos_ned_m)
            self.vel_des = list(vel_ned_m_s)
            self.acc_des = [0.0, 0.0, 0.0]
            self._init = True

        # --- the target, shaped (input_pos_vel_accel_xy / _z) ---
        nz = [0.0 if math.isnan(v) else v for v in sp.vel_ned_m_s]
        na = [0.0 if math.isnan(v) else v for v in sp.acc_ned_m_s2]
        if xy_on:
            for i in (0, 1):
                self._shape(i, sp.pos_ned_m[i], nz[i], na[i], acc_xy_max, g("PSC_JERK_XY"), dt)
        self._shape(2, sp.pos_ned_m[2], nz[2], na[2], acc_z_max, g("PSC_JERK_Z"), dt)

        # --- horizontal: position P (sqrt), velocity PID, lean angle ---
        acc_xy = (0.0, 0.0)
        if xy_on:
            kp = g("PSC_POSXY_P")
            err = (self.pos_des[0] - pos_ned_m[0], self.pos_des[1] - pos_ned_m[1])
            leash = inv_sqrt_controller(speed_xy, kp, acc_xy_max)
            n = math.hypot(*err)
            if leash > 0.0 and n > leash:  # AC_P_2D: the target is kept within the leash
                err = (err[0] / n * leash, err[1] / n * leash)
                self.pos_des[0], self.pos_des[1] = pos_ned_m[0] + err[0], pos_ned_m[1] + err[1]
            vt = sqrt_controller_2d(err, kp, acc_xy_max, dt)
            vt = _limit2((vt[0] + self.vel_des[0], vt[1] + self.vel_des[1]), speed_xy)
            a_e, a_d = _alpha(dt, g("PSC_VELXY_FLTE")), _alpha(dt, g("PSC_VELXY_FLTD"))
            ki, imax = g("PSC_VELXY_I"), g("PSC_VELXY_IMAX") / 100.0
            out = [0.0, 0.0]
            for i in (0, 1):
                raw = vt[i] - vel_ned_m_s[i]
                prev = self._vel_err[i]
                self._vel_err[i] += a_e * (raw - prev)
                self._vel_err_d[i] += a_d * ((self._vel_err[i] - prev) / dt - self._vel_err_d[i])
            # AC_PID_2D::update_i: no growth along the direction the output was limited in
            lim = self._limit_xy
            grow = ki * dt
            di = (self._vel_err[0] * grow, self._vel_err[1] * grow)
            if lim != (0.0, 0.0) and di[0] * lim[0] + di[1] * lim[1] > 0.0:
                di = (0.0, 0.0)
            self._vel_int = list(_limit2((self._vel_int[0] + di[0], self._vel_int[1] + di[1]), imax))
            for i in (0, 1):
                out[i] = (
                    g("PSC_VELXY_P") * self._vel_err[i]
                    + self._vel_int[i]
                    + g("PSC_VELXY_D") * self._vel_err_d[i]
                    + self.acc_des[i]
                )
            acc_xy = (out[0], out[1])
            n = math.hypot(*acc_xy)
            if n > acc_lean_max:  # the lean-angle limit (limit_accel_xy)
                self._limit_xy = (acc_xy[0] / n, acc_xy[1] / n)
                acc_xy = (acc_xy[0] / n * acc_lean_max, acc_xy[1] / n * acc_lean_max)
            else:
                self._limit_xy = (0.0, 0.0)

        # --- vertical: position P (sqrt), velocity P, acceleration PID on the measured acceleration ---
        # ArduPilot works up-positive: u = -d
        kpz = g("PSC_POSZ_P")
        err_u = -(self.pos_des[2] - pos_ned_m[2])
        leash_up = inv_sqrt_controller(speed_up, kpz, acc_z_max)
        leash_dn = inv_sqrt_controller(speed_dn, kpz, acc_z_max)
        if err_u > leash_up or err_u < -leash_dn:
            err_u = max(-leash_dn, min(leash_up, err_u))
            self.pos_des[2] = pos_ned_m[2] - err_u
        vu = max(-speed_dn, min(speed_up, sqrt_controller(err_u, kpz, acc_z_max, dt))) - self.vel_des[2]
        self._vz_err += _alpha(dt, g("PSC_VELZ_FLTE")) * ((vu - -vel_ned_m_s[2]) - self._vz_err)
        acc_u_t = g("PSC_VELZ_P") * self._vz_err - self.acc_des[2]
        acc_u_meas = -(acc_ned_m_s2[2] if acc_ned_m_s2 is not None else 0.0)
        e_cm = 100.0 * (acc_u_t - acc_u_meas)
        self._acc_err += _alpha(dt, g("PSC_ACCZ_FLTE")) * (e_cm - self._acc_err)
        di = g("PSC_ACCZ_I") * self._acc_err * dt
        if not (self._thr_limited > 0 and di > 0.0) and not (self._thr_limited < 0 and di < 0.0):
            imax = g("PSC_ACCZ_IMAX")
            self._acc_int = max(-imax, min(imax, self._acc_int + di))
        thr = hover + 0.001 * (g("PSC_ACCZ_P") * self._acc_err + self._acc_int)
        self._thr_limited = 1 if thr >= 1.0 else (-1 if thr <= 0.0 else 0)
        thr = max(0.0, min(1.0, thr))
        a = _alpha(dt, THROTTLE_CUTOFF_HZ)  # set_throttle_out's filter
        self._throttle = thr if self._throttle is None else self._throttle + a * (thr - self._throttle)
        out_thr = self._throttle
        if att_q is not None:  # get_throttle_boosted
            cos_tilt = rot.body_z_ned(att_q)[2]
            out_thr = out_thr * min(1.0, max(0.0, 10.0 * cos_tilt)) / min(1.0, max(0.5, cos_tilt))
        out_thr = min(1.0, out_thr)

        # --- thrust vector -> attitude (get_thrust_vector: horizontal acceleration against g) ---
        bz = (-acc_xy[0], -acc_xy[1], GRAVITY)
        n = math.sqrt(bz[0] ** 2 + bz[1] ** 2 + bz[2] ** 2)
        body_z = (bz[0] / n, bz[1] / n, bz[2] / n)
        self.thr_sp = (-body_z[0] * out_thr, -body_z[1] * out_thr, -body_z[2] * out_thr)
        return rot.from_body_z_yaw(body_z, sp.yaw_rad), out_thr


__all__ = ["DEFAULT_PARAMS", "NAN", "ACPosControl", "inv_sqrt_controller", "sqrt_controller"]
