"""The Hölder ESO (8): error-field structure (12)-(14), Theorems 3 and 4, exact zeros, the step.

The error field is taken from the implementation itself (``HolderESO.derivatives``, the
right-hand side of (8)) against the plant (7), so these tests check the code, not a copy of it.
"""

import math
import random

import pytest

from eso_offboard.core.observer import ESOParams, HolderESO, holder_power

P = ESOParams()  # the paper's gains: alpha 0.8, kappa 5, k1 10, k2 30, k3 100
G = 9.8


def _error_field(psi, sig_err, split=0.0, params=P, rng=None):
    """(psi', sigma~') of the implementation for errors (psi, sigma~), delta = 0.

    ``split`` puts part of psi into mu~ (psi = eta~ + kappa mu~): the field must not depend on it.
    """
    rng = rng or random.Random(1)
    eta = tuple(rng.uniform(-5, 5) for _ in range(3))
    mu = tuple(rng.uniform(-2, 2) for _ in range(3))
    sigma = tuple(rng.uniform(-3, 3) for _ in range(3))
    u = tuple(rng.uniform(-1, 1) for _ in range(3))
    mu_err = tuple(split * p / params.kappa for p in psi)
    eta_err = tuple(psi[i] - params.kappa * mu_err[i] for i in range(3))
    o = HolderESO(params, gravity_m_s2=G)
    o.initialize(
        tuple(eta[i] - eta_err[i] for i in range(3)),
        tuple(mu[i] - mu_err[i] for i in range(3)),
        tuple(sigma[i] - sig_err[i] for i in range(3)),
    )
    deta, dmu, dsig = o.derivatives(eta, mu, u)
    g = (0.0, 0.0, G)
    acc = tuple(sigma[i] + g[i] + u[i] for i in range(3))  # plant (7)
    dpsi = tuple((mu[i] - deta[i]) + params.kappa * (acc[i] - dmu[i]) for i in range(3))
    dsig_err = tuple(-d for d in dsig)
    return dpsi, dsig_err


def _norm(v):
    return math.sqrt(sum(x * x for x in v))


def _rand3(rng, scale):
    return tuple(rng.uniform(-scale, scale) for _ in range(3))


def test_error_field_is_12_and_depends_on_psi_not_on_the_split():
    rng = random.Random(7)
    for _ in range(20):
        psi, se = _rand3(rng, 2.0), _rand3(rng, 2.0)
        f0 = _error_field(psi, se, 0.0, rng=random.Random(3))
        f1 = _error_field(psi, se, 0.7, rng=random.Random(4))
        h1 = holder_power(psi, P.alpha)
        h2 = holder_power(psi, 2 * P.alpha - 1)
        expect_psi = tuple(P.kappa * se[i] - (P.k1 + P.k2) * h1[i] for i in range(3))
        expect_sig = tuple(-P.k3 * h2[i] for i in range(3))
        for a, b, c in zip(f0[0] + f0[1], f1[0] + f1[1], expect_psi + expect_sig, strict=True):
            assert a == pytest.approx(c, rel=1e-9, abs=1e-9)
            assert b == pytest.approx(c, rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("lam", [0.01, 0.3, 2.0, 50.0])
def test_error_field_homogeneous_degree_alpha_minus_1_weights_1_alpha(lam):
    """Definition 2: f_i(lam^r1 psi, lam^r2 s) = lam^(tau + r_i) f_i, r = (1, alpha), tau = alpha - 1."""
    rng = random.Random(11)
    a = P.alpha
    for _ in range(10):
        psi, se = _rand3(rng, 1.0), _rand3(rng, 1.0)
        dpsi, dse = _error_field(psi, se)
        spsi, sse = _error_field(tuple(lam * x for x in psi), tuple(lam**a * x for x in se))
        for i in range(3):
            assert spsi[i] == pytest.approx(lam ** (a - 1 + 1) * dpsi[i], rel=1e-8, abs=1e-12)
            assert sse[i] == pytest.approx(lam ** (a - 1 + a) * dse[i], rel=1e-8, abs=1e-12)
    # and not homogeneous with the wrong weights: the check has teeth
    psi, se = (0.3, -0.2, 0.5), (0.4, 0.1, -0.3)
    dpsi, _ = _error_field(psi, se)
    spsi, _ = _error_field(tuple(lam * x for x in psi), tuple(lam * x for x in se))
    if lam != 1.0:
        assert spsi[0] != pytest.approx(lam**a * dpsi[0], rel=1e-3)


def _va(psi, se, p=P):
    return 0.5 * (p.k3 / (p.alpha * p.kappa) * _norm(psi) ** (2 * p.alpha) + sum(x * x for x in se))


def test_va_derivative_is_minus_k3_over_kappa_k1k2_psi_to_3alpha_minus_1():
    """(14) with the exponent carried through: V_a' = -(k3/kappa)(k1+k2)|psi|^(3 alpha - 1)."""
    rng = random.Random(5)
    a = P.alpha
    for _ in range(30):
        psi, se = _rand3(rng, 3.0), _rand3(rng, 3.0)
        dpsi, dse = _error_field(psi, se)
        n = _norm(psi)
        grad_psi = tuple(P.k3 / P.kappa * n ** (2 * a - 2) * x for x in psi)
        vdot = sum(grad_psi[i] * dpsi[i] + se[i] * dse[i] for i in range(3))
        expect = -(P.k3 / P.kappa) * (P.k1 + P.k2) * n ** (3 * a - 1)
        assert vdot == pytest.approx(expect, rel=1e-9)
        assert vdot < 0
        if abs(n - 1.0) > 0.1:  # the printed exponent (alpha+1)/2 on psi^T psi is not it
            printed = -(P.k3 / P.kappa) * (P.k1 + P.k2) * (n * n) ** ((a + 1) / 2)
            assert vdot != pytest.approx(printed, rel=1e-3)


def _run_constant_sigma(dt, t_end, e0, m0, sigma, params=P, record=None):
    """Observer against plant (7) with constant sigma (delta = 0), measured exactly."""
    o = HolderESO(params, gravity_m_s2=G)
    e, m = list(e0), list(m0)
    o.initialize((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    u = (0.4, -0.3, -G + 0.2)
    out = []
    for k in range(int(round(t_end / dt))):
        acc = [sigma[0] + u[0], sigma[1] + u[1], sigma[2] + u[2] + G]
        for i in range(3):
            e[i] += m[i] * dt + 0.5 * acc[i] * dt * dt
            m[i] += acc[i] * dt
        o.update(dt, e, m, u)
        se = tuple(sigma[i] - o.sigma_m_s2[i] for i in range(3))
        out.append(((k + 1) * dt, o.psi, se, o.vel_residual_m_s))
    return out


def test_va_decreases_along_simulated_error_trajectories():
    rng = random.Random(2)
    for _ in range(4):
        traj = _run_constant_sigma(0.002, 2.0, _rand3(rng, 1.0), _rand3(rng, 1.0), _rand3(rng, 3.0))
        va = [_va(psi, se) for _, psi, se, _ in traj]
        assert va[0] > 1e-3
        for a, b in zip(va, va[1:], strict=False):
            assert b <= a * (1 + 1e-12) + 1e-18  # 1e-18: round-off floor once converged
        assert va[-1] < 1e-12 * va[0]


@pytest.mark.parametrize("dt", [0.001, 0.004, 0.02])
def test_finite_time_convergence_with_delta_zero(dt):
    """Theorem 3: (psi, sigma~) reach 1e-9 by a finite time and stay below it.

    With the linearly implicit step there is no discrete chattering band, so this holds at the
    live rates too (the band of explicit Euler would be ~1e-7..1e-3 m here).
    """
    rng = random.Random(int(dt * 1e4))
    for _ in range(3):
        traj = _run_constant_sigma(dt, 6.0, _rand3(rng, 2.0), _rand3(rng, 2.0), _rand3(rng, 4.0))
        err = [max(_norm(psi), _norm(se)) for _, psi, se, _ in traj]
        assert err[0] > 1e-2
        t_hit = next(t for (t, *_), e in zip(traj, err, strict=True) if e < 1e-9)
        assert t_hit < 1.5
        after = [e for (t, *_), e in zip(traj, err, strict=True) if t >= t_hit]
        assert max(after) < 1e-9


def test_mu_error_decays_with_time_constant_kappa_on_psi_zero():
    """Only (psi, sigma~) are finite-time: on psi = 0, mu~' = -mu~/kappa (exponential)."""
    traj = _run_constant_sigma(0.004, 6.0, (0.5, -0.2, 0.3), (0.4, 0.1, -0.2), (1.0, 2.0, -1.0))
    (t1, _, _, m1), (t2, _, _, m2) = traj[int(2.0 / 0.004)], traj[-1]
    ratio = _norm(m2) / _norm(m1)
    assert ratio == pytest.approx(math.exp(-(t2 - t1) / P.kappa), rel=2e-2)


@pytest.mark.parametrize("dt", [0.001, 0.02])
def test_bounded_neighbourhood_grows_with_delta_bar(dt):
    """Theorem 4: with |delta| <= delta_bar the error settles in a neighbourhood growing with delta_bar.

    Quasi-static balance of (17): k3 |psi|^(2alpha-1) ~ delta, kappa |sigma~| ~ (k1+k2)|psi|^alpha,
    so |sigma~| ~ (k1+k2)/kappa (delta_bar/k3)^(alpha/(2alpha-1)); checked within a factor 2.
    """
    sups = []
    a = P.alpha
    for dbar in (0.5, 2.0, 8.0):
        w = 1.0
        amp = dbar / w  # sigma(t) = amp sin(w t): |sigma'| <= dbar
        o = HolderESO(P, gravity_m_s2=G)
        e, m = [0.0] * 3, [0.0] * 3
        o.initialize(e, m)
        worst = 0.0
        n = int(12.0 / dt)
        sub = 20
        for k in range(n):
            for j in range(sub):  # fine plant integration with the true, varying sigma
                t = (k + j / sub) * dt
                h = dt / sub
                s = amp * math.sin(w * (t + 0.5 * h))
                acc = (s, 0.5 * s, -s)
                for i in range(3):
                    e[i] += m[i] * h + 0.5 * acc[i] * h * h
                    m[i] += acc[i] * h
            o.update(dt, e, m, (0.0, 0.0, -G))
            t = (k + 1) * dt
            s = amp * math.sin(w * t)
            err = _norm((s - o.sigma_m_s2[0], 0.5 * s - o.sigma_m_s2[1], -s - o.sigma_m_s2[2]))
            if t > 6.0:
                worst = max(worst, err)
        bound = (P.k1 + P.k2) / P.kappa * (dbar * 1.5 / P.k3) ** (a / (2 * a - 1))  # |delta| = 1.5 dbar
        assert math.isfinite(worst) and worst < 2.0 * bound
        assert worst > 0.2 * bound  # not trivially zero: the neighbourhood is real
        sups.append(worst)
    assert sups[0] < sups[1] < sups[2]


def test_exact_zeros_never_nan_at_psi_zero():
    assert holder_power((0.0, 0.0, 0.0), 0.8) == (0.0, 0.0, 0.0)
    assert holder_power((0.0, 0.0, 0.0), 0.6) == (0.0, 0.0, 0.0)
    tiny = holder_power((5e-324, 0.0, 0.0), 0.6)
    assert all(math.isfinite(x) for x in tiny)
    o = HolderESO(P, gravity_m_s2=G)
    o.initialize((1.0, 2.0, 3.0), (0.5, 0.0, 0.0), (0.1, 0.2, 0.3))
    deta, dmu, dsig = o.derivatives((1.0, 2.0, 3.0), (0.5, 0.0, 0.0), (0.0, 0.0, -G))
    assert dsig == (0.0, 0.0, 0.0) and deta == (0.5, 0.0, 0.0)
    assert dmu == pytest.approx((0.1, 0.2, 0.3))
    # a correct estimate of a constant-acceleration plant stays exact: psi stays 0, sigma^ unchanged
    e, m, sig, u = [1.0, 2.0, 3.0], [0.5, 0.0, 0.0], (0.1, 0.2, 0.3), (0.0, 0.0, -G)
    for dt in (0.004, 0.02, 0.1):
        for i in range(3):
            e[i] += m[i] * dt + 0.5 * sig[i] * dt * dt
            m[i] += sig[i] * dt
        o.update(dt, e, m, u)
        assert o.sigma_m_s2 == pytest.approx(sig, abs=1e-12)
        assert all(abs(x) < 1e-12 for x in o.psi)
    # a subnormal residual: finite everywhere
    o.initialize((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    o.update(0.004, (5e-324, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, -G))
    assert all(math.isfinite(x) for x in o.pos_ned_m + o.vel_ned_m_s + o.sigma_m_s2)


def test_update_is_consistent_with_the_right_hand_side_of_8():
    """The implicit update is a first-order discretisation of (8): (x+ - x)/h -> RHS, error O(h)."""
    rng = random.Random(9)
    for _ in range(10):
        eta, mu = _rand3(rng, 3.0), _rand3(rng, 2.0)
        start = (tuple(x + rng.uniform(-0.5, 0.5) for x in eta), _rand3(rng, 2.0), _rand3(rng, 2.0))
        u, acc = _rand3(rng, 1.0), _rand3(rng, 2.0)
        errs = []
        for h in (1e-5, 1e-6, 1e-7):
            o = HolderESO(P, gravity_m_s2=G)
            o.initialize(*start)
            o._pe, o._pm = eta, mu  # the previous measurement (initialize sets it to the estimate)
            rhs = o.derivatives(eta, mu, u)
            before = o.pos_ned_m + o.vel_ned_m_s + o.sigma_m_s2
            eta1 = tuple(eta[i] + mu[i] * h + 0.5 * acc[i] * h * h for i in range(3))
            mu1 = tuple(mu[i] + acc[i] * h for i in range(3))
            o.update(h, eta1, mu1, u)
            after = o.pos_ned_m + o.vel_ned_m_s + o.sigma_m_s2
            rate = [(b - a) / h for a, b in zip(before, after, strict=True)]
            errs.append(max(abs(r - x) for r, x in zip(rate, rhs[0] + rhs[1] + rhs[2], strict=True)))
            scale = max(abs(x) for x in rhs[0] + rhs[1] + rhs[2])
        assert errs[-1] < 1e-3 * scale
        assert 5.0 < errs[0] / errs[1] < 20.0 and 5.0 < errs[1] / errs[2] < 20.0  # first order


def test_substeps_follow_the_documented_rule():
    """dt is split into ceil(dt / max_substep_s) sub-steps (capped): same result as manual steps."""
    p = ESOParams(max_substep_s=0.005, max_substeps=16)
    a, b = HolderESO(p), HolderESO(p)
    for o in (a, b):
        o.initialize((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.5, -0.3, 0.2))  # wrong sigma^: psi != 0
    # constant-velocity measurement: Hermite interpolation is exact, so 4 manual steps == one of 0.02
    a.update(0.02, (0.0, 0.02, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, -9.8))
    for k in range(1, 5):
        b.update(0.005, (0.0, 0.005 * k, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, -9.8))
    assert a.pos_ned_m + a.vel_ned_m_s + a.sigma_m_s2 == pytest.approx(
        b.pos_ned_m + b.vel_ned_m_s + b.sigma_m_s2, rel=1e-12, abs=1e-15
    )


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [({"alpha": 0.5}, "alpha"), ({"alpha": 1.0}, "alpha"), ({"k1": 0.0}, "k1"), ({"k3": -1.0}, "k3"),
     ({"kappa": -5.0}, "kappa"), ({"max_substep_s": 0.0}, "max_substep_s"),
     ({"max_substeps": 0}, "max_substeps")],
)  # fmt: skip
def test_parameter_validation(kwargs, key):
    with pytest.raises(ValueError, match=f"^{key}: must satisfy"):
        ESOParams(**kwargs)


def test_the_1e9_criterion_discriminates_explicit_euler_chatters_at_4_ms():
    """Explicit Euler on (12) at h = 4 ms settles in a band ~(h/0.08)^5 = 3e-7 >> 1e-9: the
    finite-time test above would fail for it, so passing it says something about the scheme."""
    h, a, kap, K, k3 = 0.004, P.alpha, P.kappa, P.k1 + P.k2, P.k3
    psi, se = [0.3, -0.2, 0.1], [0.5, 0.2, -0.4]
    worst = 0.0
    for n in range(int(10.0 / h)):
        r = _norm(psi)
        g1, g2 = (r ** (a - 1), r ** (2 * a - 2)) if r > 0 else (0.0, 0.0)
        dp = [kap * se[i] - K * g1 * psi[i] for i in range(3)]
        ds = [-k3 * g2 * psi[i] for i in range(3)]
        psi = [psi[i] + h * dp[i] for i in range(3)]
        se = [se[i] + h * ds[i] for i in range(3)]
        if n * h > 6.0:
            worst = max(worst, r)
    assert worst == pytest.approx((h / 0.08) ** (1 / (1 - a)), rel=0.05)
    assert worst > 1e-7


def test_linear_eso_is_stable_at_any_step_and_has_poles_at_minus_w():
    from eso_offboard.core.linear_eso import LinearESO, LinearESOParams

    # backward Euler: a huge step for the bandwidth neither blows up nor oscillates
    o = LinearESO(LinearESOParams(bandwidth_rad_s=200.0, max_substep_s=0.1, max_substeps=1), gravity_m_s2=G)
    o.initialize((1.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    for _ in range(50):
        o.update(0.1, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, -G))
        assert all(math.isfinite(x) for x in o.pos_ned_m + o.sigma_m_s2)
    assert abs(o.pos_residual_m[0]) < 1e-6
    # small steps: triple pole at -w; from eta~(0) = 1 alone, E1(s) = s^2/(s+w)^3, i.e.
    # eta~(t) = (1 - 2wt + (wt)^2/2) e^(-wt)
    w = 4.0
    o = LinearESO(LinearESOParams(bandwidth_rad_s=w, max_substep_s=1e-4), gravity_m_s2=G)
    o.initialize((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))  # measured at the origin ...
    o._a[0] = 1.0  # ... but the estimate off by 1 m (initialize would put it on the measurement)
    t = 0.0
    for _ in range(100):
        o.update(0.01, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, -G))
        t += 0.01
        wt = w * t
        assert -o.pos_residual_m[0] == pytest.approx((1 - 2 * wt + wt * wt / 2) * math.exp(-wt), abs=2e-3)


# -- bounded Hölder gain and the applied-force model ---------------------------------------


def test_bounded_gain_is_8_outside_the_ball_linear_inside_and_8_exactly_at_r0_zero():
    from eso_offboard.core.observer import bounded_holder_power

    rng = random.Random(21)
    for _ in range(20):
        v = _rand3(rng, 1.0)
        for beta in (P.alpha, 2 * P.alpha - 1):
            assert bounded_holder_power(v, beta, 0.0) == holder_power(v, beta)
            big = tuple(1e3 * x for x in v)  # |v| >> r0: (8)
            for a, b in zip(bounded_holder_power(big, beta, 0.1), holder_power(big, beta), strict=True):
                assert a == pytest.approx(b, rel=1e-4)
            tiny = tuple(1e-6 * x for x in v)  # |v| << r0: linear with gain r0^(beta-1)
            for a, x in zip(bounded_holder_power(tiny, beta, 0.1), tiny, strict=True):
                assert a == pytest.approx(0.1 ** (beta - 1) * x, rel=1e-6)


def test_bounded_gain_keeps_the_lyapunov_decrease_of_13():
    """V = (k3/kappa) W(psi) + |sigma~|^2/2, W'(r) = gamma(r)^2 r: V' = -(k3/kappa)(k1+k2) gamma^3 |psi|^2."""
    p = ESOParams(ball_m=0.3)
    rng = random.Random(8)
    for _ in range(20):
        psi, se = _rand3(rng, 1.0), _rand3(rng, 1.0)
        dpsi, dse = _error_field(psi, se, params=p)
        n2 = sum(x * x for x in psi)
        gam = (n2 + p.ball_m**2) ** ((p.alpha - 1) / 2)
        vdot = sum(p.k3 / p.kappa * gam * gam * psi[i] * dpsi[i] + se[i] * dse[i] for i in range(3))
        assert vdot == pytest.approx(-(p.k3 / p.kappa) * (p.k1 + p.k2) * gam**3 * n2, rel=1e-9)


def test_bounded_observer_converges_exponentially_inside_the_ball():
    """Inside the ball (12) is linear: the error decays at the rate of its poles, no finite-time
    extinction; the unbounded observer reaches 1e-9 much sooner from the same start."""
    p = ESOParams(ball_m=1.0)
    traj = _run_constant_sigma(0.004, 6.0, (0.01, 0, 0), (0, 0, 0), (0.02, 0, 0), params=p)
    err = [max(_norm(psi), _norm(se)) for _, psi, se, _ in traj]
    assert err[-1] < 1e-6 * err[0]
    paper = _run_constant_sigma(0.004, 6.0, (0.01, 0, 0), (0, 0, 0), (0.02, 0, 0))
    t_b = next(t for (t, *_), e in zip(traj, err, strict=True) if e < 1e-9)
    t_p = next(t for (t, psi, se, _) in paper if max(_norm(psi), _norm(se)) < 1e-9)
    assert t_p < t_b


def test_input_model_delays_and_lags_the_applied_force():
    """input_delay_s shifts the window; input_lag_s filters the magnitude (exact mean of the lag)."""
    o = HolderESO(ESOParams(input_delay_s=0.02))
    o.initialize((0, 0, 0), (0, 0, 0))
    assert o.model_input(0.02, (0.0, 0.0, -9.8)) == pytest.approx((0.0, 0.0, -9.8))
    assert o.model_input(0.02, (1.0, 0.0, -9.8)) == pytest.approx((0.0, 0.0, -9.8))  # one interval late
    assert o.model_input(0.01, (2.0, 0.0, -9.8)) == pytest.approx((1.0, 0.0, -9.8))
    assert o.model_input(0.01, (2.0, 0.0, -9.8)) == pytest.approx((1.0, 0.0, -9.8))
    assert o.model_input(0.02, (2.0, 0.0, -9.8)) == pytest.approx((2.0, 0.0, -9.8))
    tau, dt = 0.05, 0.02
    o = HolderESO(ESOParams(input_lag_s=tau))
    o.initialize((0, 0, 0), (0, 0, 0))
    assert o.model_input(dt, (0.0, 0.0, -9.8))[2] == pytest.approx(-9.8)
    step = o.model_input(dt, (0.0, 0.0, -12.0))[2]  # the mean of 12 + (9.8 - 12) e^(-t/tau) over dt
    mean = 12.0 + (9.8 - 12.0) * tau / dt * (1 - math.exp(-dt / tau))
    assert step == pytest.approx(-mean)
    assert o.model_input(dt, (0.0, 0.0, -12.0))[2] == pytest.approx(
        -(12.0 + (9.8 - 12.0) * math.exp(-dt / tau) * tau / dt * (1 - math.exp(-dt / tau)))
    )


def test_the_linear_eso_gets_the_same_input_model_as_the_holder_eso():
    """Equal information: the same lag and delay give the same applied input, and the linear
    ESO integrates that input (a model-off observer fed the modelled input by hand agrees)."""
    from eso_offboard.core.linear_eso import LinearESO, LinearESOParams

    rng = random.Random(3)
    h = HolderESO(ESOParams(input_lag_s=0.03, input_delay_s=0.025))
    lin = LinearESO(LinearESOParams(bandwidth_rad_s=15.0, input_lag_s=0.03, input_delay_s=0.025))
    bare = LinearESO(LinearESOParams(bandwidth_rad_s=15.0))
    for o in (h, lin, bare):
        o.initialize((0.0, 0.0, -2.0), (0.0, 0.0, 0.0))
    for k in range(60):
        dt = rng.choice((0.018, 0.02, 0.022))
        u = (rng.uniform(-2, 2), rng.uniform(-2, 2), -9.8 + rng.uniform(-3, 3))
        pos, vel = (0.01 * k, -0.02 * k, -2.0), (0.5, -1.0, 0.0)
        bare.update(dt, pos, vel, h.model_input(dt, u))  # the Hölder ESO's model of the input
        lin.update(dt, pos, vel, u)
    assert lin.sigma_m_s2 == bare.sigma_m_s2 and lin.pos_ned_m == bare.pos_ned_m
    lin.set_input_delay(0.04)
    assert lin.input_delay_s == 0.04 == lin.params.input_delay_s


@pytest.mark.parametrize("kind", ["holder", "linear"])
def test_the_loop_gives_either_observer_the_measured_delay(kind):
    """The loop moves the observer's input delay to the measured sample age through the
    ``Observer`` protocol, whichever observer the config names."""
    import dataclasses

    from eso_offboard.config import load_config
    from eso_offboard.factory import build_loop
    from eso_offboard.samples import PositionSample

    cfg = load_config("default")
    cfg = dataclasses.replace(cfg, observer=dataclasses.replace(cfg.observer, kind=kind))
    loop = build_loop(cfg)
    assert loop.observer.input_delay_s == pytest.approx(0.025)
    loop.hold((0.0, 0.0, -2.0), 0.0)
    offset = 100.0
    loop.clock_offset_s = offset
    for k in range(300):
        tb = 1000 + 20 * k
        loop.on_sample(PositionSample(tb, (0.0, 0.0, -2.0), (0.0, 0.0, 0.0)), tb * 1e-3 + offset + 0.045)
    assert loop.sample_age_s == pytest.approx(0.045, abs=1e-3)
    assert loop.observer.input_delay_s == pytest.approx(0.045, abs=0.0015)
