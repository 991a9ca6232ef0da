"""quad_control.robust: Glover-McFarlane formulas with known answers, the skewed-mu bound
against a brute-force worst case, and the dual-Youla LFT against the model set itself."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.optimize as sopt

from quad_control.blocks import StateSpace
from quad_control.ident import fit as fm
from quad_control.robust import criterion as cr
from quad_control.robust import loopshape as ls
from quad_control.robust import lti


def four_block_norm(P: StateSpace, Cs: StateSpace, w=None) -> float:
    """||T(P, Cs)||_inf on a dense continuous grid (negative feedback)."""
    w = np.logspace(-3, 3, 3000) if w is None else w
    Pf, Cf = lti.frf(P, 1j * w), lti.frf(Cs, 1j * w)
    m = Pf.shape[1]
    out = []
    for Pk, Ck in zip(Pf, Cf, strict=True):
        S = np.linalg.inv(np.eye(Ck.shape[0]) + Ck @ Pk)
        T = np.vstack([Pk, np.eye(m)]) @ S @ np.hstack([Ck, np.eye(Ck.shape[0])])
        out.append(np.linalg.norm(T, 2))
    return float(max(out))


@pytest.mark.parametrize("a", [0.0, 0.5, 2.0])
def test_gmcf_siso_first_order_closed_form(a):
    # P = 1/(s + a): X = Z = sqrt(a^2 + 1) - a, gamma_opt = sqrt(1 + X^2) (b_opt = 1/gamma_opt)
    P = lti.ss([[-a]], [[1.0]], [[1.0]], [[0.0]])
    x = np.sqrt(a * a + 1.0) - a
    X, Z = ls.riccati(P)
    assert X[0, 0] == pytest.approx(x, rel=1e-10) and Z[0, 0] == pytest.approx(x, rel=1e-10)
    g0 = ls.gamma_opt(P)
    assert g0 == pytest.approx(np.sqrt(1.0 + x * x), rel=1e-10)
    Cs, g, _ = ls.central(P, factor=1.1)
    assert lti.is_stable(lti.feedback_A(P, Cs), None)
    n = four_block_norm(P, Cs)
    assert g0 * (1 - 1e-6) <= n <= g * (1 + 1e-6)


def test_gmcf_gamma_opt_equals_hinfsyn_on_the_four_block_problem():
    """A 2 x 2 plant with an integrator: gamma_opt of the Riccati formula against
    python-control's hinfsyn (bisection, SLICOT sb10ad) on the generalised plant of T(P, C)."""
    import control

    rng = np.random.default_rng(3)
    A = np.diag([0.0, -1.0, -3.0]) + 0.1 * rng.standard_normal((3, 3))
    A[0, :] = [0.0, 0.0, 0.0]
    B = rng.standard_normal((3, 2))
    C = rng.standard_normal((2, 3))
    D = np.zeros((2, 2))
    A[0, 0] = -0.05                              # hinfsyn needs no j-axis pole in A
    P = StateSpace(A, B, C, D)
    g0 = ls.gamma_opt(P)
    # generalised plant: w = [r2, r1], u = u_c; z = [y, u], meas e = r2 - y
    I2, Z2 = np.eye(2), np.zeros((2, 2))
    Bg = np.hstack([np.zeros((3, 2)), B, B])
    Cg = np.vstack([C, np.zeros((2, 3)), -C])
    Dg = np.block([[Z2, D, D], [Z2, I2, I2], [I2, -D, -D]])
    G = control.ss(A, Bg, Cg, Dg)
    _K, _CL, gam, _rc = control.hinfsyn(G, 2, 2)
    assert gam == pytest.approx(g0, rel=2e-3)
    Cs, g, _ = ls.central(P)
    assert lti.is_stable(lti.feedback_A(P, Cs), None)
    assert g0 * (1 - 1e-4) <= four_block_norm(P, Cs) <= g * (1 + 1e-4)


def test_tustin_pair_is_exact():
    rng = np.random.default_rng(0)
    A = rng.standard_normal((4, 4)) - 3 * np.eye(4)
    sysc = StateSpace(A, rng.standard_normal((4, 2)), rng.standard_normal((3, 4)),
                      rng.standard_normal((3, 2)))
    dt = 0.004
    sysd = lti.c2d(sysc, dt)
    assert sysd.dt == dt and sysc.dt is None
    back = lti.d2c(sysd)
    assert back.isctime()
    f = np.array([0.3, 3.0, 30.0, 100.0])
    Gd = lti.frf(sysd, np.exp(2j * np.pi * f * dt))
    Gc = lti.frf(sysc, fm.tustin_w(f, dt))
    assert np.max(np.abs(Gd - Gc)) < 1e-10
    assert np.max(np.abs(lti.frf(back, 1j * f) - lti.frf(sysc, 1j * f))) < 1e-9


def brute_worst_case(M, gamma, nu, rng, starts=12) -> float:
    """max sigma_max(F_u(M, Delta)) over ||Delta|| <= gamma: local searches from random
    points on the boundary (Delta = gamma X / sigma_max(X))."""
    def val(x):
        X = (x[: nu * nu] + 1j * x[nu * nu:]).reshape(nu, nu)
        D = gamma * X / max(np.linalg.norm(X, 2), 1e-12)
        return -np.linalg.norm(cr.fu(M, D, nu), 2)

    best = 0.0
    for _ in range(starts):
        r = sopt.minimize(val, rng.standard_normal(2 * nu * nu), method="BFGS",
                          options={"gtol": 1e-9, "maxiter": 400})
        best = max(best, -r.fun)
    return best


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_skewed_mu_bound_against_brute_force(seed):
    rng = np.random.default_rng(seed)
    nu, npf = 2, 2
    n = nu + npf
    M = rng.standard_normal((n, n)) + 1j * rng.standard_normal((n, n))
    gamma = 0.6 / np.linalg.norm(M[:nu, :nu], 2)          # sigma(M11) gamma = 0.6 < 1
    bound, d = cr.skewed_mu(M, gamma, nu)
    brute = brute_worst_case(M, gamma, nu, rng)
    assert d > 0 and np.isfinite(bound)
    assert bound >= brute * (1 - 1e-6)                  # an upper bound
    assert bound <= brute * 1.01                        # and tight (two full blocks)
    # gamma -> 0 leaves the nominal performance sigma(M22)
    b0, _ = cr.skewed_mu(M, 1e-8, nu)
    assert b0 == pytest.approx(np.linalg.norm(M[nu:, nu:], 2), rel=1e-5)


def test_skewed_mu_reports_lost_robust_stability():
    M = np.eye(4, dtype=complex)
    assert cr.skewed_mu(M, 1.0, 2)[0] == np.inf


def test_dual_youla_lft_reproduces_the_model_set():
    """F_u(M, Delta) of lft_blocks = T(P_Delta, Cs) with P_Delta = (N^ + D_c Delta)(D^ - N_c
    Delta)^-1 (13), per frequency, for a controller other than C_exp."""
    rng = np.random.default_rng(5)
    K = 3

    def cplx(*s):
        return rng.standard_normal(s) + 1j * rng.standard_normal(s)

    Ps = cplx(K, 3, 3)
    Cse = cplx(K, 3, 3)
    Cs = Cse + 0.3 * cplx(K, 3, 3)
    M = cr.lft_blocks(Ps, Cs, Cse)
    Nl, Dl, Nc, Dc = fm.controller_factors(Cse)
    ND = fm.model_factors(Ps, Nl, Dl)
    for k in range(K):
        Delta = 0.1 * cplx(3, 3)
        PD = (ND[k, :3] + Dc[k] @ Delta) @ np.linalg.inv(ND[k, 3:] - Nc[k] @ Delta)
        T = fm.T_of(PD[None], Cs[k][None])[0]
        assert np.max(np.abs(cr.fu(M[k], Delta) - T)) < 1e-10
    # at Cs = C_exp the LFT is affine: M11 = 0
    M0 = cr.lft_blocks(Ps, Cse, Cse)
    assert np.max(np.abs(M0[:, :3, :3])) < 1e-12


def test_crossovers_of_an_integrator_loop():
    f = np.logspace(-1, 2, 400)
    w = 2j * np.pi * f
    P = np.zeros((len(f), 3, 3), complex)
    C = np.zeros_like(P)
    for i, fc in enumerate((2.0, 3.0, 0.5)):
        P[:, i, i] = 2 * np.pi * fc / w
        C[:, i, i] = 1.0
    out = cr.crossovers(P, C, f)
    assert out == pytest.approx([2.0, 3.0, 0.5], rel=1e-3)
