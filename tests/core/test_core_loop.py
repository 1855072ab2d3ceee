"""The control loop on synthetic samples: dating, input averaging, prediction, duplicates,
restarts, the ESO input rules, validity, and a closed loop through attitude and thrust."""

import math

import pytest

from eso_offboard.config import load_config
from eso_offboard.core.loop import ControlLoop, InputAccumulator, LoopConfig
from eso_offboard.core.setpoint import force_from_attitude_thrust
from eso_offboard.core.trajectories import Hover
from eso_offboard.factory import build_loop
from eso_offboard.samples import PositionSample

HOVER = (0.0, 0.0, -2.0)


class SpyObserver:
    """Records what the loop feeds an observer (dt, input)."""

    def __init__(self):
        self.initialized = False
        self.inits = 0
        self.updates = []
        self.sigma_m_s2 = (0.0, 0.0, 0.0)
        self.fail_next = False

    def initialize(self, pos, vel, sigma=(0.0, 0.0, 0.0)):
        self.initialized = True
        self.inits += 1

    def reset(self):
        self.initialized = False

    def update(self, dt, pos, vel, acc):
        if self.fail_next:
            self.fail_next = False
            raise ValueError("non-finite")
        self.updates.append((dt, tuple(acc)))


def spy_loop(**loop_kw) -> tuple[ControlLoop, SpyObserver]:
    cfg = load_config(None)
    base = build_loop(cfg)
    spy = SpyObserver()
    loop = ControlLoop(spy, base.controller, base.limits, base.thrust_model, LoopConfig(**loop_kw))
    loop.hold(HOVER, 0.0)
    return loop, spy


def sample(ms: int, pos=HOVER, vel=(0.0, 0.0, 0.0)) -> PositionSample:
    return PositionSample(ms, pos, vel)


def test_accumulator_mean_is_the_time_weighted_input():
    acc = InputAccumulator()
    acc.set(0.0, (1.0, 0.0, 0.0))
    acc.set(0.01, (3.0, 0.0, -2.0))
    assert acc.take_mean(0.02) == pytest.approx((2.0, 0.0, -1.0))
    assert acc.take_mean(0.02) == (3.0, 0.0, -2.0)  # no time passed: the current value
    acc.set(0.01, (9.0, 9.0, 9.0))  # a time going back does not integrate backwards
    assert acc.take_mean(0.03) == pytest.approx((9.0, 9.0, 9.0))


def test_external_input_is_averaged_over_the_vehicle_interval():
    loop, spy = spy_loop(eso_input="external")
    loop.on_sample(sample(1000), 1.0, restart=True)
    loop.set_input(1.0, (0.0, 0.0, -10.0))
    loop.set_input(1.005, (0.0, 0.0, -8.0))
    loop.on_sample(sample(1020), 1.02)
    ((dt, u),) = spy.updates
    assert dt == pytest.approx(0.02) and u == pytest.approx((0.0, 0.0, -8.5))


def test_command_input_is_the_saturated_force_over_mass():
    loop, spy = spy_loop(eso_input="command", predict=False)
    sp = loop.on_sample(sample(0, (0.3, -0.2, -1.8)), 0.0, restart=True)
    loop.on_sample(sample(20, (0.3, -0.2, -1.8)), 0.02)
    m = loop.controller.mass_kg
    assert spy.updates[0][1] == pytest.approx(tuple(f / m for f in sp.force_sat_ned_n))


def test_applied_input_uses_the_measured_attitude_until_it_is_stale():
    loop, spy = spy_loop(eso_input="applied", predict=False, attitude_max_age_s=0.1)
    q_tilt = (math.cos(0.1), math.sin(0.1), 0.0, 0.0)  # 0.2 rad roll
    sp = loop.on_sample(sample(0), 0.0, restart=True)
    loop.on_attitude(q_tilt, 0.0)
    loop.on_sample(sample(20), 0.02)
    m = loop.controller.mass_kg
    f = force_from_attitude_thrust(q_tilt, sp.thrust, loop.thrust_model)
    assert spy.updates[0][1] == pytest.approx(tuple(x / m for x in f))
    sp = loop.on_sample(sample(1000), 1.0)  # the attitude is 1 s old now: the command
    loop.on_sample(sample(1020), 1.02)
    assert spy.updates[-1][1] == pytest.approx(tuple(x / m for x in sp.force_sat_ned_n))


def test_duplicates_and_older_samples_are_dropped_by_the_loop_itself():
    loop, spy = spy_loop()
    loop.on_sample(sample(100), 0.1, restart=True)
    loop.on_sample(sample(120), 0.12)
    for ms in (120, 110):
        sp = loop.on_sample(sample(ms), 0.13)
        assert not sp.valid and sp.reason in ("duplicate", "out_of_order") and math.isnan(sp.thrust)
    assert loop.ignored == {"duplicate": 1, "out_of_order": 1}
    assert [dt for dt, _ in spy.updates] == pytest.approx([0.02])  # no dt <= 0 ever reaches the ESO


def test_restart_reinitialises_and_an_observer_error_restarts_from_the_sample():
    loop, spy = spy_loop()
    loop.on_sample(sample(100), 0.1, restart=True)
    loop.on_sample(sample(50), 0.2, restart=True)  # e.g. a reboot: time went back, restart
    assert spy.inits == 2 and not spy.updates
    spy.fail_next = True
    loop.on_sample(sample(70), 0.22)
    assert loop.observer_errors == 1 and spy.inits == 3


def test_dating_takes_the_least_delayed_offset_and_follows_it_slowly():
    loop, _ = spy_loop()
    loop.on_sample(sample(1000), 5.010, restart=True)  # 10 ms in transit
    assert loop.sample_t_s == pytest.approx(5.010)
    loop.on_sample(sample(1020), 5.025)  # 5 ms: a smaller offset is believed at once
    assert loop.sample_t_s == pytest.approx(5.025)
    loop.on_sample(sample(1040), 5.095)  # 55 ms late: dated back by its extra delay
    assert loop.sample_t_s == pytest.approx(5.045 + 1e-5)


def test_timer_ticks_predict_with_the_model_and_stale_samples_are_invalid():
    loop, _ = spy_loop(stale_s=0.2)
    loop.on_sample(sample(0, HOVER, (1.0, 0.0, 0.0)), 0.0, restart=True)
    u = loop.input.value  # the command's acceleration (braking), sigma^ = 0, plus gravity
    sp = loop.on_timer(0.01)
    assert sp.valid and u[0] < -1.0
    assert sp.pos_ned_m[0] == pytest.approx(0.01 + 0.5 * u[0] * 1e-4)
    assert sp.vel_ned_m_s == pytest.approx((1.0 + u[0] * 0.01, u[1] * 0.01, (u[2] + 9.8) * 0.01))
    assert not loop.on_timer(0.25).valid and loop.on_timer(0.25).reason == "stale"
    loop.config = LoopConfig(predict=False)
    assert loop.on_timer(0.01).pos_ned_m == HOVER


def test_no_sample_or_no_reference_is_invalid_and_outputs_stay_within_limits():
    loop, _ = spy_loop()
    assert loop.on_timer(0.0).reason == "no sample"
    loop.trajectory = None
    assert loop.on_sample(sample(0), 0.0, restart=True).reason == "no reference"
    loop.trajectory = Hover(origin_ned_m=HOVER)
    for k, pos in enumerate(((50.0, 0.0, -3.0), (1.0, 2.0, 30.0), (1.0, 2.0, -300.0))):
        out = loop.on_sample(sample(20 * (k + 1), pos), 0.02 * (k + 1))
        assert out.valid and abs(math.sqrt(sum(x * x for x in out.q_wxyz)) - 1.0) < 1e-9
        assert loop.thrust_model.thrust_min <= out.thrust <= loop.thrust_model.thrust_max


def test_estimation_waits_for_start_estimation_when_asked():
    cfg = load_config(None)
    loop = build_loop(cfg, estimating=False)
    loop.hold(HOVER, 0.0)
    loop.on_sample(sample(0), 0.0, restart=True)
    loop.on_sample(sample(20), 0.02)
    assert not loop.observer.initialized and loop.sigma_m_s2 == (0.0, 0.0, 0.0)
    loop.start_estimation()
    loop.on_sample(sample(40), 0.04)
    assert loop.observer.initialized


def test_closed_loop_through_attitude_and_thrust_rejects_a_constant_disturbance():
    """50 Hz samples, 250 Hz timer as the runner drives it, force realised only through
    (q, thrust): a constant 6 N side force and a wrong hover-thrust prior are estimated and
    cancelled (sign and frame check of the whole loop)."""
    cfg = load_config("default", {"trajectory.kind": "hover"})
    loop = build_loop(cfg)
    loop.hold(HOVER, 0.0)
    m, g = cfg.vehicle.mass_kg, cfg.vehicle.gravity_m_s2
    true_model = type(loop.thrust_model)(hover_thrust=0.6, mass_kg=m)  # the vehicle needs 0.6, not 0.5
    dist = (6.0, 0.0, 0.0)
    pos, vel = [0.5, -0.5, -1.5], [0.0, 0.0, 0.0]
    dt = 0.004
    sp = None
    for k in range(int(15.0 / dt)):
        t = k * dt
        if k % 5 == 0:
            sp = loop.on_sample(PositionSample(k * 4, tuple(pos), tuple(vel)), t, restart=k == 0)
        else:
            sp = loop.on_timer(t)
        assert sp.valid
        loop.on_attitude(sp.q_wxyz, t)  # an attitude loop without lag
        f = force_from_attitude_thrust(sp.q_wxyz, sp.thrust, true_model)
        acc = [(f[i] + dist[i]) / m for i in range(3)]
        acc[2] += g
        for i in range(3):
            pos[i] += vel[i] * dt + 0.5 * acc[i] * dt * dt
            vel[i] += acc[i] * dt
    assert math.dist(pos, HOVER) < 0.01
    # the vehicle applies 0.5/0.6 of the modelled thrust: the loop learns that scale
    # (loop.hover_thrust_tau_s), so sigma^ is the side force alone
    assert loop.thrust_scale == pytest.approx(0.5 / 0.6, rel=1e-2)
    sigma = loop.sigma_m_s2
    assert sigma[0] == pytest.approx(6.0 / m, rel=2e-2)
    assert abs(sigma[2]) < 0.02 * g


def test_a_logged_input_never_teaches_a_thrust_scale():
    """With ``eso_input: external`` (the replay) the input is the log's: the loop learns no
    scale from it and the ESO keeps the whole residual."""
    cfg = load_config("default", {"loop.eso_input": "external"})
    assert cfg.loop.hover_thrust_tau_s > 0.0
    loop = build_loop(cfg)
    loop.hold(HOVER, 0.0)
    g = cfg.vehicle.gravity_m_s2
    for k in range(500):  # 10 s at 50 Hz, standing still on a logged 0.8 g of thrust
        t = 0.02 * k
        loop.set_input(t, (0.0, 0.0, -0.8 * g))
        loop.on_sample(PositionSample(20 * k, HOVER, (0.0, 0.0, 0.0)), t, restart=k == 0)
    assert loop.sigma_m_s2[2] == pytest.approx(-0.2 * g, rel=0.05)
    assert loop.thrust_scale == 1.0
