"""The model of ArduPilot's attitude input shaping (``eso_offboard.core.attitude_shaping``) against
``AC_AttitudeControl``'s documented behaviour: a small attitude step followed as a first-order lag
of ATC_INPUT_TC, the target's angular acceleration never above ATC_ACCEL_*_MAX (a large step at
constant deceleration, the square-root controller of ``AP_Math/control.cpp``), the rate limits, no
shaping with ATC_RATE_FF_ENAB 0; and the predictor, which takes a first-order lag out of a
position loop's poles. Pure: no mock."""

from __future__ import annotations

import math

import pytest

from eso_offboard.autopilot import autopilot_for
from eso_offboard.core.attitude import euler_from_quat, quat_from_euler
from eso_offboard.core.attitude_shaping import (
    ARDUPILOT_PARAMS,
    AttitudeShaping,
    ShapingParams,
    shaped_prediction,
    sqrt_controller,
)
from eso_offboard.core.params import ParamError

CDEG = math.pi / 18000.0
LEVEL = (1.0, 0.0, 0.0, 0.0)


def _roll_response(params: ShapingParams, step_deg: float, t_s: float, dt_s: float = 0.0025) -> list[float]:
    """The target's roll (rad) every ``dt_s`` after a roll step of ``step_deg`` from level."""
    sh = AttitudeShaping(params)
    sh.reset(LEVEL)
    cmd = quat_from_euler(math.radians(step_deg), 0.0, 0.0)
    return [euler_from_quat(sh.update(dt_s, cmd))[0] for _ in range(round(t_s / dt_s))]


def test_sqrt_controller_is_linear_near_zero_and_a_constant_deceleration_beyond() -> None:
    p, a = 1.0 / 0.15, 19.2
    linear = a / p**2
    assert sqrt_controller(0.5 * linear, p, a, 0.0) == pytest.approx(0.5 * linear * p)
    e = 3.0 * linear
    assert sqrt_controller(e, p, a, 0.0) == pytest.approx(math.sqrt(2.0 * a * (e - 0.5 * linear)))
    assert sqrt_controller(-e, p, a, 0.0) == pytest.approx(-math.sqrt(2.0 * a * (e - 0.5 * linear)))
    # continuous at the boundary, and never more than the error in one update
    assert sqrt_controller(linear * (1 + 1e-9), p, a, 0.0) == pytest.approx(linear * p, rel=1e-6)
    assert sqrt_controller(0.01, p, a, 0.1) == pytest.approx(0.01 / 0.1 if 0.01 * p > 0.1 else 0.01 * p)
    assert sqrt_controller(0.2, p, 0.0, 0.0) == pytest.approx(0.2 * p)  # no limit: proportional


def test_a_small_step_is_followed_as_a_first_order_lag_of_atc_input_tc() -> None:
    for tc in (0.1, 0.15, 0.3):
        params = ShapingParams(input_tc_s=tc)
        dt = 0.0025
        roll = _roll_response(params, 2.0, 6.0 * tc, dt)
        err = [math.radians(2.0) - r for r in roll]
        # once the rate target has slewed up (a few ms at 1100 deg/s^2), the error decays as exp(-t / tc)
        i0 = round(tc / dt)
        i1 = round(2.0 * tc / dt)
        assert err[i1] / err[i0] == pytest.approx(math.exp(-1.0), rel=0.02), tc
        assert min(err) > 0.0  # no overshoot


def test_the_targets_angular_acceleration_stays_within_atc_accel_max() -> None:
    for accel_cdss in (36000.0, 110000.0):
        a = accel_cdss * CDEG
        params = ShapingParams(accel_max_rad_s2=(a, a, 27000.0 * CDEG))
        sh = AttitudeShaping(params)
        sh.reset(LEVEL)
        cmd = quat_from_euler(math.radians(30.0), 0.0, 0.0)
        dt = 0.0025
        rates = []
        for _ in range(1000):
            sh.update(dt, cmd)
            rates.append(sh.rate_rad_s[0])
        accels = [(b - r) / dt for r, b in zip([0.0, *rates], rates, strict=False)]
        assert max(abs(x) for x in accels) <= a * (1.0 + 1e-9)
        assert max(abs(x) for x in accels) == pytest.approx(a)  # the limit is what shapes a 30 deg step
        # the large step's rate peaks where the square root controller's deceleration meets it
        peak = max(rates)
        e, p = math.radians(30.0), 1.0 / params.input_tc_s
        assert peak < math.sqrt(2.0 * a * (e - 0.5 * a / p**2)) + 1e-9
        assert euler_from_quat(sh.target)[0] == pytest.approx(e, abs=math.radians(0.05))  # type: ignore[arg-type]
    # a lower acceleration limit is slower: at 0.15 s the 360 deg/s^2 target is further behind
    lo = _roll_response(ShapingParams(accel_max_rad_s2=(36000.0 * CDEG,) * 3), 30.0, 0.15)
    hi = _roll_response(ShapingParams(), 30.0, 0.15)
    assert lo[-1] < hi[-1]


def test_the_rate_limits_bound_the_target_rate() -> None:
    params = ShapingParams(rate_max_rad_s=(math.radians(20.0), 0.0, math.radians(60.0)))
    sh = AttitudeShaping(params)
    sh.reset(LEVEL)
    cmd = quat_from_euler(math.radians(30.0), 0.0, math.radians(90.0))
    for _ in range(200):
        sh.update(0.01, cmd)
        assert abs(sh.rate_rad_s[0]) <= math.radians(20.0) + 1e-12
        assert abs(sh.rate_rad_s[2]) <= math.radians(60.0) + 1e-12


def test_the_parameters_are_read_as_ardupilot_names_them_with_its_units() -> None:
    values: dict[str, float | None] = {
        "ATC_INPUT_TC": 0.2,
        "ATC_ACCEL_R_MAX": 72000.0,
        "ATC_ACCEL_P_MAX": 90000.0,
        "ATC_ACCEL_Y_MAX": 18000.0,
        "ATC_RATE_FF_ENAB": 1.0,
        "ATC_RATE_R_MAX": 0.0,
        "ATC_RATE_P_MAX": 120.0,
        "ATC_RATE_Y_MAX": 0.0,
        "ATC_SLEW_YAW": 3000.0,
    }
    p = ShapingParams.from_ardupilot(values)
    assert p is not None and p.input_tc_s == 0.2
    rad = math.radians
    assert p.accel_max_rad_s2 == pytest.approx((rad(720.0), rad(900.0), rad(180.0)))
    assert p.rate_max_rad_s == pytest.approx((0.0, rad(120.0), rad(30.0)))  # yaw: ATC_SLEW_YAW
    # ATC_RATE_FF_ENAB 0: the target is the command; a parameter not read: not modelled
    assert ShapingParams.from_ardupilot({**values, "ATC_RATE_FF_ENAB": 0.0}) is None
    assert ShapingParams.from_ardupilot({**values, "ATC_INPUT_TC": None}) is None
    needed = ("ATC_INPUT_TC", "ATC_ACCEL_R_MAX", "ATC_ACCEL_P_MAX")
    only = ShapingParams.from_ardupilot({k: values[k] for k in needed})
    assert only is not None and only.rate_max_rad_s[2] == pytest.approx(rad(60.0))  # ArduCopter's default
    with pytest.raises(ParamError):
        ShapingParams(input_tc_s=-1.0)
    # ArduPilot reads them at start-up and hands them on; PX4 reports no shaping
    ap = autopilot_for("ardupilot")
    assert set(ARDUPILOT_PARAMS) <= set(ap.param_names)
    check = ap.check_params({"GUID_OPTIONS": 8.0, "ATC_ANGLE_BOOST": 1.0, "MOT_THST_HOVER": 0.4, **values})
    assert check.shaping == p
    px4 = autopilot_for("px4").check_params({"COM_OF_LOSS_T": 1.0, "MPC_THR_HOVER": 0.5})
    assert px4.shaping is None


def _fly_lagged_loop(predict: bool, tc: float = 0.15, kp: float = 47.0, kd: float = 14.0) -> list[float]:
    """A double integrator behind a first-order lag ``tc`` under PD feedback at 1 kHz, kicked to
    1 m/s at rest on its target (a gust); the position every step."""
    dt, p, v, a = 0.001, 0.0, 1.0, 0.0
    out = []
    for _ in range(3000):
        if predict:
            pf, vf = shaped_prediction((p, 0.0, 0.0), (v, 0.0, 0.0), (v, 0.0, 0.0), (a, 0.0), tc)
        else:
            pf, vf = (p, 0.0, 0.0), (v, 0.0, 0.0)
        cmd = -kp * pf[0] - kd * vf[0]
        a += (cmd - a) * dt / tc
        v += a * dt
        p += v * dt
        out.append(p)
    return out


def test_the_prediction_takes_the_lag_out_of_the_position_loops_poles() -> None:
    """The lagged loop's poles are those of ``T s^3 + s^2 + Kd s + Kp``: for Kp 47, Kd 14, T 0.15
    s a pair at -1.43 +- 8.97j (zeta 0.16, the 1.4 Hz ring); with the prediction they are
    ``(1 + T s)(s^2 + Kd s + Kp)``'s, the lag-free design's (zeta 1.02, no overshoot)."""
    plain, predicted = _fly_lagged_loop(False), _fly_lagged_loop(True)
    assert min(plain) < -0.03  # swings through the target
    assert max(abs(x) for x in plain[2000:]) > 0.003  # still ringing after 2 s (decay 1.43 / s)
    assert min(predicted) > -1e-3  # no overshoot
    assert max(abs(x) for x in predicted[2000:]) < 5e-4


def _ramp_disturbance_offset(predict: str, tc: float = 0.15, kp: float = 47.0, kd: float = 14.0) -> float:
    """The same loop under a disturbance growing at 1 m/s^3, compensated by an exact estimate
    through the same lag (as the ESO's sigma^ is); ``predict``: "" (none), "lagged" (the
    prediction's acceleration with the estimate through the lag, as the loop has it) or "true"
    (with the estimate itself). The steady position offset (m)."""
    dt, p, v, a, d_lag = 0.001, 0.0, 0.0, 0.0, 0.0
    for k in range(8000):
        d = k * dt
        d_lag += (d - d_lag) * dt / tc
        if predict:
            acc = a + (d_lag if predict == "lagged" else d)
            pf, vf = shaped_prediction((p, 0.0, 0.0), (v, 0.0, 0.0), (v, 0.0, 0.0), (acc, 0.0), tc)
        else:
            pf, vf = (p, 0.0, 0.0), (v, 0.0, 0.0)
        cmd = -d - kp * pf[0] - kd * vf[0]
        a += (cmd - a) * dt / tc  # a: the lagged command; the vehicle's acceleration is a + d
        v += (a + d) * dt
        p += v * dt
    return p


def test_the_prediction_costs_low_frequency_disturbance_rejection() -> None:
    """The lagged compensation leaves ``(1 - L) d``, ``T d'`` for a ramp; the loop holds it at
    ``T d' / Kp``; with the prediction as the loop has it (sigma^ through the lag) at
    ``(1 + Kd T) T d' / Kp``: the Smith predictor's trade, the reason ``loop.attitude_shaping``
    is off by default (docs/robustness.md 2.8). With the estimate itself in the prediction the
    offset is as without, but its noise is flown (Kd T times)."""
    tc, kp, kd = 0.15, 47.0, 14.0
    assert _ramp_disturbance_offset("") == pytest.approx(tc / kp, rel=0.02)
    assert _ramp_disturbance_offset("lagged") == pytest.approx((1.0 + kd * tc) * tc / kp, rel=0.02)
    assert _ramp_disturbance_offset("true") == pytest.approx(tc / kp, rel=0.05)


@pytest.mark.parametrize("odd", [math.nan, math.inf, -math.inf, 1e30, -1e30])
def test_an_odd_parameter_value_from_the_vehicle_never_breaks_the_parameter_check(odd: float) -> None:
    """A PARAM_VALUE of the pinned vehicle goes through ``check_params`` each time, which also
    re-checks GUID_OPTIONS: a shaping value out of every range must give a bounded model or
    none, never an exception (which would stop those re-checks)."""
    good = {"ATC_INPUT_TC": 0.15, "ATC_ACCEL_R_MAX": 110000.0, "ATC_ACCEL_P_MAX": 110000.0}
    ap = autopilot_for("ardupilot")
    for name in ARDUPILOT_PARAMS:
        values = {**good, name: odd}
        p = ShapingParams.from_ardupilot(values)
        if p is not None:
            assert 0.01 <= p.input_tc_s <= 1.0
            assert all(math.isfinite(x) and x >= 0.0 for x in (*p.accel_max_rad_s2, *p.rate_max_rad_s))
        base = {"GUID_OPTIONS": 8.0, "ATC_ANGLE_BOOST": 1.0, "MOT_THST_HOVER": 0.4}
        check = ap.check_params({**base, **values})
        assert check.shaping == p
