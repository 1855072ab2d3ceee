"""Controller (23): the law against an independent evaluation, its regularisation, exact zeros."""

import math
import random

import numpy as np
import pytest

from eso_offboard.core.controller import ControllerParams, FiniteTimeController
from eso_offboard.core.trajectories import TrajectorySample

M, G = 2.0, 9.8
P = ControllerParams()  # paper: p 1.2, P diag 12, lambda 1.8


def _law_23(pos, vel, ref, sigma, params=P, m=M, g=G, eps_e=0.0, eps_s=0.0):
    """(23) written out with numpy, optionally with the same regularisation."""
    a = 1.0 - 1.0 / params.p
    lam = params.lam
    Pm = np.diag(params.p_diag)
    e = np.subtract(pos, ref.pos_ned_m)
    em = np.subtract(vel, ref.vel_ned_m_s)
    r2 = e @ e + eps_e**2
    E = e / r2**a
    Edot = em * r2 ** (-a) - 2 * a * r2 ** (-a - 1) * (e @ em) * e
    s = em + lam * E
    gv = np.array([0.0, 0.0, g])
    return (
        -m * (np.asarray(sigma) + gv - np.asarray(ref.acc_ned_m_s2) + lam * Edot + lam * e)
        - lam * m * (Pm @ s) / (s @ Pm @ s + eps_s**2) ** a
    )


def _rand_ref(rng):
    return TrajectorySample(
        tuple(rng.uniform(-5, 5) for _ in range(3)),
        tuple(rng.uniform(-3, 3) for _ in range(3)),
        tuple(rng.uniform(-3, 3) for _ in range(3)),
        0.0,
    )


def test_matches_independent_evaluation_of_23_with_the_same_regularisation():
    rng = random.Random(1)
    c = FiniteTimeController(P, M)
    for _ in range(50):
        ref = _rand_ref(rng)
        pos = tuple(ref.pos_ned_m[i] + rng.uniform(-2, 2) for i in range(3))
        vel = tuple(rng.uniform(-3, 3) for _ in range(3))
        sigma = tuple(rng.uniform(-2, 2) for _ in range(3))
        f = c.force_ned_n(pos, vel, ref, sigma)
        expect = _law_23(pos, vel, ref, sigma, eps_e=P.eps_e_m, eps_s=P.eps_s)
        assert f == pytest.approx(tuple(expect), rel=1e-10, abs=1e-10)


def test_regularisation_is_negligible_far_from_the_singularities():
    """|e| >> eps_e and s^T P s >> eps_s^2: (23) as printed, to 1e-4 relative."""
    rng = random.Random(2)
    c = FiniteTimeController(P, M)
    for _ in range(30):
        ref = _rand_ref(rng)
        pos = tuple(ref.pos_ned_m[i] + rng.choice((-1, 1)) * rng.uniform(0.3, 2) for i in range(3))
        vel = tuple(ref.vel_ned_m_s[i] + rng.choice((-1, 1)) * rng.uniform(0.3, 2) for i in range(3))
        f = np.array(c.force_ned_n(pos, vel, ref, (0.0, 0.0, 0.0)))
        exact = _law_23(pos, vel, ref, (0.0, 0.0, 0.0))
        assert np.linalg.norm(f - exact) <= 1e-4 * np.linalg.norm(exact)


def test_e_eta_dot_is_the_time_derivative_of_the_regularised_e_eta():
    """Along e(t) = e0 + v t, lambda E_eta' in the force equals d/dt of lambda E_eta (finite differences)."""
    a = 1.0 - 1.0 / P.p
    eps2 = P.eps_e_m**2

    def E(e):
        return e / (e @ e + eps2) ** a

    c = FiniteTimeController(P, 1.0, use_disturbance_estimate=False, gravity_m_s2=0.0)
    zero_ref = TrajectorySample((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)
    for e0, v in [((0.3, -0.1, 0.2), (0.5, 0.2, -0.4)), ((2e-3, 1e-3, 0.0), (0.01, -0.02, 0.005))]:
        e0, v = np.array(e0), np.array(v)
        h = 1e-7
        dE = (E(e0 + h * v) - E(e0 - h * v)) / (2 * h)
        # with unit mass and no gravity/sigma/ref acc, f = -(lam E' + lam e) - lam P s/(s^T P s + eps^2)^a
        f = np.array(c.force_ned_n(tuple(e0), tuple(v), zero_ref, (0.0, 0.0, 0.0)))
        s = v + P.lam * E(e0)
        Pm = np.diag(P.p_diag)
        last = P.lam * (Pm @ s) / (s @ Pm @ s + P.eps_s**2) ** a
        lam_edot = -f - last - P.lam * e0
        assert lam_edot == pytest.approx(P.lam * dE, rel=1e-6, abs=1e-9)


def test_exact_zeros_at_e_zero_and_s_zero():
    c = FiniteTimeController(P, M)
    ref = TrajectorySample((1.0, 2.0, -3.0), (0.5, 0.0, -0.5), (0.1, -0.2, 0.0), 0.0)
    sigma = (0.3, -0.1, 0.2)
    # e = 0 and e_mu = 0 (so s = 0): tau = -M (sigma^ + g - mu_d') exactly
    f = c.force_ned_n(ref.pos_ned_m, ref.vel_ned_m_s, ref, sigma)
    assert f == (-M * (0.3 - 0.1), -M * (-0.1 + 0.2), -M * (0.2 + G - 0.0))
    # e = 0, e_mu != 0: finite (the unregularised E_eta' would be inf here)
    f = c.force_ned_n(ref.pos_ned_m, (0.6, 0.0, -0.5), ref, sigma)
    assert all(math.isfinite(x) for x in f)
    # tiny errors (reference at the origin so they are representable): finite, continuous to e = 0
    ref0 = TrajectorySample((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)
    hover = (-M * 0.3, -M * -0.1, -M * (0.2 + G))
    for scale in (1e-6, 1e-12, 1e-300, 5e-324):
        f = c.force_ned_n((scale, -scale, scale), (0.0, 0.0, 0.0), ref0, sigma)
        assert all(math.isfinite(x) for x in f)
        assert f == pytest.approx(hover, abs=1e-2 if scale == 1e-6 else 1e-8)
        if scale >= 1e-12:  # a representable deviation: the law still acts on it
            assert f != hover


def test_baseline_scheme_ignores_sigma_and_nonfinite_input_gives_hover():
    ref = TrajectorySample((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)
    base = FiniteTimeController(P, M, use_disturbance_estimate=False)
    eso = FiniteTimeController(P, M, use_disturbance_estimate=True)
    pos, vel = (0.1, 0.0, 0.0), (0.0, 0.1, 0.0)
    assert base.force_ned_n(pos, vel, ref, (5.0, 5.0, 5.0)) == base.force_ned_n(
        pos, vel, ref, (0.0, 0.0, 0.0)
    )
    d = np.subtract(
        eso.force_ned_n(pos, vel, ref, (1.0, 2.0, 3.0)), base.force_ned_n(pos, vel, ref, (0, 0, 0))
    )
    assert d == pytest.approx((-M * 1.0, -M * 2.0, -M * 3.0))
    for bad in (math.nan, math.inf, -math.inf):
        assert eso.force_ned_n((bad, 0.0, 0.0), vel, ref, (0.0, 0.0, 0.0)) == (0.0, 0.0, -M * G)
        assert eso.force_ned_n(pos, vel, ref, (0.0, bad, 0.0)) == (0.0, 0.0, -M * G)


def test_closed_loop_without_disturbance_converges_into_the_eps_ball():
    """Ideal double integrator under (23) with sigma = 0: the error falls below ~eps_e quickly."""
    c = FiniteTimeController(P, M)
    ref = TrajectorySample((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)
    p, v = np.array([1.0, -0.5, 0.3]), np.zeros(3)
    dt = 1e-3
    for _ in range(int(6.0 / dt)):
        f = np.array(c.force_ned_n(tuple(p), tuple(v), ref, (0.0, 0.0, 0.0)))
        acc = f / M + np.array([0.0, 0.0, G])
        p = p + v * dt + 0.5 * acc * dt * dt
        v = v + acc * dt
    assert np.linalg.norm(p) < P.eps_e_m and np.linalg.norm(v) < 10 * P.eps_e_m


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [({"p": 1.0}, "p"), ({"p": 2.0}, "p"), ({"lam": 0.0}, "lam"), ({"p_diag": (1.0, 0.0, 1.0)}, "p_diag"),
     ({"eps_e_m": 0.0}, "eps_e_m"), ({"eps_s": -1.0}, "eps_s")],
)  # fmt: skip
def test_parameter_validation(kwargs, key):
    with pytest.raises(ValueError, match=f"^{key}: "):
        ControllerParams(**kwargs)
