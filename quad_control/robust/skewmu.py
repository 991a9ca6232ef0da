"""Skewed-mu D-K synthesis on the robust-control-relevant model set (paper 001, (25)-(28)).

Everything in the shaped domain (Ps = W2 P^ W1, Cs = W1^-1 C W2^-1) and in the Tustin variable
w of the rate-loop sample time (:mod:`quad_control.robust.lti`).

Generalised plant G (25) (``../notes`` section 3): inputs [v (3, from Delta); r2 (3); r1 (3);
u_c (3)], outputs [q (3, to Delta); y (3); u (3); e (3)], with (N_c, D_c), (N~, D~) the
normalised right / left coprime factors of Cs_exp (state space: the discrete Riccati equation
on Cs_exp(z), :func:`quad_control.ident.fit.ncf_right`, then z -> w):

    xi = u + N_c v,   u = u_c + r1,   y = Ps xi + D_c v,
    q = [N~ D~] [Ps xi; xi] (= D^^-1 xi),   e = r2 - y,    u_c = Cs e.

F_l(G, Cs) is the LFT M of :func:`quad_control.robust.criterion.lft_blocks` (checked in the
tests), the uncertainty v = Delta q, ||Delta|| <= gamma (the identified bound, fixed: skewed,
not standard, mu).

D-K: the D step computes the skewed-mu bound per frequency for the current controller
(:func:`quad_control.robust.criterion.skewed_mu`, scaling d(omega)) and fits sqrt(d) with a
stable minimum-phase SISO system of order ``d_order`` (SLICOT ``sb10yd``, flag 1); the K step
scales G to diag(D I, I, I) G diag(gamma D^-1 I, I / alpha, I) and bisects on alpha for the
smallest one at which the H-infinity problem at level 1 is solvable (SLICOT ``sb10fd``), then
takes the controller at ``K_FACTOR`` times that alpha (the central controller just above the
optimum, away from the singular one at gamma_opt). The iteration keeps the controller with the
lowest skewed-mu bound on the grid; it stops after ``iterations`` or when the bound improves by
less than 0.5 %.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from quad_control.blocks import StateSpace
from quad_control.ident import fit as fm
from quad_control.robust import criterion as cr
from quad_control.robust import lti

K_FACTOR = 1.05


# --------------------------------------------------------------------------- factors
def discrete_inverse(g: StateSpace) -> StateSpace:
    """g^-1 of a biproper g (D invertible; the same algebra in either time domain)."""
    A, B, C, D = g.A, g.B, g.C, g.D
    Di = np.linalg.inv(D)
    return StateSpace(A - B @ Di @ C, B @ Di, -Di @ C, Di, g.dt)


def cs_exp_discrete(prob) -> StateSpace:
    """Cs_exp(z) = W1^-1 C_exp W2^-1 (discrete, minimal: the W1^-1 zero at z = 1 cancels the
    PI integrator; W2^-1 puts a pole at z = -1)."""
    w1i = lti.c2d(prob.w1_inv_ss(), prob.dt)
    w2i = discrete_inverse(lti.c2d(prob.w2_ss(), prob.dt))
    return lti.minreal(lti.series(w1i, lti.series(prob.C_exp, w2i)), 1e-7)


def coprime_factors_w(prob) -> tuple[StateSpace, StateSpace]:
    """(right, left) in w: ``right`` = [N_c; D_c], the right factors stacked (outputs 0-2:
    N_c, 3-5: D_c; one shared state), and ``left`` = [N~ D~] (input [Ps xi; xi] order: N~ acts
    on the first 3)."""
    Cs = cs_exp_discrete(prob)
    N, M = fm.ncf_right(Cs)
    right = lti.d2c(StateSpace(N.A, N.B, np.vstack([N.C, M.C]), np.vstack([N.D, M.D]), N.dt))
    # left factors of Cs = right factors of Cs^T, transposed
    N2, M2 = fm.ncf_right(lti.transpose(Cs))
    left = lti.d2c(StateSpace(N2.A.T, np.hstack([N2.C.T, M2.C.T]), N2.B.T,
                              np.hstack([N2.D.T, M2.D.T]), N2.dt))
    return right, left


def shaped_plant_w(prob) -> StateSpace:
    """Ps(w) = W2 P^ W1."""
    return lti.series(prob.w2_ss(), lti.series(lti.d2c(prob.P_hat), prob.w1_ss()))


# --------------------------------------------------------------------------- G
def generalized_plant(prob, Ps: StateSpace | None = None) -> StateSpace:
    """G(w) of the module docstring (inputs 12, outputs 12; the last 3 of each are the
    controller's)."""
    Ps = shaped_plant_w(prob) if Ps is None else Ps
    right, left = coprime_factors_w(prob)
    m = Ps.D.shape[0]                     # channels: 3, or 1 for a single-axis problem
    Ar, Br, CN, DN, CM, DM = right.A, right.B, right.C[:m], right.D[:m], right.C[m:], right.D[m:]
    Al, Bl, Cl, Dl = left.A, left.B, left.C, left.D
    Ap, Bp, Cp, Dp = Ps.A, Ps.B, Ps.C, Ps.D
    nr, npl, nl = Ar.shape[0], Ap.shape[0], Al.shape[0]
    n = nr + npl + nl
    I3, Z3 = np.eye(m), np.zeros((m, m))
    sr, sp, sl = slice(0, nr), slice(nr, nr + npl), slice(nr + npl, n)

    def sig():
        return np.zeros((m, n)), np.zeros((m, 4 * m))

    Nv, Dv = sig(), sig()
    Nv[0][:, sr], Nv[1][:, 0:m] = CN, DN
    Dv[0][:, sr], Dv[1][:, 0:m] = CM, DM
    xi = (Nv[0].copy(), Nv[1] + np.hstack([Z3, Z3, I3, I3]))
    psxi = (np.zeros((m, n)), Dp @ xi[1])
    psxi[0][:, sp] = Cp
    psxi = (psxi[0] + Dp @ xi[0], psxi[1])
    y = (psxi[0] + Dv[0], psxi[1] + Dv[1])
    lin = (np.vstack([psxi[0], xi[0]]), np.vstack([psxi[1], xi[1]]))
    q = (Dl @ lin[0], Dl @ lin[1])
    q[0][:, sl] += Cl
    u = (np.zeros((m, n)), np.hstack([Z3, Z3, I3, I3]))
    e = (-y[0], -y[1] + np.hstack([Z3, I3, Z3, Z3]))
    A = np.zeros((n, n))
    B = np.zeros((n, 4 * m))
    A[sr, sr] = Ar
    B[sr, 0:m] = Br
    A[sp] += Bp @ xi[0]
    A[sp, sp] += Ap
    B[sp] += Bp @ xi[1]
    A[sl] += Bl @ lin[0]
    A[sl, sl] += Al
    B[sl] += Bl @ lin[1]
    C = np.vstack([q[0], y[0], u[0], e[0]])
    D = np.vstack([q[1], y[1], u[1], e[1]])
    return StateSpace(A, B, C, D, lti.common_dt(Ps, right, left))


def lower_lft(G: StateSpace, K: StateSpace, ny: int = 3, nu: int = 3) -> StateSpace:
    """F_l(G, K), u = K y (the last ``nu`` inputs / ``ny`` outputs of G)."""
    dt = lti.common_dt(G, K)
    A, B, C, D = G.A, G.B, G.C, G.D
    Ak, Bk, Ck, Dk = K.A, K.B, K.C, K.D
    B1, B2 = B[:, :-nu], B[:, -nu:]
    C1, C2 = C[:-ny], C[-ny:]
    D11, D12, D21, D22 = D[:-ny, :-nu], D[:-ny, -nu:], D[-ny:, :-nu], D[-ny:, -nu:]
    E = np.linalg.inv(np.eye(nu) - Dk @ D22)           # u = E (Ck xk + Dk (C2 x + D21 w))
    Ux, Uk, Uw = E @ Dk @ C2, E @ Ck, E @ Dk @ D21
    Yx, Yk, Yw = C2 + D22 @ Ux, D22 @ Uk, D21 + D22 @ Uw
    Acl = np.block([[A + B2 @ Ux, B2 @ Uk], [Bk @ Yx, Ak + Bk @ Yk]])
    Bcl = np.vstack([B1 + B2 @ Uw, Bk @ Yw])
    Ccl = np.hstack([C1 + D12 @ Ux, D12 @ Uk])
    Dcl = D11 + D12 @ Uw
    return StateSpace(Acl, Bcl, Ccl, Dcl, dt)


# --------------------------------------------------------------------------- D and K steps
def fit_scaling(w_rad_s: np.ndarray, mag: np.ndarray, order: int) -> StateSpace:
    """Stable minimum-phase SISO D(s) with |D(j w)| ~ mag (sb10yd, flag 1; continuous)."""
    from slycot import sb10yd  # optional heavy dependency: only the D-K iteration needs it

    if order == 0:
        g = float(np.exp(np.mean(np.log(mag))))
        return lti.ss([], [], [], [[g]])
    out = sb10yd(0, 1, len(w_rad_s), np.asarray(mag, float), np.zeros(len(mag)),
                 np.asarray(w_rad_s, float), order, 0.0)
    A, B, C, D = out[-4:]
    return lti.ss(A, B, C, D)


def scaled_plant(G: StateSpace, Dsc: StateSpace, gamma: float, alpha: float) -> StateSpace:
    """diag(D I3, I6, I3) G diag(gamma D^-1 I3, I6 / alpha, I3) (I1, I2, I1 for a single-axis
    G)."""
    m = G.D.shape[0] // 4
    Dd = lti.append(*([Dsc] * m))
    Di = lti.append(*([discrete_inverse(Dsc)] * m))   # the same algebra inverts a biproper ss
    n6 = np.eye(2 * m)
    left = lti.append(Dd, lti.ss([], [], [], np.eye(3 * m), G.dt))
    right = lti.append(lti.ss(Di.A, Di.B, gamma * Di.C, gamma * Di.D, Di.dt),
                       lti.ss([], [], [], n6 / alpha, G.dt), lti.ss([], [], [], np.eye(m), G.dt))
    return lti.series(left, lti.series(G, right))


def hinf_at(Gs: StateSpace, gamma: float = 1.0) -> StateSpace | None:
    """sb10fd controller at ``gamma`` (u = K y), or None when infeasible or the loop is
    unstable."""
    from slycot import sb10fd  # optional heavy dependency: only the D-K iteration needs it

    A, B, C, D = Gs.A, Gs.B, Gs.C, Gs.D
    n, m = A.shape[0], D.shape[0] // 4
    try:
        Ak, Bk, Ck, Dk, _rc = sb10fd(n, B.shape[1], C.shape[0], m, m, gamma, A, B, C, D)
    except Exception:  # slycot raises on infeasible gamma (info codes)
        return None
    K = lti.ss(Ak, Bk, Ck, Dk, Gs.dt)
    cl = lower_lft(Gs, K, m, m)
    if not lti.is_stable(cl.A, cl.dt):
        return None
    return K


@dataclass
class DKResult:
    Cs: StateSpace                # shaped controller (w domain)
    bound: float                  # skewed-mu bound on the grid (gamma static)
    history: list = field(default_factory=list)   # per iteration dict
    seconds: float = 0.0


def dk_iteration(prob, Cs0: StateSpace, iterations: int = 3, d_order: int = 2,
                 n_freq: int = 80, log: Callable[[str], None] | None = None) -> DKResult:
    """D-K from the shaped controller ``Cs0`` (w domain; usually the loop-shaping one)."""
    t0 = time.perf_counter()
    say = log or (lambda _m: None)
    G = generalized_plant(prob)
    m = G.D.shape[0] // 4                          # channels (3, or 1 for one axis)
    f = np.logspace(np.log10(0.02), np.log10(0.45 / prob.dt), n_freq)
    ww = np.abs(prob.w_of(f))                      # warped frequency in w [rad/s]
    gam = prob.gamma
    Cs = Cs0
    best = None
    hist = []
    for it in range(iterations + 1):
        M = lti.frf(lower_lft(G, Cs, m, m), 1j * ww)
        res = np.array([cr.skewed_mu(M[k], gam, m) for k in range(len(f))])
        bound = float(res[:, 0].max())
        cl = lower_lft(G, Cs, m, m)
        stable = lti.is_stable(cl.A, cl.dt)
        if not stable:
            bound = float("inf")
        entry = {"iteration": it, "bound": bound, "order": Cs.nstates,
                 "seconds": round(time.perf_counter() - t0, 2)}
        if best is None or bound < best.bound:
            prev = best.bound if best else None
            best = DKResult(Cs, bound)
            if prev is not None and prev - bound < 0.005 * prev:
                hist.append(entry)
                say(f"  D-K {it}: mu_s bound {bound:.4f}, controller order {entry['order']} "
                    f"({entry['seconds']:.1f} s): converged")
                break
        hist.append(entry)
        say(f"  D-K {it}: mu_s bound {bound:.4f}, controller order {entry['order']} "
            f"({entry['seconds']:.1f} s)")
        if it == iterations or not np.isfinite(bound):
            break
        d = np.where(np.isfinite(res[:, 1]) & (res[:, 1] > 0), res[:, 1], np.nan)
        d = np.exp(np.interp(np.log(ww), np.log(ww[np.isfinite(d)]),
                             np.log(d[np.isfinite(d)])))
        Dsc = fit_scaling(ww, np.sqrt(d), d_order)
        # K step: bisection on alpha (log), feasibility of the level-1 H-infinity problem
        lo, hi = 1.0, max(bound, 1.0) * 1.5
        while hinf_at(scaled_plant(G, Dsc, gam, hi)) is None and hi < 1e4:
            hi *= 2.0
        if hi >= 1e4:
            say("  K step: no feasible alpha; stopping")
            break
        for _ in range(14):
            mid = np.sqrt(lo * hi)
            if hinf_at(scaled_plant(G, Dsc, gam, mid)) is None:
                lo = mid
            else:
                hi = mid
            if hi / lo < 1.002:
                break
        K = hinf_at(scaled_plant(G, Dsc, gam, hi * K_FACTOR))
        if K is None:
            say("  K step: controller at the bisection's alpha failed; stopping")
            break
        say(f"  K step {it + 1}: alpha {hi:.4f} (scaled H-inf level 1 at {K_FACTOR} alpha)")
        Cs = K
    best.history = hist
    best.seconds = time.perf_counter() - t0
    return best
