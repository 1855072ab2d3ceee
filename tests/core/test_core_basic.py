"""Smoke tests of the core API contract: names, shapes, basic behaviour."""

import math

import pytest

from eso_offboard import (
    ControllerParams,
    ControlLoop,
    ESOParams,
    FiniteTimeController,
    ForceLimits,
    Helix,
    HolderESO,
    LinearESO,
    LinearESOParams,
    LoopConfig,
    ThrustModel,
    TrajectorySample,
    attitude_thrust_from_force,
    force_from_attitude_thrust,
    saturate_force,
)


@pytest.mark.parametrize("make", [lambda: HolderESO(ESOParams()), lambda: LinearESO(LinearESOParams())])
def test_observer_interface_and_reset(make):
    o = make()
    assert not o.initialized
    o.initialize((1.0, 2.0, -3.0), (0.1, 0.0, 0.0))
    assert o.initialized
    assert o.pos_ned_m == (1.0, 2.0, -3.0) and o.sigma_m_s2 == (0.0, 0.0, 0.0)
    o.update(0.01, (1.001, 2.0, -3.0), (0.1, 0.0, 0.0), (0.0, 0.0, -9.8))
    for v in (o.pos_ned_m, o.vel_ned_m_s, o.sigma_m_s2, o.psi, o.pos_residual_m, o.vel_residual_m_s):
        assert len(v) == 3 and all(math.isfinite(c) for c in v)
    o.reset()
    assert not o.initialized


@pytest.mark.parametrize("make", [lambda: HolderESO(ESOParams()), lambda: LinearESO(LinearESOParams())])
def test_observer_refuses_bad_dt_and_nan(make):
    o = make()
    o.initialize((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    for dt in (0.0, -0.01, math.nan):
        with pytest.raises(ValueError, match="dt_s"):
            o.update(dt, (0, 0, 0), (0, 0, 0), (0, 0, 0))
    with pytest.raises(ValueError):
        o.update(0.01, (math.nan, 0, 0), (0, 0, 0), (0, 0, 0))
    assert o.pos_ned_m == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("make", [lambda: HolderESO(ESOParams()), lambda: LinearESO(LinearESOParams(5.0))])
def test_observer_estimates_constant_disturbance(make):
    """Plant (7) with constant sigma: the estimate converges to it (both observers)."""
    o = make()
    sigma = (1.0, -2.0, 0.5)
    u = (0.3, 0.1, -9.8)
    dt = 0.004
    e, m = [0.0] * 3, [0.0] * 3
    o.initialize(e, m)
    for _ in range(int(8.0 / dt)):
        acc = [sigma[i] + u[i] + (9.8 if i == 2 else 0.0) for i in range(3)]
        for i in range(3):
            e[i] += m[i] * dt + 0.5 * acc[i] * dt * dt
            m[i] += acc[i] * dt
        o.update(dt, e, m, u)
    assert max(abs(o.sigma_m_s2[i] - sigma[i]) for i in range(3)) < 1e-3


def test_controller_hover_force_and_schemes():
    c = FiniteTimeController(ControllerParams(), mass_kg=2.0)
    ref = TrajectorySample((0.0, 0.0, -1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)
    f = c.force_ned_n((0.0, 0.0, -1.0), (0.0, 0.0, 0.0), ref, (0.5, 0.0, 0.0))
    assert f == pytest.approx((-1.0, 0.0, -19.6))
    base = FiniteTimeController(ControllerParams(), mass_kg=2.0, use_disturbance_estimate=False)
    assert base.force_ned_n((0.0, 0.0, -1.0), (0.0, 0.0, 0.0), ref, (0.5, 0.0, 0.0)) == pytest.approx(
        (0.0, 0.0, -19.6)
    )


def test_saturation_and_setpoint_basic():
    lim = ForceLimits(max_thrust_n=40.0, min_thrust_n=2.0, max_tilt_rad=math.radians(30))
    fs = saturate_force((30.0, 0.0, -10.0), lim)
    assert fs[2] == -10.0 and fs[0] == pytest.approx(10.0 * math.tan(math.radians(30)))
    model = ThrustModel(hover_thrust=0.5, mass_kg=2.0)
    q, thr = attitude_thrust_from_force((0.0, 0.0, -19.6), 0.0, model)
    assert q == pytest.approx((1.0, 0.0, 0.0, 0.0)) and thr == pytest.approx(0.5)
    assert force_from_attitude_thrust(q, thr, model) == pytest.approx((0.0, 0.0, -19.6))


def test_loop_sample_tick_outputs():
    from eso_offboard.samples import PositionSample

    model = ThrustModel(hover_thrust=0.5, mass_kg=2.0)
    loop = ControlLoop(
        HolderESO(ESOParams()),
        FiniteTimeController(ControllerParams(), 2.0),
        ForceLimits(max_thrust_n=39.2, min_thrust_n=1.0),
        model,
        LoopConfig(eso_input="command"),
    )
    loop.trajectory = Helix()
    out = loop.on_sample(PositionSample(0, (5.0, 0.0, 0.0), (0.0, 5.0, -0.5)), 0.0, restart=True)
    assert out.valid and out.ref.pos_ned_m == pytest.approx((5.0, 0.0, 0.0))
    assert abs(math.hypot(*out.q_wxyz) - 1.0) < 1e-12 and 0.0 <= out.thrust <= 1.0
    out2 = loop.on_sample(PositionSample(4, (5.0, 0.02, -0.002), (0.0, 5.0, -0.5)), 0.004)
    assert out2.valid and all(math.isfinite(x) for x in out2.force_sat_ned_n + out2.sigma_m_s2)


def test_public_api_and_core_purity():
    """``from eso_offboard import ...`` gives the documented surface without pulling in I/O stacks."""
    import subprocess
    import sys

    code = (
        "import sys, eso_offboard\n"
        "heavy = [m for m in sys.modules if m.split('.')[0] in "
        "('pymavlink', 'mavsdk', 'asyncio', 'socket', 'numpy', 'matplotlib')]\n"
        "assert not heavy, heavy\n"
        "missing = [n for n in eso_offboard.__all__ if not hasattr(eso_offboard, n)]\n"  # connect: lazily
        "assert not missing, missing\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
