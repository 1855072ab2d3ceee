"""From a force (N, NED) and a yaw to an attitude quaternion and a normalized thrust, and back.

Attitude (PX4's ``bodyzToAttitude`` in
``src/modules/mc_pos_control/PositionControl/ControlMath.cpp``): thrust acts along body ``-z``
(FRD), so ``z_B = -F/|F|``; with ``y_C = (-sin yaw, cos yaw, 0)``, ``x_B = normalize(y_C x z_B)``,
``y_B = z_B x x_B`` and ``R = [x_B y_B z_B]`` (body FRD -> NED, columns the body axes in NED).
``q_wxyz`` is the Hamilton quaternion of ``R``: the attitude ``SET_ATTITUDE_TARGET.q`` expects
(rotation from local NED to body FRD, as MAVLink words it); pure yaw ``psi`` gives
``(cos psi/2, 0, 0, sin psi/2)``. The quaternion is returned with ``w >= 0`` and the yaw wrapped
to (-pi, pi] first, so equal inputs give equal outputs.

Thrust (:class:`ThrustModel`): the vehicle produces ``|F| = F_full * c(u)`` for a command ``u``
in 0..1 with the motor curve ``c(u) = fac u^2 + (1 - fac) u`` (PX4's ``THR_MDL_FAC`` model;
``fac = 0`` is linear) and ``F_full = M g / c(hover_thrust)``. :func:`attitude_thrust_from_force`
inverts it: ``u = c^-1(|F| / F_full)``, clamped to ``[thrust_min, thrust_max]``. Where the
curve lives matters: PX4's mixer already applies the inverse of its own ``THR_MDL_FAC``, so a
thrust setpoint is linear in thrust when that parameter is right (leave ``thr_mdl_fac = 0``
here); set it when the command reaches the motors uncompensated (the autopilot's compensation
off or mis-set, or a simulator modelling the curve). A residual scale error ends up in
``sigma_z`` and the ESO absorbs it.
- PX4: the value is sent as is (PX4 applies no hover scaling and no tilt compensation).
- ArduPilot with ``GUID_OPTIONS`` bit 3 (throttle, not climb rate): ArduPilot divides the
  throttle by ``cos(tilt)`` (limited to a boost of 2) when ``ATC_ANGLE_BOOST`` is on, so with
  ``angle_boost=True`` the sent value is pre-multiplied by ``max(cos(tilt), 0.5)``.

Edge cases: a zero force (``|F| < 1e-9 N``) or a force that does not point up (tilt of
89.9999 deg or more, ``F_z >= -1e-6 |F|``: the vehicle on its side or inverted) gives the level
attitude with the given yaw and ``thrust_min``; non-finite input likewise. The saturation stage
upstream keeps real commands far from these cases.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from eso_offboard.core.params import ParamError, bounded, check_params
from eso_offboard.core.vec3 import Quat, Vec3


@dataclass(frozen=True, slots=True)
class ThrustModel:
    """The airframe as the controller models it (the ``vehicle`` config section): normalized
    thrust <-> force magnitude. ``hover_thrust``: the command that hovers at ``mass_kg``
    (``MPC_THR_HOVER`` / ``MOT_THST_HOVER`` as a prior); ``thrust_min``/``thrust_max``: the range of
    every command sent. Defaults: a 2 kg vehicle with thrust-to-weight 2 (paper Section V: M = 2)."""

    hover_thrust: float = bounded(0.5, gt=0.0, le=1.0, doc="normalized command that hovers")
    mass_kg: float = bounded(2.0, gt=0.0, le=1000.0)
    thr_mdl_fac: float = bounded(0.0, ge=0.0, le=1.0, doc="motor curve, as PX4 THR_MDL_FAC")
    gravity_m_s2: float = bounded(9.8, gt=0.0, le=100.0)
    thrust_min: float = bounded(0.05, ge=0.0, le=1.0)
    thrust_max: float = bounded(1.0, gt=0.0, le=1.0)
    angle_boost: bool = False

    def __post_init__(self) -> None:
        check_params(self)
        if not self.thrust_min < self.thrust_max:
            raise ParamError(
                "thrust_min", f"must be below thrust_max ({self.thrust_max:g}), got {self.thrust_min:g}"
            )

    def curve(self, u: float) -> float:
        """Relative thrust ``fac u^2 + (1 - fac) u`` produced by command ``u``."""
        return self.thr_mdl_fac * u * u + (1.0 - self.thr_mdl_fac) * u

    def curve_inverse(self, rel: float) -> float:
        """The command ``u >= 0`` with ``curve(u) = rel`` (``rel >= 0``)."""
        fac = self.thr_mdl_fac
        if fac == 0.0:
            return rel
        b = 1.0 - fac
        return 2.0 * rel / (b + math.sqrt(b * b + 4.0 * fac * rel))  # stable form of the quadratic root

    @property
    def full_thrust_n(self) -> float:
        """Force at command 1 (N): ``M g / curve(hover_thrust)``."""
        return self.mass_kg * self.gravity_m_s2 / self.curve(self.hover_thrust)

    def force_n(self, thrust_norm: float) -> float:
        """Force magnitude (N) for a normalized motor command (no angle boost)."""
        return self.full_thrust_n * self.curve(thrust_norm)


def wrap_pi(angle_rad: float) -> float:
    """Wrap to (-pi, pi]."""
    a = math.fmod(angle_rad + math.pi, 2.0 * math.pi)
    if a <= 0.0:
        a += 2.0 * math.pi
    return a - math.pi


def quat_from_rotation(r: Sequence[Sequence[float]]) -> Quat:
    """Hamilton quaternion (w >= 0) of a rotation matrix given as rows (Shepperd's method)."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = r
    tr = r00 + r11 + r22
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        w, x, y, z = 0.25 * s, (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s
    elif r00 > r11 and r00 > r22:
        s = 2.0 * math.sqrt(1.0 + r00 - r11 - r22)
        w, x, y, z = (r21 - r12) / s, 0.25 * s, (r01 + r10) / s, (r02 + r20) / s
    elif r11 > r22:
        s = 2.0 * math.sqrt(1.0 + r11 - r00 - r22)
        w, x, y, z = (r02 - r20) / s, (r01 + r10) / s, 0.25 * s, (r12 + r21) / s
    else:
        s = 2.0 * math.sqrt(1.0 + r22 - r00 - r11)
        w, x, y, z = (r10 - r01) / s, (r02 + r20) / s, (r12 + r21) / s, 0.25 * s
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    n = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
    return (w * n, x * n, y * n, z * n)


def body_z_ned(q_wxyz: Sequence[float]) -> Vec3:
    """Body z axis (FRD down) expressed in NED: third column of R(q)."""
    w, x, y, z = q_wxyz[0], q_wxyz[1], q_wxyz[2], q_wxyz[3]
    n2 = w * w + x * x + y * y + z * z
    s = 2.0 / n2 if n2 > 0.0 else 0.0
    return (s * (x * z + w * y), s * (y * z - w * x), 1.0 - s * (x * x + y * y))


def attitude_from_body_z(zx: float, zy: float, zz: float, yaw_rad: float) -> Quat:
    """PX4 ``bodyzToAttitude`` for a unit body z (NED) with ``zz > 0`` (vehicle upright)."""
    sy, cy = math.sin(yaw_rad), math.cos(yaw_rad)
    # x_B = y_C x z_B with y_C = (-sin yaw, cos yaw, 0)
    bx, by, bz = cy * zz, sy * zz, -sy * zy - cy * zx
    n = 1.0 / math.sqrt(bx * bx + by * by + bz * bz)  # >= zz > 0
    bx, by, bz = bx * n, by * n, bz * n
    # y_B = z_B x x_B
    cx, cyy, cz = zy * bz - zz * by, zz * bx - zx * bz, zx * by - zy * bx
    return quat_from_rotation(((bx, cx, zx), (by, cyy, zy), (bz, cz, zz)))


def attitude_thrust_from_force(
    force_ned_n: Sequence[float], yaw_rad: float, model: ThrustModel
) -> tuple[Quat, float]:
    """``(q_wxyz, thrust_norm)`` realising ``force_ned_n`` with heading ``yaw_rad`` (see module doc)."""
    fx, fy, fz = force_ned_n[0], force_ned_n[1], force_ned_n[2]
    yaw = yaw_rad if -math.pi < yaw_rad <= math.pi else (wrap_pi(yaw_rad) if math.isfinite(yaw_rad) else 0.0)
    f2 = fx * fx + fy * fy + fz * fz
    fn = math.sqrt(f2)
    if not (f2 > 1e-18 and fz < -1e-6 * fn and f2 < math.inf):  # zero, not upward, or non-finite
        h = 0.5 * yaw
        return (math.cos(h), 0.0, 0.0, math.sin(h)), model.thrust_min

    zx, zy, zz = -fx / fn, -fy / fn, -fz / fn
    q = attitude_from_body_z(zx, zy, zz, yaw)
    u = model.curve_inverse(fn / model.full_thrust_n)
    if model.angle_boost:
        u *= zz if zz > 0.5 else 0.5
    if u < model.thrust_min:
        u = model.thrust_min
    elif u > model.thrust_max:
        u = model.thrust_max
    return q, u


def force_from_attitude_thrust(q_wxyz: Sequence[float], thrust_norm: float, model: ThrustModel) -> Vec3:
    """The force (N, NED) a vehicle at attitude ``q_wxyz`` applies for the sent ``thrust_norm``.

    Inverse of :func:`attitude_thrust_from_force` (up to its clamps): ``-|F| z_B`` with
    ``|F| = F_full curve(u)``, ``u`` the sent value (divided by the angle boost if enabled).
    """
    zx, zy, zz = body_z_ned(q_wxyz)
    u = thrust_norm
    if model.angle_boost:
        u /= zz if zz > 0.5 else 0.5
    fn = model.force_n(u)
    return (-fn * zx, -fn * zy, -fn * zz)
