"""Physics sanity of the mock's plant (offline, stepped by hand) and its truth record (a flight in
simulated time: the mock and the client step together on one event loop)."""

from __future__ import annotations

import csv
import dataclasses
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from eso_offboard_sitl import MockVehicle, ProfileError, load_profile
from eso_offboard_sitl import rotation as rot
from eso_offboard_sitl.plant import Plant
from eso_offboard_sitl.profile import profile_from_mapping

G = 9.8

pytestmark = pytest.mark.flight  # starts a mock vehicle and flies it (pytest -m flight)


def _airborne(profile_name: str = "realistic", **overrides: object) -> Plant:
    prof = dataclasses.replace(load_profile(profile_name).with_disturbance("none"), **overrides)
    plant = Plant(prof)
    s = plant.state
    s.pos_ned_m, s.on_ground = (0.0, 0.0, -50.0), False
    s.thrust_n = 0.0
    return plant


def _run(plant: Plant, seconds: float, q: rot.Quat, motor: float, dist_t0: float | None = None) -> None:
    dt = 1.0 / plant.p.physics_rate_hz
    for k in range(int(round(seconds / dt))):
        plant.step(dt, q, None, motor, None if dist_t0 is None else dist_t0 + k * dt)


def test_hover_thrust_holds_altitude() -> None:
    plant = _airborne()
    plant.state.thrust_n = plant.p.mass_kg * G
    _run(plant, 10.0, rot.IDENTITY, 0.5)  # hover 0.5 = 1 / thrust_to_weight with the linear curve
    assert abs(plant.state.pos_ned_m[2] + 50.0) < 1e-6
    assert max(abs(v) for v in plant.state.vel_ned_m_s) < 1e-9


def test_thrust_zero_falls_at_g_until_the_ground() -> None:
    plant = _airborne(drag_linear_n_s_m=(0.0, 0.0, 0.0))
    _run(plant, 1.0, rot.IDENTITY, 0.0)
    s = plant.state
    assert s.vel_ned_m_s[2] == pytest.approx(G * 1.0, rel=1e-3)
    assert s.pos_ned_m[2] == pytest.approx(-50.0 + 0.5 * G, abs=0.02)
    _run(plant, 5.0, rot.IDENTITY, 0.0)  # 50 m take ~3.2 s: lands and stays
    assert plant.state.on_ground
    assert plant.state.pos_ned_m[2] == 0.0 and plant.state.vel_ned_m_s == (0.0, 0.0, 0.0)


@pytest.mark.parametrize(
    ("roll_deg", "pitch_deg", "yaw_deg"), [(0.0, -20.0, 0.0), (15.0, 0.0, 0.0), (0.0, -25.0, 90.0)]
)
def test_held_tilt_gives_g_tan_tilt(roll_deg: float, pitch_deg: float, yaw_deg: float) -> None:
    """Thrust along body -z, vertical component = weight: horizontal acceleration g tan(tilt), in
    the direction the nose-down pitch / right roll points (NED)."""
    plant = _airborne(drag_linear_n_s_m=(0.0, 0.0, 0.0), attitude_time_constant_s=0.0)
    q = rot.from_euler(math.radians(roll_deg), math.radians(pitch_deg), math.radians(yaw_deg))
    tilt = rot.tilt_of(q)
    motor = 0.5 / math.cos(tilt)
    plant.state.thrust_n = plant.motor_force_n(motor)
    _run(plant, 1.0, q, motor)
    ax, ay, az = plant.state.acc_ned_m_s2
    assert math.hypot(ax, ay) == pytest.approx(G * math.tan(tilt), rel=1e-3)
    assert abs(az) < 1e-6
    # direction: nose-down pitch accelerates forward, right roll to the right, rotated by yaw
    fwd = -math.sin(math.radians(pitch_deg))
    right = math.sin(math.radians(roll_deg)) * math.cos(math.radians(pitch_deg))
    yaw = math.radians(yaw_deg)
    exp_dir = (fwd * math.cos(yaw) - right * math.sin(yaw), fwd * math.sin(yaw) + right * math.cos(yaw))
    n = math.hypot(*exp_dir)
    assert ax / math.hypot(ax, ay) == pytest.approx(exp_dir[0] / n, abs=1e-3)
    assert ay / math.hypot(ax, ay) == pytest.approx(exp_dir[1] / n, abs=1e-3)


def test_attitude_lag_time_constant_and_tilt_limit() -> None:
    plant = _airborne(attitude_rate_limit_deg_s=0.0)
    q_sp = rot.from_euler(math.radians(10.0), 0.0, 0.0)
    _run(plant, 0.1, q_sp, 0.5)  # one time constant: 1 - 1/e of the step
    assert math.degrees(rot.to_euler(plant.state.q_wxyz)[0]) == pytest.approx(
        10.0 * (1 - math.exp(-1)), abs=0.1
    )
    _run(plant, 2.0, rot.from_euler(math.radians(60.0), 0.0, 0.0), 0.5)
    assert math.degrees(rot.tilt_of(plant.state.q_wxyz)) == pytest.approx(35.0, abs=0.05)


def test_rate_limit_bounds_the_attitude_slew() -> None:
    plant = _airborne()  # 220 deg/s
    _run(plant, 0.05, rot.from_euler(math.radians(30.0), 0.0, 0.0), 0.5)
    assert math.degrees(rot.to_euler(plant.state.q_wxyz)[0]) == pytest.approx(220.0 * 0.05, abs=0.3)


def test_motor_curve_and_hover_with_thr_mdl_fac_mismatch() -> None:
    plant = _airborne(motor_quadratic_factor=0.3)
    assert plant.motor_force_n(1.0) == pytest.approx(2 * 2.0 * G)
    assert plant.motor_force_n(0.5) == pytest.approx(2 * 2.0 * G * (0.7 * 0.5 + 0.3 * 0.25))
    mv = MockVehicle("px4", profile=plant.p, targets=[])
    assert mv.ap.param("THR_MDL_FAC") == 0.3  # linearised: hover still 0.5
    assert mv.ap.param("MPC_THR_HOVER") == pytest.approx(0.5)
    mv.set_param("THR_MDL_FAC", 0.0)  # autopilot no longer linearises: hover thrust moves
    u = (-(0.7) + math.sqrt(0.49 + 4 * 0.3 * 0.5)) / 0.6
    assert mv.ap.param("MPC_THR_HOVER") == pytest.approx(u)


def test_paper_disturbance_formula() -> None:
    plant = Plant(load_profile("ideal"))
    for t in (0.0, 0.7, 2.0, 11.3):
        f = plant.disturbance.force_ned_n(t, 0.001)
        assert f == pytest.approx((6 * math.sin(t), 4 * math.cos(t), 8 * math.sin(t) * math.cos(t)))
    assert plant.disturbance.force_ned_n(None, 0.001) == (0.0, 0.0, 0.0)


def test_profile_validation_names_the_key(tmp_path) -> None:
    with pytest.raises(ProfileError, match=r"sensor\.rate_hz"):
        profile_from_mapping({"sensor": {"rate_hz": -1}}, "x.yaml")
    with pytest.raises(ProfileError, match="unknown key"):
        profile_from_mapping({"mass": 2}, "x.yaml")
    with pytest.raises(ProfileError, match=r"disturbance\.constant_n"):
        profile_from_mapping({"disturbance": {"constant_n": [1, 2]}}, "x.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("tilt_limit_deg: 95\n")
    with pytest.raises(ProfileError, match=r"bad\.yaml: tilt_limit_deg"):
        load_profile(bad)
    assert load_profile("realistic").disturbance.paper
    assert load_profile("ideal").attitude_time_constant_s == 0.0


def test_truth_csv_disturbance_matches_profile(tmp_path, sim_loop) -> None:
    """Arm on the ground (no take-off) and check tau_d and sigma rows against (6)-(7)."""
    from eso_offboard_sitl.client import MiniClient

    with MiniClient(loop=sim_loop) as cli:
        mv = MockVehicle("px4", targets=[cli.address], record_dir=tmp_path, seed=3).start(sim_loop)
        try:
            cli.wait_for("HEARTBEAT")
            cli.wait_for("LOCAL_POSITION_NED")  # PX4 arms once it has a position estimate
            assert cli.command(400, 1.0).result == 0
            cli.pump(1.5)
        finally:
            mv.stop()
    assert mv.error is None
    rows = list(csv.DictReader(open(tmp_path / "truth.csv", encoding="utf-8")))
    armed = [r for r in rows if r["armed"] == "1"]
    assert len(armed) > 50
    prof = mv.profile
    for r in armed:
        t = float(r["dist_t_s"])
        exp = (6 * math.sin(t), 4 * math.cos(t), 8 * math.sin(t) * math.cos(t))
        got = (float(r["tau_d_x_n"]), float(r["tau_d_y_n"]), float(r["tau_d_z_n"]))
        assert got == pytest.approx(exp, abs=1e-4)
        vel = (float(r["vx_m_s"]), float(r["vy_m_s"]), float(r["vz_m_s"]))
        sig = (float(r["sigma_x_m_s2"]), float(r["sigma_y_m_s2"]), float(r["sigma_z_m_s2"]))
        for i in range(3):
            assert sig[i] == pytest.approx(
                (got[i] - prof.drag_linear_n_s_m[i] * vel[i]) / prof.mass_kg, abs=1e-4
            )
    # armed for the 1.5 s pumped, less the last 100 Hz row's period (in simulated time no thread
    # scheduling comes on top: the wall clock needed 0.3 s of slack)
    assert float(armed[-1]["dist_t_s"]) == pytest.approx(1.5, abs=0.03)
    # the tlog holds both directions and pymavlink's reader takes it
    from pymavlink import mavutil

    log = mavutil.mavlink_connection(str(tmp_path / "mock.tlog"), dialect="ardupilotmega")
    types: dict[str, int] = {}
    while (m := log.recv_match()) is not None:
        types[m.get_type()] = types.get(m.get_type(), 0) + 1
    assert types.get("COMMAND_LONG") == 1 and types.get("COMMAND_ACK") == 1
    assert types.get("LOCAL_POSITION_NED", 0) > 60


@given(
    st.tuples(*[st.floats(-1.0, 1.0)] * 4).filter(lambda q: sum(v * v for v in q) > 1e-3),
    st.tuples(*[st.floats(-1.0, 1.0)] * 4).filter(lambda q: sum(v * v for v in q) > 1e-3),
    st.tuples(*[st.floats(-20.0, 20.0)] * 3),
)
def test_the_fused_rotation_steps_are_their_compositions_exactly(a, b, w) -> None:
    """The plant's two per-step helpers give the very floats of the functions they fuse."""
    qa, qb = rot.normalize(a), rot.normalize(b)
    assert rot.rotvec_between(qa, qb) == rot.to_rotvec(rot.mul(rot.conj(qa), qb))
    r = (w[0] * 0.001, w[1] * 0.001, w[2] * 0.001)
    assert rot.integrate(qa, w, 0.001) == rot.normalize(rot.mul(qa, rot.from_rotvec(r)))
