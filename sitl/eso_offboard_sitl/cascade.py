"""A PX4-style multicopter position controller (the baseline a user would fly instead).

Follows the structure of PX4's ``PositionControl``: P on position -> velocity setpoint (plus
feed-forward, limited); PID on velocity -> acceleration setpoint (plus feed-forward); acceleration
-> body z axis with the tilt limit and a collective thrust scaled by the hover thrust; vertical
thrust priority with a horizontal margin; integrator anti-windup as PX4 does it. Gains and limits
are PX4's parameter names with PX4's defaults (see ``DEFAULT_GAINS``); the mock overrides the
tilt limit with the vehicle's. Works per sample with the sample's ``dt_s``; no clock of its own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from . import rotation as rot

Vec3 = tuple[float, float, float]
NAN = float("nan")

DEFAULT_GAINS: dict[str, float] = {
    "MPC_XY_P": 0.95,
    "MPC_Z_P": 1.0,
    "MPC_XY_VEL_P_ACC": 1.8,
    "MPC_XY_VEL_I_ACC": 0.4,
    "MPC_XY_VEL_D_ACC": 0.2,
    "MPC_Z_VEL_P_ACC": 4.0,
    "MPC_Z_VEL_I_ACC": 2.0,
    "MPC_Z_VEL_D_ACC": 0.0,
    "MPC_XY_VEL_MAX": 12.0,
    "MPC_Z_VEL_MAX_UP": 3.0,
    "MPC_Z_VEL_MAX_DN": 1.5,
    "MPC_TILTMAX_AIR": 45.0,
    "MPC_THR_MIN": 0.12,
    "MPC_THR_MAX": 1.0,
    "MPC_THR_XY_MARG": 0.3,
    "MPC_THR_HOVER": 0.5,
    "MPC_VELD_LP": 5.0,
}

ONE_G = 9.80665  # PX4's CONSTANTS_ONE_G


@dataclass(frozen=True)
class CascadeSetpoint:
    """Position (m), velocity and acceleration feed-forward (NED); NaN = not given, as in PX4."""

    pos_ned_m: Vec3 = (NAN, NAN, NAN)
    vel_ned_m_s: Vec3 = (NAN, NAN, NAN)
    acc_ned_m_s2: Vec3 = (NAN, NAN, NAN)
    yaw_rad: float = 0.0


def _nz(v: float) -> float:
    return 0.0 if math.isnan(v) else v


def _constrain_xy(v0: tuple[float, float], v1: tuple[float, float], vmax: float) -> tuple[float, float]:
    """PX4 ``ControlMath::constrainXY``: ``v0 + v1`` limited to ``vmax``, giving ``v1`` priority."""
    sx, sy = v0[0] + v1[0], v0[1] + v1[1]
    if math.hypot(sx, sy) <= vmax:
        return (sx, sy)
    n1 = math.hypot(v1[0], v1[1])
    if n1 >= vmax:
        return (v1[0] / n1 * vmax, v1[1] / n1 * vmax) if n1 > 0 else (0.0, 0.0)
    n0 = math.hypot(v0[0], v0[1])
    if n0 < 1e-9:
        return (sx, sy)
    # solve |v1 + s * u0| = vmax for s >= 0, u0 = v0 / |v0|
    ux, uy = v0[0] / n0, v0[1] / n0
    b = ux * v1[0] + uy * v1[1]
    c = n1 * n1 - vmax * vmax
    s = -b + math.sqrt(max(0.0, b * b - c))
    return (v1[0] + s * ux, v1[1] + s * uy)


class PositionCascade:
    """PX4 ``PositionControl`` equivalent: ``update`` -> (q_wxyz setpoint, normalized thrust)."""

    def __init__(self, params: dict[str, float]) -> None:
        self.params = params
        self.reset()

    def reset(self) -> None:
        self.vel_int = [0.0, 0.0, 0.0]
        self.thr_sp: Vec3 = (0.0, 0.0, 0.0)
        self._vel_prev: Vec3 | None = None
        self.vel_dot: list[float] = [0.0, 0.0, 0.0]

    def _update_vel_dot(self, dt_s: float, vel: Vec3) -> None:
        """PX4's D-term input: velocity differenced per sample, low-passed at MPC_VELD_LP (Hz)."""
        if self._vel_prev is not None and dt_s > 0.0:
            fc = self._g("MPC_VELD_LP")
            alpha = 1.0 if fc <= 0.0 else dt_s / (dt_s + 1.0 / (2.0 * math.pi * fc))
            for i in range(3):
                raw = (vel[i] - self._vel_prev[i]) / dt_s
                self.vel_dot[i] += alpha * (raw - self.vel_dot[i])
        self._vel_prev = vel

    def _g(self, name: str) -> float:
        return float(self.params.get(name, DEFAULT_GAINS[name]))

    def update(
        self,
        dt_s: float,
        pos_ned_m: Vec3,
        vel_ned_m_s: Vec3,
        sp: CascadeSetpoint,
        acc_ned_m_s2: Vec3 | None = None,
        att_q: rot.Quat | None = None,
    ) -> tuple[rot.Quat, float]:
        """One controller update on an estimate sample (``dt_s`` since the previous one). PX4's
        controller uses neither the IMU's acceleration nor the attitude (``acc_ned_m_s2``,
        ``att_q``: for the interface ArduPilot's shares)."""
        g = self._g
        self._update_vel_dot(dt_s, vel_ned_m_s)
        acc_ned_m_s2 = self.vel_dot
        hover = g("MPC_THR_HOVER")
        thr_min, thr_max = g("MPC_THR_MIN"), g("MPC_THR_MAX")
        tilt_max = math.radians(g("MPC_TILTMAX_AIR"))
        kp = (g("MPC_XY_P"), g("MPC_XY_P"), g("MPC_Z_P"))
        kvp = (g("MPC_XY_VEL_P_ACC"), g("MPC_XY_VEL_P_ACC"), g("MPC_Z_VEL_P_ACC"))
        kvi = (g("MPC_XY_VEL_I_ACC"), g("MPC_XY_VEL_I_ACC"), g("MPC_Z_VEL_I_ACC"))
        kvd = (g("MPC_XY_VEL_D_ACC"), g("MPC_XY_VEL_D_ACC"), g("MPC_Z_VEL_D_ACC"))

        # --- position control: vel_sp = Kp (pos_sp - pos) + vel_ff, limited ---
        vp = [
            0.0 if math.isnan(sp.pos_ned_m[i]) else kp[i] * (sp.pos_ned_m[i] - pos_ned_m[i]) for i in range(3)
        ]
        ff = sp.vel_ned_m_s
        vel_sp = [NAN, NAN, NAN]
        for i in range(3):
            if not math.isnan(sp.pos_ned_m[i]) or not math.isnan(ff[i]):
                vel_sp[i] = vp[i] + _nz(ff[i])
        if not math.isnan(vel_sp[0]) and not math.isnan(vel_sp[1]):
            vel_sp[0], vel_sp[1] = _constrain_xy(
                (vp[0], vp[1]), (_nz(ff[0]), _nz(ff[1])), g("MPC_XY_VEL_MAX")
            )
        if not math.isnan(vel_sp[2]):
            vel_sp[2] = min(max(vel_sp[2], -g("MPC_Z_VEL_MAX_UP")), g("MPC_Z_VEL_MAX_DN"))

        # --- velocity control: acc_sp = acc_ff + P e + I - D vel_dot ---
        acc_sp = [_nz(a) for a in sp.acc_ned_m_s2]
        vel_err = [0.0, 0.0, 0.0]
        for i in range(3):
            if math.isnan(vel_sp[i]):
                continue
            vel_err[i] = vel_sp[i] - vel_ned_m_s[i]
            acc_sp[i] += kvp[i] * vel_err[i] + self.vel_int[i] - kvd[i] * acc_ned_m_s2[i]

        # --- acceleration -> thrust vector (PX4 _accelerationControl) ---
        bz = (-acc_sp[0], -acc_sp[1], ONE_G)
        n = math.sqrt(bz[0] ** 2 + bz[1] ** 2 + bz[2] ** 2)
        bz = (bz[0] / n, bz[1] / n, bz[2] / n)
        bz = _limit_tilt(bz, tilt_max)  # bz: body z (down) axis; thrust along -bz
        collective = acc_sp[2] * (hover / ONE_G) - hover
        collective /= bz[2]
        collective = min(collective, -thr_min)
        thr = [bz[0] * collective, bz[1] * collective, bz[2] * collective]

        # --- vertical integrator anti-windup ---
        if (thr[2] >= -thr_min and vel_err[2] >= 0.0) or (thr[2] <= -thr_max and vel_err[2] <= 0.0):
            vel_err[2] = 0.0
        # --- vertical priority with a horizontal margin ---
        thr_xy = math.hypot(thr[0], thr[1])
        allocated_xy = min(thr_xy, g("MPC_THR_XY_MARG"))
        thr_z_max_sq = thr_max * thr_max - allocated_xy * allocated_xy
        thr[2] = max(thr[2], -math.sqrt(max(0.0, thr_z_max_sq)))
        thr_xy_max_sq = thr_max * thr_max - thr[2] * thr[2]
        thr_xy_max = math.sqrt(thr_xy_max_sq) if thr_xy_max_sq > 0.0 else 0.0
        if thr_xy > thr_xy_max:
            thr[0], thr[1] = thr[0] / thr_xy * thr_xy_max, thr[1] / thr_xy * thr_xy_max
        # --- horizontal anti-windup (tracking) ---
        acc_xy_prod = (thr[0] * ONE_G / hover, thr[1] * ONE_G / hover)
        arw = 2.0 / kvp[0] if kvp[0] > 0.0 else 0.0
        if acc_sp[0] ** 2 + acc_sp[1] ** 2 > acc_xy_prod[0] ** 2 + acc_xy_prod[1] ** 2:
            vel_err[0] -= arw * (acc_sp[0] - acc_xy_prod[0])
            vel_err[1] -= arw * (acc_sp[1] - acc_xy_prod[1])
        for i in range(3):
            if not math.isnan(vel_sp[i]):
                self.vel_int[i] += vel_err[i] * kvi[i] * dt_s
        self.vel_int[2] = max(-ONE_G, min(ONE_G, self.vel_int[2]))
        self.thr_sp = (thr[0], thr[1], thr[2])

        # --- thrust vector -> attitude + thrust (PX4 thrustToAttitude / bodyzToAttitude) ---
        mag = math.sqrt(thr[0] ** 2 + thr[1] ** 2 + thr[2] ** 2)
        body_z = (-thr[0] / mag, -thr[1] / mag, -thr[2] / mag)
        return rot.from_body_z_yaw(body_z, sp.yaw_rad), mag


def _limit_tilt(bz_up: Vec3, max_tilt_rad: float) -> Vec3:
    """PX4 ``ControlMath::limitTilt`` against the NED down axis (0, 0, 1)."""
    dot = max(-1.0, min(1.0, bz_up[2]))
    angle = math.acos(dot)
    if angle <= max_tilt_rad:
        return bz_up
    h = math.hypot(bz_up[0], bz_up[1])
    if h < 1e-9:
        return bz_up
    s = math.sin(max_tilt_rad) / h
    return (bz_up[0] * s, bz_up[1] * s, math.cos(max_tilt_rad))
