"""Vehicle profiles for the mock: plant, sensor and disturbance settings, loaded from YAML.

A profile is a YAML mapping; every key is optional and defaults to the ``realistic`` values
below. Bundled profiles live in ``profiles/`` beside this module: ``realistic`` (the 2 kg
quad), ``ideal``, and the vehicle classes ``micro``, ``quad250``, ``racer``, ``quad2kg``,
``hexa8kg``. Unknown keys, wrong types and out-of-range values raise :class:`ProfileError`
naming the file and the dotted key.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

PROFILE_DIR = Path(__file__).resolve().parent / "profiles"

Vec3 = tuple[float, float, float]


class ProfileError(ValueError):
    """A profile file or mapping is invalid; the message names the source and the key."""


@dataclass(frozen=True)
class SensorProfile:
    """Position/velocity estimate as the autopilot publishes it (LOCAL_POSITION_NED)."""

    rate_hz: float = 50.0
    pos_noise_m: float = 0.01  # standard deviation per axis
    vel_noise_m_s: float = 0.05
    latency_s: float = 0.0  # age of a sample when it is published
    latency_jitter_s: float = 0.0  # plus a seeded uniform [0, jitter] extra age (order kept)
    # The autopilot's own estimator output, which its position controller runs on (PX4
    # mc_pos_control on EKF2's vehicle_local_position, ArduCopter AC_PosControl on the AHRS/EKF3
    # output): its rate (0 = ``rate_hz``, one sample for both) and its age at the controller.
    # EKF2 publishes a delay-compensated estimate (its output predictor, ekf2 EKF/output_predictor.cpp)
    # within a few ms of the IMU sample it integrates; ``latency_s`` is the age at the companion,
    # which includes it (the MAVLink stream and the link come on top).
    estimator_rate_hz: float = 0.0
    estimator_delay_s: float = 0.004
    # When time_boot_ms is read. False: at the data's moment (PX4: LOCAL_POSITION_NED.hpp sends
    # the estimate's own timestamp). True: at the send (ArduPilot, GCS_Common.cpp
    # send_local_position(): AP_HAL::millis() and the estimate the EKF has then, ``latency_s``
    # old: not in the stamp); the frame then reaches the companion up to ``send_jitter_s`` later
    # (seeded, order kept: SITL's scheduling, which the stamps do not show either).
    stamp_at_send: bool = False
    send_jitter_s: float = 0.0
    # TIMESYNC's answer (tc1) reads the boot clock this much behind the clock the samples'
    # time_boot_ms are stamped on (0: one clock, as PX4 and ArduPilot on hardware), plus a seeded
    # uniform [0, jitter] per answer
    timesync_behind_s: float = 0.0
    timesync_behind_jitter_s: float = 0.0
    # ArduPilot SITL's serial ports (HAL_SITL Scheduler.cpp ``_run_io_procs``, which runs each
    # UARTDriver's ``_timer_tick``: the bytes written since go to the socket then): every frame
    # leaves at the next run of the io procs, ``io_period_s`` apart on the vehicle's clock, each
    # run off that grid by a seeded uniform +-``io_jitter_s`` (0: frames leave at once). A
    # TIMESYNC is read at the next tick of the main loop of period ``receive_loop_s``
    # (ArduCopter's 400 Hz GCS update_receive), its tc1 read then (less timesync_behind_s) and its
    # answer leaves at the next io run at least ``reply_delay_s`` after that (the processing of
    # the exchange on both sides, which simulated time does not have: the recorded round trips
    # are never shorter than 0.66 ms).
    io_period_s: float = 0.0
    io_jitter_s: float = 0.0
    receive_loop_s: float = 0.0
    reply_delay_s: float = 0.0
    # The estimator's own slow error on top of (or instead of) the white noise above: per axis
    # (NED) a first-order Gauss-Markov process of time constant ``*_error_time_constant_s``
    # through a first-order smoothing of ``*_error_smoothing_s``, scaled so that the sample's
    # standard deviation is ``pos_error_m`` / ``vel_error_m_s``. ArduPilot's EKF3 output
    # (AP_NavEKF3_core.cpp, its output predictor) drifts slowly against the truth and has next to
    # no sample-to-sample noise; 0 = none. Where it is given, the white noise is not drawn and
    # ``pos_noise_m`` / ``vel_noise_m_s`` only state the estimate's noise level (what the class
    # rule is given: eso_offboard/calibrate/rule.py).
    pos_error_m: Vec3 = (0.0, 0.0, 0.0)
    vel_error_m_s: Vec3 = (0.0, 0.0, 0.0)
    pos_error_time_constant_s: float = 1.0
    vel_error_time_constant_s: float = 1.0
    pos_error_smoothing_s: float = 0.0
    vel_error_smoothing_s: float = 0.0


@dataclass(frozen=True)
class DisturbanceProfile:
    """External force on the vehicle (all components add up).

    ``paper``: ``tau_d = scale * (6 sin t, 4 cos t, 8 sin t cos t)`` N (Section V), ``t`` the
    time since the latest arming. ``constant_n``: a fixed force (N, NED). ``wind_ned_m_s``: air
    velocity; the drag acts on the velocity relative to the air. ``gust_std_n`` /
    ``gust_time_constant_s``: a seeded Ornstein-Uhlenbeck force per axis.
    ``wind_gust_std_m_s`` / ``wind_gust_time_constant_s``: a seeded Ornstein-Uhlenbeck gust on
    the wind velocity per axis (acting through the drag). ``payload_step_frac``: the mass grows
    by this fraction at disturbance time ``payload_step_t_s``. ``thrust_scale``: the realised
    thrust is this times the motor curve's (a hover-thrust error); ``thrust_sag_frac``: it falls
    linearly by this fraction over ``thrust_sag_s`` after arming (battery sag).
    """

    paper: bool = False
    paper_scale: float = 1.0
    constant_n: Vec3 = (0.0, 0.0, 0.0)
    wind_ned_m_s: Vec3 = (0.0, 0.0, 0.0)
    gust_std_n: float = 0.0
    gust_time_constant_s: float = 1.0
    wind_gust_std_m_s: float = 0.0
    wind_gust_time_constant_s: float = 2.0
    payload_step_frac: float = 0.0
    payload_step_t_s: float = 0.0
    thrust_scale: float = 1.0
    thrust_sag_frac: float = 0.0
    thrust_sag_s: float = 60.0


@dataclass(frozen=True)
class Profile:
    """Everything about the simulated vehicle that is not an autopilot parameter."""

    name: str = "realistic"
    mass_kg: float = 2.0
    gravity_m_s2: float = 9.8
    thrust_to_weight: float = 2.0  # max total thrust / (m g)
    # Real motor curve: force/F_max = (1-k) u + k u^2 for motor command u in [0, 1]. The autopilot
    # linearises with its THR_MDL_FAC parameter; equal values give a thrust linear in force.
    motor_quadratic_factor: float = 0.0
    thrust_time_constant_s: float = 0.02
    drag_linear_n_s_m: Vec3 = (0.01, 0.01, 0.01)  # C in the paper's (6)
    drag_quadratic_n_s2_m2: Vec3 = (0.0, 0.0, 0.0)
    attitude_time_constant_s: float = 0.1  # first-order lag of the attitude loop; 0 = instant
    attitude_rate_limit_deg_s: float = 220.0  # 0 = unlimited
    # How fast the airframe's rate loop follows a body-rate command (first order; 0 = at once):
    # roll/pitch and yaw. They act where the autopilot commands body rates (the ArduPilot
    # personality's attitude controller, rate targets); the attitude lag above is the attitude
    # loop of the PX4 personality.
    rate_time_constant_s: float = 0.0
    yaw_rate_time_constant_s: float = 0.0
    tilt_limit_deg: float = 35.0  # applied to every attitude setpoint
    physics_rate_hz: float = 1000.0
    truth_rate_hz: float = 100.0  # rows per second of the truth CSV
    offboard_min_stream_s: float = 0.0  # > 0: stricter than PX4 (one recent setpoint), stream this long
    # The vehicle's boot clock (time_boot_ms, TIMESYNC) runs this much fast (ppm; negative: slow)
    # against the mock's clock: a real autopilot's crystal is within ~50 ppm, ArduPilot SITL's
    # simulated clock runs at its achieved speed-up.
    clock_drift_ppm: float = 0.0
    home_lat_deg: float = 47.397742
    home_lon_deg: float = 8.545594
    home_alt_m: float = 488.0
    sensor: SensorProfile = field(default_factory=SensorProfile)
    disturbance: DisturbanceProfile = field(default_factory=DisturbanceProfile)

    @property
    def estimator_rate_hz(self) -> float:
        """The rate of the autopilot's own estimate (the sensor's unless the profile sets one)."""
        return self.sensor.estimator_rate_hz or self.sensor.rate_hz

    @property
    def estimator_delay_s(self) -> float:
        """The age of that estimate at the autopilot's controller (never above the companion's)."""
        return min(self.sensor.estimator_delay_s, self.sensor.latency_s)

    @property
    def max_thrust_n(self) -> float:
        return self.thrust_to_weight * self.mass_kg * self.gravity_m_s2

    def with_disturbance(self, spec: Any, source: str = "disturbance") -> Profile:
        """A copy with the disturbance replaced (same forms as the YAML ``disturbance`` key)."""
        if isinstance(spec, DisturbanceProfile):
            return dataclasses.replace(self, disturbance=spec)
        return dataclasses.replace(self, disturbance=_disturbance(spec, source, "disturbance"))


# Ranges (inclusive lower, upper) for scalar fields; None = unbounded.
_RANGES: dict[str, tuple[float | None, float | None]] = {
    "mass_kg": (1e-3, None),
    "gravity_m_s2": (0.0, None),
    "thrust_to_weight": (1.0001, 100.0),
    "motor_quadratic_factor": (0.0, 1.0),
    "thrust_time_constant_s": (0.0, 5.0),
    "attitude_time_constant_s": (0.0, 5.0),
    "attitude_rate_limit_deg_s": (0.0, 10000.0),
    "rate_time_constant_s": (0.0, 5.0),
    "yaw_rate_time_constant_s": (0.0, 5.0),
    "tilt_limit_deg": (1.0, 89.0),
    "physics_rate_hz": (100.0, 10000.0),
    "truth_rate_hz": (1.0, 1000.0),
    "offboard_min_stream_s": (0.0, 60.0),
    "clock_drift_ppm": (-100000.0, 100000.0),
    "home_lat_deg": (-90.0, 90.0),
    "home_lon_deg": (-180.0, 180.0),
    "rate_hz": (0.1, 1000.0),
    "pos_noise_m": (0.0, None),
    "vel_noise_m_s": (0.0, None),
    "latency_s": (0.0, 10.0),
    "paper_scale": (None, None),
    "gust_std_n": (0.0, None),
    "gust_time_constant_s": (1e-3, None),
    "latency_jitter_s": (0.0, 1.0),
    "estimator_rate_hz": (0.0, 1000.0),
    "estimator_delay_s": (0.0, 1.0),
    "timesync_behind_s": (-1.0, 1.0),
    "timesync_behind_jitter_s": (0.0, 1.0),
    "send_jitter_s": (0.0, 1.0),
    "io_period_s": (0.0, 1.0),
    "io_jitter_s": (0.0, 1.0),
    "receive_loop_s": (0.0, 1.0),
    "reply_delay_s": (0.0, 1.0),
    "pos_error_time_constant_s": (1e-3, 1000.0),
    "vel_error_time_constant_s": (1e-3, 1000.0),
    "pos_error_smoothing_s": (0.0, 100.0),
    "vel_error_smoothing_s": (0.0, 100.0),
    "wind_gust_std_m_s": (0.0, None),
    "wind_gust_time_constant_s": (1e-3, None),
    "payload_step_frac": (-0.5, 5.0),
    "payload_step_t_s": (0.0, None),
    "thrust_scale": (0.1, 10.0),
    "thrust_sag_frac": (0.0, 0.9),
    "thrust_sag_s": (1e-3, None),
}


def _check_fields(cls: type, data: Any, source: str, prefix: str) -> dict[str, Any]:
    if not isinstance(data, dict):
        raise ProfileError(
            f"{source}: {prefix or 'top level'}: expected a mapping, got {type(data).__name__}"
        )
    names = {f.name: f for f in dataclasses.fields(cls)}
    out: dict[str, Any] = {}
    for key, value in data.items():
        dotted = f"{prefix}{key}"
        if key not in names:
            raise ProfileError(f"{source}: {dotted}: unknown key (known: {', '.join(sorted(names))})")
        default = names[key].default
        if key in ("sensor", "disturbance"):
            continue
        if isinstance(default, str):
            if not isinstance(value, str):
                raise ProfileError(f"{source}: {dotted}: expected a string")
            out[key] = value
        elif isinstance(default, bool):
            if not isinstance(value, bool):
                raise ProfileError(f"{source}: {dotted}: expected true or false")
            out[key] = value
        elif isinstance(default, tuple):
            if (
                not isinstance(value, list | tuple)
                or len(value) != 3
                or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
            ):
                raise ProfileError(f"{source}: {dotted}: expected a list of 3 numbers")
            vec = tuple(float(v) for v in value)
            if not all(math.isfinite(v) for v in vec):
                raise ProfileError(f"{source}: {dotted}: values must be finite")
            if key.startswith("drag") and min(vec) < 0.0:
                raise ProfileError(f"{source}: {dotted}: drag coefficients must be >= 0")
            if key.endswith("_error_m") or key.endswith("_error_m_s"):
                if min(vec) < 0.0:
                    raise ProfileError(f"{source}: {dotted}: standard deviations must be >= 0")
            out[key] = vec
        else:
            if not isinstance(value, int | float) or isinstance(value, bool):
                raise ProfileError(f"{source}: {dotted}: expected a number, got {value!r}")
            v = float(value)
            lo, hi = _RANGES.get(key, (None, None))
            if not math.isfinite(v) or (lo is not None and v < lo) or (hi is not None and v > hi):
                raise ProfileError(f"{source}: {dotted}: {value!r} out of range [{lo}, {hi}]")
            out[key] = v
    return out


def _disturbance(spec: Any, source: str, dotted: str) -> DisturbanceProfile:
    if spec is None or spec == "none":
        return DisturbanceProfile()
    if spec == "paper":
        return DisturbanceProfile(paper=True)
    if isinstance(spec, str):
        raise ProfileError(f"{source}: {dotted}: unknown disturbance {spec!r} (use paper, none or a mapping)")
    return DisturbanceProfile(**_check_fields(DisturbanceProfile, spec, source, dotted + "."))


def profile_from_mapping(data: Any, source: str = "<profile>") -> Profile:
    """Validate a parsed YAML mapping and build a :class:`Profile` (defaults = realistic)."""
    if data is None:
        data = {}
    top = _check_fields(Profile, data, source, "")
    sensor = SensorProfile(**_check_fields(SensorProfile, data.get("sensor", {}) or {}, source, "sensor."))
    dist = _disturbance(data.get("disturbance"), source, "disturbance")
    return Profile(**top, sensor=sensor, disturbance=dist)


def load_profile(spec: str | Path | Profile | None) -> Profile:
    """A profile by bundled name (``realistic``, ``ideal``), by YAML path, or as given."""
    if isinstance(spec, Profile):
        return spec
    if spec is None:
        spec = "realistic"
    path = Path(spec)
    if not path.suffix and (PROFILE_DIR / f"{spec}.yaml").is_file():
        path = PROFILE_DIR / f"{spec}.yaml"
    if not path.is_file():
        bundled = ", ".join(sorted(p.stem for p in PROFILE_DIR.glob("*.yaml")))
        raise ProfileError(f"profile {str(spec)!r}: no such file and not a bundled profile ({bundled})")
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        raise ProfileError(f"{path}: not valid YAML: {exc}") from exc
    profile = profile_from_mapping(data, str(path))
    if "name" not in (data or {}):
        profile = dataclasses.replace(profile, name=path.stem)
    return profile
