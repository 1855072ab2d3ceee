"""ControlPipeline: one tick end to end, the ESO input rule, and a closed loop through the setpoint."""

import math

import pytest

from eso_offboard.config import load_config
from eso_offboard.core.pipeline import ControlPipeline
from eso_offboard.core.setpoint import force_from_attitude_thrust
from eso_offboard.core.trajectories import Hover
from eso_offboard.factory import build_pipeline


class SpyObserver:
    """Records the inputs the pipeline feeds an observer."""

    def __init__(self):
        self.initialized = False
        self.inputs = []
        self.sigma_m_s2 = (0.0, 0.0, 0.0)

    def initialize(self, pos, vel, sigma=(0.0, 0.0, 0.0)):
        self.initialized = True

    def reset(self):
        self.initialized = False

    def update(self, dt, pos, vel, acc):
        self.inputs.append(tuple(acc))


def _pipe(cfg, observer):
    p = build_pipeline(cfg)
    return ControlPipeline(observer, p.controller, p.limits, p.thrust_model, p.trajectory)


def test_observer_input_is_previous_saturated_force_over_mass_or_the_callers():
    cfg = load_config(None)
    spy = SpyObserver()
    pipe = _pipe(cfg, spy)
    out1 = pipe.step(0.004, 0.0, (5.0, 0.0, 0.0), (0.0, 5.0, -0.5))
    assert spy.inputs == []  # first tick initialises
    pipe.step(0.004, 0.004, (5.0, 0.02, -0.002), (0.0, 5.0, -0.5))
    m = cfg.vehicle.mass_kg
    assert spy.inputs[0] == pytest.approx(tuple(f / m for f in out1.force_sat_ned_n))
    pipe.step(0.004, 0.008, (5.0, 0.04, -0.004), (0.0, 5.0, -0.5), accel_applied_ned_m_s2=(1.0, 2.0, -3.0))
    assert spy.inputs[1] == (1.0, 2.0, -3.0)
    pipe.reset()
    assert not spy.initialized


def test_no_trajectory_holds_first_position_and_outputs_are_within_limits():
    cfg = load_config(None)
    p = build_pipeline(cfg)
    pipe = ControlPipeline(p.observer, p.controller, p.limits, p.thrust_model)
    out = pipe.step(0.004, 0.0, (1.0, 2.0, -3.0), (0.0, 0.0, 0.0))
    assert isinstance(pipe.trajectory, Hover) and out.ref.pos_ned_m == (1.0, 2.0, -3.0)
    assert out.thrust_norm == pytest.approx(cfg.vehicle.hover_thrust)
    for pos in ((50.0, 0.0, -3.0), (1.0, 2.0, 30.0), (1.0, 2.0, -300.0)):
        out = pipe.step(0.004, 0.0, pos, (0.0, 0.0, 0.0))
        assert abs(math.sqrt(sum(x * x for x in out.q_wxyz)) - 1.0) < 1e-9
        assert cfg.vehicle.thrust_min <= out.thrust_norm <= cfg.vehicle.thrust_max


def test_closed_loop_through_attitude_and_thrust_rejects_a_constant_disturbance():
    """250 Hz, force realised only through (q, thrust) -> force_from_attitude_thrust: a constant
    6 N side force and a wrong hover-thrust prior are estimated and cancelled (sign and frame check
    of the whole tick)."""
    cfg = load_config(None, {"trajectory.kind": "hover", "trajectory.origin_ned_m": [0.0, 0.0, -2.0]})
    pipe = build_pipeline(cfg)
    m, g = cfg.vehicle.mass_kg, cfg.vehicle.gravity_m_s2
    true_model = type(pipe.thrust_model)(hover_thrust=0.6, mass_kg=m)  # the vehicle needs 0.6, not 0.5
    dist = (6.0, 0.0, 0.0)
    pos, vel = [0.5, -0.5, -1.5], [0.0, 0.0, 0.0]
    dt = 0.004
    for k in range(int(12.0 / dt)):
        out = pipe.step(dt, k * dt, pos, vel)
        f = force_from_attitude_thrust(out.q_wxyz, out.thrust_norm, true_model)
        acc = [(f[i] + dist[i]) / m for i in range(3)]
        acc[2] += g
        for i in range(3):
            pos[i] += vel[i] * dt + 0.5 * acc[i] * dt * dt
            vel[i] += acc[i] * dt
    err = math.dist(pos, (0.0, 0.0, -2.0))
    assert err < 0.01
    # the ESO is fed the command, the vehicle applies 0.5/0.6 of it: sigma^ absorbs the scale error
    # too. x: sigma = 3 m/s^2 + (1/1.2 - 1) * (-M sigma)/M -> 3 * 1.2; z: weaker thrust = downward 0.2 g
    sigma = pipe.observer.sigma_m_s2
    assert sigma[0] == pytest.approx(6.0 / m * 1.2, rel=1e-2)
    assert sigma[2] == pytest.approx(0.2 * g, rel=1e-2)
