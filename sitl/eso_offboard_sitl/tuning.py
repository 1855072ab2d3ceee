"""A per-class tuning rule for the mock autopilots' own position controllers.

The stock rows fly the autopilots' defaults (PX4 ``mc_pos_control`` parameters, ArduCopter
``AC_PosControl``'s), which are made for a ~2 kg vehicle and a cautious bandwidth. A user who
tunes the autopilot sets the gains from how fast the vehicle realises an acceleration. This rule
does that from the lags the vehicle profile states, the way a loop-shaping tuner would, and keeps
every value inside the range the autopilot documents.

The lags. An acceleration setpoint reaches the air frame through

- horizontally: the attitude loop (``attitude_time_constant_s``) and the motors
  (``thrust_time_constant_s``), since the tilt and the collective that tilts both change;
- vertically: the motors only;

and the controller sees the result through its own estimator: the estimate's age at the
controller (``Profile.estimator_delay_s``) and half its sample period (a zero-order hold). So

    tau_xy = tau_att + tau_motor + d_est + T_est / 2
    tau_z  =           tau_motor + d_est + T_est / 2

A velocity loop ``K / s`` around a lag ``tau`` crosses over at ``K`` with phase margin
``90 deg - atan(K tau)`` (a delay counts as lag to first order), so the velocity P gain is a
fixed multiple of ``1 / tau``: ``omega_v = beta / tau``. Vertically ``BETA_Z`` 0.9 (~48 deg on
the motor lag). Horizontally the lag is mostly the attitude loop's first-order response, which
costs less phase than the same time as a delay, and PX4's derivative term adds damping:
``BETA_XY`` 1.6, the best of a sweep (0.6 to 2 flown by ``scripts/benchmarks/cascade_tuning.py
--beta``: every class flew its gusty hover and helix better the higher the bandwidth, up to the
range's end). The position loop sits a factor ``POS_RATIO_XY`` / ``POS_RATIO_Z`` below it (a
cascade's usual separation; PX4's own defaults have 1.8 / 0.95 = 1.9 horizontally, 4 / 1
vertically), and the velocity integrator's zero at ``1 / (INT_RATIO tau)``: ``I = P / (INT_RATIO
tau)`` (the sweep: ``P / (3 tau)`` and ``P / (1.5 tau)`` wind up on the heavy class's tilt limit,
``omega_v / 6`` leaves the light classes' gust error uncorrected). Every value is then clamped
to its documented range; the bandwidth is clamped before the ratios, so the loops keep their
separation at the range's end. The derivative terms stay where the sweep left them: PX4's
MPC_XY_VEL_D_ACC at its floor 0.1 (0.2 and 0.4 fly the gusty helix worse), ArduCopter's
PSC_VELXY_D at its default 0.5 (0, 0.25 and 1 no better). The same shape holds for the two
personalities; only the names and the units differ.

Sources of the ranges (the ``min`` / ``max`` of each parameter):

- PX4: ``src/modules/mc_pos_control/multicopter_position_control_gain_params.yaml``
  (the PX4 parameter reference, docs.px4.io ``advanced_config/parameter_reference``):
  MPC_XY_P 0..2, MPC_Z_P 0.1..1.5, MPC_XY_VEL_P_ACC 1.2..5, MPC_XY_VEL_I_ACC 0..60,
  MPC_XY_VEL_D_ACC 0.1..2, MPC_Z_VEL_P_ACC 2..15, MPC_Z_VEL_I_ACC 0.2..3, MPC_Z_VEL_D_ACC 0..2;
  ``multicopter_position_control_limits_params.yaml``: MPC_THR_MIN 0.05..0.5 (default 0.12).
  The thrust floor is lowered only where the default leaves no room to push down: at most 0.4
  of the hover thrust (a 0.6 g downward acceleration), never above the default. A
  thrust-to-weight-8 vehicle hovers at 0.125, where the default floor of 0.12 holds the
  collective within 4 % of hover from below and the vertical loop cycles on it.
  The gains act as in ``PositionControl.cpp`` (``_positionControl``: ``vel_sp = Kp e_pos + ff``;
  ``_velocityControl``: ``acc_sp = Kp e_vel + I - D vel_dot + ff``), which ``cascade.py`` follows.
- ArduCopter: ``libraries/AC_AttitudeControl/AC_PosControl.cpp`` ``var_info`` (the ArduPilot
  Copter parameter list, ardupilot.org ``copter/docs/parameters.html``): PSC_POSXY_P 0.5..2,
  PSC_VELXY_P 0.1..6, PSC_VELXY_I 0.02..1, PSC_VELXY_D 0..1, PSC_POSZ_P 1..3, PSC_VELZ_P 1..8,
  PSC_ACCZ_P 0.2..1.5, PSC_ACCZ_I 0..3, PSC_JERK_XY 1..20 m/s^3, PSC_JERK_Z 5..50 m/s^3;
  ``libraries/AC_WPNav/AC_WPNav.cpp``: WPNAV_ACCEL 50..500 cm/s^2, WPNAV_ACCEL_Z 50..500 cm/s^2.
  The acceleration loop follows the Copter tuning guide (ardupilot.org ``copter/docs/
  tuning-process-instructions``: PSC_ACCZ_P = MOT_THST_HOVER, PSC_ACCZ_I = 2 PSC_ACCZ_P), which
  makes its loop gain about one whatever the hover thrust.
"""

from __future__ import annotations

import math

from .ac_poscontrol import DEFAULT_PARAMS as PSC_DEFAULTS
from .profile import Profile

BETA_XY = 1.6  # horizontal velocity crossover x effective lag (the sweep's best; see docstring)
BETA_Z = 0.9  # vertical
POS_RATIO_XY = 2.5  # velocity over position bandwidth, horizontal
POS_RATIO_Z = 4.0  # and vertical (PX4's defaults: 4 / 1)
INT_RATIO = 4.0  # the integrator's zero at 1 / (INT_RATIO tau): I = P / (INT_RATIO tau)
JERK_TIME_S = 0.5  # ArduCopter's jerk limit: the tilt limit's acceleration reached in this long (x the lag)

PX4_RANGES: dict[str, tuple[float, float]] = {
    "MPC_XY_P": (0.0, 2.0),
    "MPC_Z_P": (0.1, 1.5),
    "MPC_XY_VEL_P_ACC": (1.2, 5.0),
    "MPC_XY_VEL_I_ACC": (0.0, 60.0),
    "MPC_XY_VEL_D_ACC": (0.1, 2.0),
    "MPC_Z_VEL_P_ACC": (2.0, 15.0),
    "MPC_Z_VEL_I_ACC": (0.2, 3.0),
    "MPC_Z_VEL_D_ACC": (0.0, 2.0),
    "MPC_THR_MIN": (0.05, 0.5),
}
ARDUPILOT_RANGES: dict[str, tuple[float, float]] = {
    "PSC_POSXY_P": (0.5, 2.0),
    "PSC_VELXY_P": (0.1, 6.0),
    "PSC_VELXY_I": (0.02, 1.0),
    "PSC_VELXY_D": (0.0, 1.0),
    "PSC_POSZ_P": (1.0, 3.0),
    "PSC_VELZ_P": (1.0, 8.0),
    "PSC_ACCZ_P": (0.2, 1.5),
    "PSC_ACCZ_I": (0.0, 3.0),
    "PSC_JERK_XY": (1.0, 20.0),
    "PSC_JERK_Z": (5.0, 50.0),
    "WPNAV_ACCEL": (50.0, 500.0),
    "WPNAV_ACCEL_Z": (50.0, 500.0),
}


def effective_lags(profile: Profile) -> tuple[float, float]:
    """``(tau_xy, tau_z)``: the lag from an acceleration setpoint to its effect as the
    autopilot's controller sees it, horizontally and vertically (s; module docstring)."""
    seen = profile.estimator_delay_s + 0.5 / profile.estimator_rate_hz
    tau_m = profile.thrust_time_constant_s
    return profile.attitude_time_constant_s + tau_m + seen, tau_m + seen


def _clamp(ranges: dict[str, tuple[float, float]], values: dict[str, float]) -> dict[str, float]:
    out = {}
    for name, v in values.items():
        lo, hi = ranges[name]
        out[name] = round(min(hi, max(lo, v)), 3)
    return out


def tuned_params(
    autopilot: str, profile: Profile, beta: float = 1.0, int_ratio: float = INT_RATIO
) -> dict[str, float]:
    """The autopilot's position-controller parameters for the vehicle of ``profile``: PX4
    ``MPC_*`` for ``"px4"``, ArduCopter ``PSC_*`` for ``"ardupilot"``, each within its
    documented range (module docstring). ``beta`` scales every bandwidth and ``int_ratio`` sets
    the integrators (a sweep's knobs)."""
    tau_xy, tau_z = effective_lags(profile)
    w_xy, w_z = beta * BETA_XY / tau_xy, beta * BETA_Z / tau_z
    if autopilot == "px4":
        vxy = min(w_xy, PX4_RANGES["MPC_XY_VEL_P_ACC"][1])  # what the range allows, before the ratios
        vz = min(w_z, PX4_RANGES["MPC_Z_VEL_P_ACC"][1])
        return _clamp(
            PX4_RANGES,
            {
                "MPC_XY_P": vxy / POS_RATIO_XY,
                "MPC_XY_VEL_P_ACC": vxy,
                "MPC_XY_VEL_I_ACC": vxy / (int_ratio * tau_xy),
                "MPC_XY_VEL_D_ACC": PX4_RANGES["MPC_XY_VEL_D_ACC"][0],
                "MPC_Z_P": vz / POS_RATIO_Z,
                "MPC_Z_VEL_P_ACC": vz,
                "MPC_Z_VEL_I_ACC": vz / (int_ratio * tau_z),
                "MPC_THR_MIN": min(0.12, 0.4 / profile.thrust_to_weight),
            },
        )
    if autopilot == "ardupilot":
        vxy = min(w_xy, ARDUPILOT_RANGES["PSC_VELXY_P"][1])
        vz = min(w_z, ARDUPILOT_RANGES["PSC_VELZ_P"][1])
        hover = 1.0 / profile.thrust_to_weight
        g = profile.gravity_m_s2
        acc_xy = g * math.tan(math.radians(profile.tilt_limit_deg))  # the lean limit's acceleration
        acc_up = g * (profile.thrust_to_weight - 1.0)
        lo, hi = ARDUPILOT_RANGES["PSC_ACCZ_P"]
        accz_p = min(hi, max(lo, hover))  # the guide's P, within its range; I twice that
        return _clamp(
            ARDUPILOT_RANGES,
            {
                "PSC_POSXY_P": vxy / POS_RATIO_XY,
                "PSC_VELXY_P": vxy,
                "PSC_VELXY_I": vxy / (int_ratio * tau_xy),
                "PSC_VELXY_D": PSC_DEFAULTS["PSC_VELXY_D"],  # the sweep: 0, 0.25, 1 no better
                "PSC_POSZ_P": vz / POS_RATIO_Z,
                "PSC_VELZ_P": vz,
                "PSC_ACCZ_P": accz_p,
                "PSC_ACCZ_I": 2.0 * accz_p,
                # the target's shaping: the vehicle's accelerations, reached within one lag
                "PSC_JERK_XY": acc_xy / tau_xy,
                "PSC_JERK_Z": acc_up / tau_z,
                "WPNAV_ACCEL": 100.0 * acc_xy,
                "WPNAV_ACCEL_Z": 100.0 * acc_up,
            },
        )
    raise ValueError(f"autopilot must be 'px4' or 'ardupilot', got {autopilot!r}")


__all__ = ["ARDUPILOT_RANGES", "PX4_RANGES", "effective_lags", "tuned_params"]
