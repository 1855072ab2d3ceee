"""The mock's rigid-body plant: the paper's translational dynamics (6) with the vehicle around it.

``M mu' = -C mu + M g + tau_d + tau`` where ``tau`` is the rotor thrust along body ``-z`` of the
*actual* attitude. Around (6): a first-order attitude lag with a rate limit towards the attitude
setpoint (given body rates instead: a first-order rate loop towards them), a first-order thrust
lag, a motor curve, linear and quadratic drag relative to the air, and ground contact at
``z = 0`` (NED, home on the ground): no sinking, no sliding while resting.
Integration: semi-implicit Euler at the profile's physics rate.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

from . import rotation as rot
from .profile import Profile

Vec3 = tuple[float, float, float]
_ZERO3: Vec3 = (0.0, 0.0, 0.0)


@dataclass
class PlantState:
    """True state (NED, SI). ``thrust_n`` is the realised rotor force magnitude."""

    pos_ned_m: Vec3 = (0.0, 0.0, 0.0)
    vel_ned_m_s: Vec3 = (0.0, 0.0, 0.0)
    acc_ned_m_s2: Vec3 = (0.0, 0.0, 0.0)
    q_wxyz: rot.Quat = rot.IDENTITY
    rates_frd_rad_s: Vec3 = (0.0, 0.0, 0.0)
    thrust_n: float = 0.0
    on_ground: bool = True
    dist_force_ned_n: Vec3 = (0.0, 0.0, 0.0)  # tau_d as defined in truth.py (see sigma there)
    sigma_ned_m_s2: Vec3 = (0.0, 0.0, 0.0)
    dist_t_s: float | None = None  # disturbance time the last step used (None: disarmed)


def hover_thrust(profile: Profile, linearisation_factor: float) -> float:
    """Normalized thrust that hovers: the plant's motor curve seen through the autopilot's
    linearisation (THR_MDL_FAC / MOT_THST_EXPO) ``T = (1-f) u + f u^2`` of the motor command u."""
    frac = 1.0 / profile.thrust_to_weight  # hover force / max force
    k = profile.motor_quadratic_factor
    u = frac if k <= 0 else (-(1 - k) + math.sqrt((1 - k) ** 2 + 4 * k * frac)) / (2 * k)
    f = linearisation_factor
    return (1 - f) * u + f * u * u


class Disturbance:
    """The profile's external force as a function of the disturbance time ``t_s`` (see profile)."""

    def __init__(self, profile: Profile, seed: int) -> None:
        d = profile.disturbance
        self.cfg = d
        self._rng = random.Random(seed)
        self._gust: list[float] = [0.0, 0.0, 0.0]
        self._wind_gust: list[float] = [0.0, 0.0, 0.0]

    def wind_ned_m_s(self, t_s: float | None, dt_s: float) -> Vec3:
        """The air velocity: the constant wind plus the OU gust (advanced by ``dt_s`` when armed)."""
        d = self.cfg
        wx, wy, wz = d.wind_ned_m_s
        if d.wind_gust_std_m_s > 0.0 and t_s is not None:
            a = math.exp(-dt_s / d.wind_gust_time_constant_s)
            b = d.wind_gust_std_m_s * math.sqrt(1.0 - a * a)
            g = self._wind_gust
            for i in range(3):
                g[i] = a * g[i] + b * self._rng.gauss(0.0, 1.0)
            wx, wy, wz = wx + g[0], wy + g[1], wz + g[2]
        return (wx, wy, wz)

    def mass_scale(self, t_s: float | None) -> float:
        """True mass over the profile's: the payload step (1 before it, and while disarmed)."""
        d = self.cfg
        if d.payload_step_frac != 0.0 and t_s is not None and t_s >= d.payload_step_t_s:
            return 1.0 + d.payload_step_frac
        return 1.0

    def thrust_scale(self, t_s: float | None) -> float:
        """Realised over modelled thrust: the constant scale times the battery sag."""
        d = self.cfg
        k = d.thrust_scale
        if d.thrust_sag_frac > 0.0 and t_s is not None:
            k *= 1.0 - d.thrust_sag_frac * min(1.0, t_s / d.thrust_sag_s)
        return k

    def force_ned_n(self, t_s: float | None, dt_s: float) -> Vec3:
        """The force at disturbance time ``t_s``; None (disarmed) = no external force."""
        if t_s is None:
            return (0.0, 0.0, 0.0)
        d = self.cfg
        fx, fy, fz = d.constant_n
        if d.paper:
            s, c = math.sin(t_s), math.cos(t_s)
            k = d.paper_scale
            fx += k * 6.0 * s
            fy += k * 4.0 * c
            fz += k * 8.0 * s * c
        if d.gust_std_n > 0.0:
            # Exact OU discretisation: stationary std gust_std_n, correlation time gust_time_constant_s.
            a = math.exp(-dt_s / d.gust_time_constant_s)
            b = d.gust_std_n * math.sqrt(1.0 - a * a)
            g = self._gust
            for i in range(3):
                g[i] = a * g[i] + b * self._rng.gauss(0.0, 1.0)
            fx, fy, fz = fx + g[0], fy + g[1], fz + g[2]
        return (fx, fy, fz)


class Plant:
    """Physics of one vehicle. ``step`` advances by ``dt_s`` with the given setpoints."""

    def __init__(self, profile: Profile, seed: int = 0) -> None:
        self.p = profile
        self.state = PlantState()
        self.disturbance = Disturbance(profile, seed)
        self._max_tilt = math.radians(profile.tilt_limit_deg)
        self._rate_max = math.radians(profile.attitude_rate_limit_deg_s)
        # the last setpoint and motor command with what they give (they change far less often
        # than the physics steps: each autopilot update, not each of the 1 kHz steps)
        self._q_sp_in: rot.Quat | None = None
        self._q_sp_limited: rot.Quat | None = None
        self._motor_in = -1.0
        self._motor_force_n = 0.0

    def motor_force_n(self, motor_cmd: float) -> float:
        """Real motor curve: force for motor command ``u`` in [0, 1]."""
        u = min(1.0, max(0.0, motor_cmd))
        k = self.p.motor_quadratic_factor
        return self.p.max_thrust_n * ((1.0 - k) * u + k * u * u)

    def step(
        self,
        dt_s: float,
        q_sp: rot.Quat | None,
        rates_sp_frd: Vec3 | None,
        motor_cmd: float,
        dist_t_s: float | None,
    ) -> None:
        """Advance by ``dt_s``.

        ``q_sp``: attitude setpoint (tilt-limited here), or None to follow ``rates_sp_frd`` (body
        rates, rad/s), or hold the attitude when both are None. ``motor_cmd``: motor command in
        [0, 1] (already through the autopilot's THR_MDL_FAC inversion). ``dist_t_s``: time
        argument of the disturbance.
        """
        p, s = self.p, self.state
        # --- attitude: first-order lag with rate limit (body frame error) ---
        q = s.q_wxyz
        if q_sp is not None:
            if q_sp is not self._q_sp_in:
                self._q_sp_in, self._q_sp_limited = q_sp, rot.limit_tilt(q_sp, self._max_tilt)
            q_sp = self._q_sp_limited
            if p.attitude_time_constant_s <= 0.0:
                q, w = q_sp, _ZERO3
            else:
                e = rot.rotvec_between(q, q_sp)
                k = 1.0 / p.attitude_time_constant_s
                w = (e[0] * k, e[1] * k, e[2] * k)
        elif rates_sp_frd is not None:
            w = rates_sp_frd
            tr, ty = p.rate_time_constant_s, p.yaw_rate_time_constant_s
            if tr > 0.0 or ty > 0.0:  # the airframe's rate loop: first order towards the command
                w0 = s.rates_frd_rad_s
                kr = 1.0 if tr <= 0.0 else min(1.0, dt_s / tr)
                ky = 1.0 if ty <= 0.0 else min(1.0, dt_s / ty)
                w = (w0[0] + (w[0] - w0[0]) * kr, w0[1] + (w[1] - w0[1]) * kr, w0[2] + (w[2] - w0[2]) * ky)
        else:
            w = _ZERO3
        wx_, wy_, wz_ = w
        rate_max = self._rate_max
        if rate_max > 0.0:
            n = math.sqrt(wx_ * wx_ + wy_ * wy_ + wz_ * wz_)
            if n > rate_max:
                w = (wx_ * rate_max / n, wy_ * rate_max / n, wz_ * rate_max / n)
        if w != _ZERO3:  # followed rates tilt as far as they take it: the limit is the autopilot's
            q = rot.integrate(q, w, dt_s)
        s.q_wxyz, s.rates_frd_rad_s = q, w
        # --- thrust: first-order lag on the force ---
        if motor_cmd != self._motor_in:
            self._motor_in, self._motor_force_n = motor_cmd, self.motor_force_n(motor_cmd)
        target_n = self._motor_force_n
        tau_t = p.thrust_time_constant_s
        if tau_t <= 0.0:
            thrust = target_n
        else:
            thrust = s.thrust_n + (target_n - s.thrust_n) * min(1.0, dt_s / tau_t)
        s.thrust_n = thrust
        qw, qx, qy, qz = q  # body z in NED (rot.body_z_ned), inline: this runs at every step
        tx = -thrust * (2.0 * (qx * qz + qw * qy))
        ty = -thrust * (2.0 * (qy * qz - qw * qx))
        tz = -thrust * (1.0 - 2.0 * (qx * qx + qy * qy))
        # --- aerodynamic drag relative to the air, and the external disturbance ---
        vx, vy, vz = s.vel_ned_m_s
        dist = self.disturbance
        wx, wy, wz = dist.wind_ned_m_s(dist_t_s, dt_s)
        ax_, ay_, az_ = vx - wx, vy - wy, vz - wz
        cl, cq = p.drag_linear_n_s_m, p.drag_quadratic_n_s2_m2
        air = math.sqrt(ax_ * ax_ + ay_ * ay_ + az_ * az_)
        dx = -cl[0] * ax_ - cq[0] * air * ax_
        dy = -cl[1] * ay_ - cq[1] * air * ay_
        dz = -cl[2] * az_ - cq[2] * air * az_
        fd = dist.force_ned_n(dist_t_s, dt_s)
        s.dist_t_s = dist_t_s
        m, g = p.mass_kg, p.gravity_m_s2
        km, kt = dist.mass_scale(dist_t_s), dist.thrust_scale(dist_t_s)
        # sigma = everything but gravity, the modelled thrust and the ground reaction, per unit of
        # the profile's mass (a payload or a thrust scale shows in it as the model error it is);
        # tau_d := M sigma + C mu so that sigma = (tau_d - C mu) / M exactly (paper (7)).
        mt = m * km
        acc0 = (dx + fd[0] + kt * tx) / mt
        acc1 = (dy + fd[1] + kt * ty) / mt
        acc2 = g + (dz + fd[2] + kt * tz) / mt
        sig0, sig1, sig2 = acc0 - tx / m, acc1 - ty / m, acc2 - g - tz / m
        s.sigma_ned_m_s2 = (sig0, sig1, sig2)
        s.dist_force_ned_n = (m * sig0 + cl[0] * vx, m * sig1 + cl[1] * vy, m * sig2 + cl[2] * vz)
        # --- ground contact (z = 0 is the ground; NED z down) ---
        px, py, pz = s.pos_ned_m
        if s.on_ground:
            if acc2 < 0.0:  # net force upwards: lift off
                s.on_ground = False
            else:
                s.vel_ned_m_s = (0.0, 0.0, 0.0)
                s.acc_ned_m_s2 = (0.0, 0.0, 0.0)
                s.pos_ned_m = (px, py, 0.0)
                return
        vx, vy, vz = vx + acc0 * dt_s, vy + acc1 * dt_s, vz + acc2 * dt_s
        px, py, pz = px + vx * dt_s, py + vy * dt_s, pz + vz * dt_s
        if pz >= 0.0:
            pz, s.on_ground = 0.0, True
            vx = vy = vz = 0.0
        s.pos_ned_m, s.vel_ned_m_s, s.acc_ned_m_s2 = (px, py, pz), (vx, vy, vz), (acc0, acc1, acc2)
