"""The mock autopilots' own position controllers: the tuning rule, the parameter table, AC_PosControl,
the estimator path."""

from __future__ import annotations

import dataclasses
import math

import pytest

from eso_offboard_sitl import MockVehicle
from eso_offboard_sitl.ac_poscontrol import ACPosControl, inv_sqrt_controller, sqrt_controller
from eso_offboard_sitl.autopilot import Estimate
from eso_offboard_sitl.cascade import CascadeSetpoint
from eso_offboard_sitl.profile import load_profile, profile_from_mapping
from eso_offboard_sitl.tuning import ARDUPILOT_RANGES, PX4_RANGES, effective_lags, tuned_params

CLASSES = ("micro", "quad250", "quad2kg", "hexa8kg")

pytestmark = pytest.mark.flight  # starts a mock vehicle and flies it (pytest -m flight)


@pytest.mark.parametrize("name", CLASSES)
@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_tuned_params_stay_in_the_documented_ranges(name: str, autopilot: str) -> None:
    ranges = PX4_RANGES if autopilot == "px4" else ARDUPILOT_RANGES
    p = tuned_params(autopilot, load_profile(name))
    assert p, "no parameters"
    for k, v in p.items():
        lo, hi = ranges[k]
        assert lo <= v <= hi, (k, v)


def test_tuned_params_follow_the_lags() -> None:
    fast = dataclasses.replace(load_profile("quad2kg"), attitude_time_constant_s=0.02)
    slow = dataclasses.replace(load_profile("quad2kg"), attitude_time_constant_s=0.6)
    assert effective_lags(slow)[0] > effective_lags(fast)[0]
    pf, ps = tuned_params("px4", fast), tuned_params("px4", slow)
    assert ps["MPC_XY_VEL_P_ACC"] < pf["MPC_XY_VEL_P_ACC"] == PX4_RANGES["MPC_XY_VEL_P_ACC"][1]
    assert ps["MPC_XY_P"] < pf["MPC_XY_P"]
    with pytest.raises(ValueError):
        tuned_params("inav", fast)


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_the_controller_reads_its_gains_from_the_parameter_table(autopilot: str) -> None:
    prof = load_profile("quad2kg")
    tuned = tuned_params(autopilot, prof)
    mv = MockVehicle(autopilot=autopilot, profile=prof, params=tuned)
    for k, v in tuned.items():
        assert mv.param(k) == pytest.approx(v)
        assert mv.ap.cascade.params[k] == pytest.approx(v)
    name = "MPC_XY_P" if autopilot == "px4" else "PSC_POSXY_P"
    mv.set_param(name, 0.7)  # as a PARAM_SET does
    assert mv.ap.cascade.params[name] == pytest.approx(0.7)


def test_sqrt_controller_is_linear_then_square_root_and_inverts() -> None:
    assert sqrt_controller(0.1, 2.0, 5.0, 0.0) == pytest.approx(0.2)
    big = sqrt_controller(10.0, 2.0, 5.0, 0.0)
    assert big == pytest.approx(math.sqrt(2 * 5.0 * (10.0 - 0.5 * 5.0 / 4.0)))
    assert sqrt_controller(-10.0, 2.0, 5.0, 0.0) == pytest.approx(-big)
    assert sqrt_controller(0.01, 2.0, 5.0, 0.1) == pytest.approx(0.02)  # at most the error per step
    for out in (0.5, 3.0):
        assert sqrt_controller(inv_sqrt_controller(out, 2.0, 5.0), 2.0, 5.0, 0.0) == pytest.approx(out)


def test_ac_poscontrol_shapes_a_step_with_limited_acceleration_and_jerk() -> None:
    c = ACPosControl(
        {
            "MOT_THST_HOVER": 0.5,
            "ANGLE_MAX": 3000,
            "WPNAV_SPEED": 500,
            "WPNAV_SPEED_UP": 250,
            "WPNAV_SPEED_DN": 150,
        }
    )
    dt = 0.02
    sp = CascadeSetpoint(pos_ned_m=(10.0, 0.0, -2.0))
    prev = 0.0
    for _ in range(100):  # the vehicle held still: only the shaped target moves
        c.update(dt, (0.0, 0.0, -2.0), (0.0, 0.0, 0.0), sp, (0.0, 0.0, 0.0))
        a = c.acc_des[0]
        assert abs(a) <= 2.5 + 1e-9  # WPNAV_ACCEL 250 cm/s/s
        assert abs(a - prev) <= 5.0 * dt + 1e-9  # PSC_JERK_XY 5 m/s/s/s
        prev = a
    assert 0.0 < c.pos_des[0] < 10.0


def test_ac_poscontrol_leans_towards_the_target_and_holds_hover_thrust() -> None:
    c = ACPosControl(
        {
            "MOT_THST_HOVER": 0.4,
            "ANGLE_MAX": 3000,
            "WPNAV_SPEED": 500,
            "WPNAV_SPEED_UP": 250,
            "WPNAV_SPEED_DN": 150,
        }
    )
    q, thr = c.update(
        0.02, (0.0, 0.0, -2.0), (0.0, 0.0, 0.0), CascadeSetpoint(pos_ned_m=(0.0, 0.0, -2.0)), (0.0, 0.0, 0.0)
    )
    assert thr == pytest.approx(0.4, abs=1e-6)
    for _ in range(50):
        q, thr = c.update(
            0.02,
            (0.0, 0.0, -2.0),
            (0.0, 0.0, 0.0),
            CascadeSetpoint(pos_ned_m=(5.0, 0.0, -2.0)),
            (0.0, 0.0, 0.0),
        )
    w, x, y, z = q
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    assert pitch < -0.05  # nose down: accelerate north
    assert abs(pitch) <= math.radians(30.0) + 1e-6


def test_the_autopilot_runs_on_its_estimator_and_the_companion_gets_it_later(sim_loop) -> None:  # type: ignore[no-untyped-def]
    prof = profile_from_mapping(
        {
            "sensor": {
                "rate_hz": 50.0,
                "latency_s": 0.025,
                "estimator_rate_hz": 100.0,
                "estimator_delay_s": 0.003,
            },
            "disturbance": "none",
        }
    )
    assert prof.estimator_rate_hz == 100.0 and prof.estimator_delay_s == pytest.approx(0.003)
    mv = MockVehicle(profile=prof, targets=[("127.0.0.1", 9)])
    seen: list[tuple[float, float]] = []
    orig = mv.ap.on_estimate

    def spy(est: Estimate, dt_s: float, now_s: float) -> None:
        seen.append((est.t_s, now_s))
        orig(est, dt_s, now_s)

    mv.ap.on_estimate = spy  # type: ignore[method-assign]
    published: list[int] = []
    mv.start(sim_loop)
    try:
        sim_loop.run_until_complete(_sleep(1.0))
        while mv.last_published is None:
            sim_loop.run_until_complete(_sleep(0.01))
        published.append(mv.last_published[0])
    finally:
        mv.stop()
    assert 95 <= len(seen) <= 101  # 100 Hz
    ages = [now - t for t, now in seen]
    assert max(ages) < 0.005
    assert mv.profile.sensor.latency_s - 0.003 > max(ages)


async def _sleep(s: float) -> None:
    import asyncio

    await asyncio.sleep(s)


def test_default_estimator_is_the_sensor_sample_a_few_ms_old() -> None:
    prof = load_profile("quad2kg")
    assert prof.estimator_rate_hz == prof.sensor.rate_hz
    assert 0.0 < prof.estimator_delay_s < prof.sensor.latency_s
    zero = dataclasses.replace(prof, sensor=dataclasses.replace(prof.sensor, latency_s=0.0))
    assert zero.estimator_delay_s == 0.0  # never later at the autopilot than at the companion


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_tuned_cascade_flies_the_gusty_hover_better_than_the_defaults(autopilot: str) -> None:
    from eso_offboard.clock import run_simulated
    from eso_offboard.config import load_config
    from eso_offboard.runner.mockflight import fly_mock
    from eso_offboard_sitl.profile import DisturbanceProfile

    prof = dataclasses.replace(
        load_profile("quad2kg"),
        disturbance=DisturbanceProfile(wind_ned_m_s=(2.0, -1.0, 0.0), wind_gust_std_m_s=1.5),
    )
    cfg = load_config(
        "quad2kg",
        {
            "supervisor.engage": "auto",
            "supervisor.auto_arm": True,
            "supervisor.duration_s": 10.0,
            "trajectory.kind": "hover",
        },
    )

    def rms(params: dict[str, float] | None) -> float:
        r = run_simulated(
            fly_mock(
                cfg,
                autopilot=autopilot,
                profile=prof,
                disturbance=None,
                params=params,
                seed=1,
                setpoint="position",
                align_paper_phase=False,
            )
        )
        assert r.exit_code == 0, r.messages[-3:]
        return r.rms_pos_err_m

    stock, tuned = rms(None), rms(tuned_params(autopilot, load_profile("quad2kg")))
    assert tuned < 0.5 * stock, (stock, tuned)
    assert tuned < 0.06


def test_ardupilot_guided_flies_ac_poscontrol_with_arducopter_defaults() -> None:
    mv = MockVehicle(autopilot="ardupilot", profile="quad2kg")
    assert isinstance(mv.ap.cascade, ACPosControl)
    for name, value in (
        ("PSC_POSXY_P", 1.0),
        ("PSC_VELXY_P", 2.0),
        ("PSC_VELXY_I", 1.0),
        ("PSC_VELXY_D", 0.5),
        ("PSC_POSZ_P", 1.0),
        ("PSC_VELZ_P", 5.0),
        ("PSC_ACCZ_P", 0.5),
        ("PSC_ACCZ_I", 1.0),
    ):
        assert mv.param(name) == value
    assert not isinstance(MockVehicle(autopilot="px4").ap.cascade, ACPosControl)


@pytest.mark.parametrize("autopilot, period_s", [("px4", 1.5e-3), ("ardupilot", 2.5e-3)])
def test_local_position_goes_out_on_a_pass_of_the_mavlink_loop(
    sim_loop, autopilot: str, period_s: float
) -> None:  # type: ignore[no-untyped-def]
    mv = MockVehicle(autopilot=autopilot, profile="quad2kg", targets=[("127.0.0.1", 9)])
    assert mv.ap.stream_pass_s == pytest.approx(period_s)
    pubs: list[float] = []
    mv.start(sim_loop)
    try:
        for _ in range(20):
            sim_loop.run_until_complete(_sleep(0.013))
            pubs.extend(p for p, *_ in mv._pending)
    finally:
        mv.stop()
    assert pubs
    for p in pubs:
        k = p / period_s
        assert abs(k - round(k)) < 1e-6, p
