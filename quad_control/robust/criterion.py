"""Paper 001's criterion (5), (10)-(12) and the worst case over the model set by skewed mu
((25)-(28)), evaluated on a frequency grid.

* J(P, C) = || W T(P, C) V ||_inf, T(P, C) = [P; I](I + C P)^-1 [C I], W = diag(W2, W1^-1),
  V = diag(W2^-1, W1): equal to || T(Ps, Cs) ||_inf with Ps = W2 P W1, Cs = W1^-1 C W2^-1
  (the shaped plant and controller; J = 1 / b(Ps, Cs), the Glover-McFarlane margin). The sup
  is taken on a dense grid (0.01 Hz to 0.98 Nyquist, 400 log points plus the identification
  grid); J = inf when the loop is unstable (closed-loop eigenvalues of the discrete loop).
* Crossovers: per axis the highest frequency where |P_ii C_ii| falls through 1 (Table 1).
* J_WC(P, C) over the robust-control-relevant set P(Delta) = (N^ + D_c Delta)(D^ - N_c Delta)^-1
  (13), (22), ||Delta(omega)|| <= gamma(omega) (the static gamma (39), or min(|W_gamma|, gamma)
  for (40), P_dyn within P_sta as the paper states): the
  LFT (23) for a new controller Cs (``../notes`` section 3, shaped domain, S = (I + Cs P^)^-1)

      M11 = D^^-1 S (N_c - Cs D_c)           M12 = D^^-1 S [Cs I]
      M21 = [D_c; -N_c] - [P^; I] S (Cs D_c - N_c)   M22 = T(P^, Cs)

  with (N_c, D_c), (N~, D~) the normalised coprime factors of C_exp, and per frequency the
  skewed-mu upper bound (26)-(27) with one full 3 x 3 uncertainty block of fixed size and a
  full performance block: alpha is an upper bound of sup_Delta sigma_max(F_u(M, Delta)) if some
  d > 0 gives M^H diag(d I, I) M <= diag(d / gamma^2 I, alpha^2 I). With
  Q = M^H diag(d, 1) M - diag(d / gamma^2, 0): alpha^2(d) = lambda_max(Q22 - Q21 Q11^-1 Q12)
  where Q11 < 0 (convex in d; minimised by a log scan and a bounded 1-D search).
"""

from __future__ import annotations

import numpy as np
import scipy.optimize as sopt

from quad_control.blocks import StateSpace
from quad_control.ident import fit as fm
from quad_control.robust import lti


def frf_z(sys: StateSpace, freq_hz) -> np.ndarray:
    """Discrete system on the unit circle at ``freq_hz`` (K, p, m), at its sample time."""
    if sys.isctime():
        raise ValueError("frf_z: a discrete system")
    return lti.frf(sys, np.exp(2j * np.pi * np.asarray(freq_hz, float) * sys.dt))


def shaped(prob, P, C, freq_hz):
    """(Ps, Cs) on the grid from the FRFs P, C (K, 3, 3)."""
    return fm.shape(prob.wts, prob.w_of(freq_hz), P, C)


def smax(X) -> np.ndarray:
    return np.linalg.norm(X, 2, axis=(-2, -1))


def loop_stable(P: StateSpace, C: StateSpace) -> tuple[bool, float]:
    """Discrete loop u = -C y: (stable, max |closed-loop eigenvalue|)."""
    if P.isctime():
        raise ValueError("loop_stable: a discrete loop")
    r = lti.spectral_abscissa(lti.feedback_A(P, C), P.dt)
    return r < 1.0 - 1e-9, r


def criterion(prob, P: StateSpace, C: StateSpace, freq_hz=None) -> dict:
    """J(P, C) (inf if unstable), the per-bin sigma_max of W T V and the crossovers [Hz]."""
    f = prob.dense_grid() if freq_hz is None else np.asarray(freq_hz, float)
    Pf, Cf = frf_z(P, f), frf_z(C, f)
    Ps, Cs = shaped(prob, Pf, Cf, f)
    per = smax(fm.T_of(Ps, Cs))
    stable, rad = loop_stable(P, C)
    return {"J": float(per.max()) if stable else float("inf"), "J_grid": float(per.max()),
            "per_bin": per, "freq_hz": f, "stable": stable, "cl_radius": rad,
            "crossovers_hz": crossovers(Pf, Cf, f), "f_peak_hz": float(f[np.argmax(per)])}


def crossovers(Pf, Cf, f) -> list[float]:
    """Per axis the highest frequency [Hz] where |P_ii C_ii| falls through 1 (log-interpolated);
    nan if it never does."""
    out = []
    lf = np.log(np.asarray(f, float))
    for i in range(Pf.shape[-1]):
        g = np.log(np.abs(Pf[:, i, i] * Cf[:, i, i]))
        idx = np.nonzero((g[:-1] >= 0.0) & (g[1:] < 0.0))[0]
        if idx.size == 0:
            out.append(float("nan"))
            continue
        k = idx[-1]
        t = g[k] / (g[k] - g[k + 1])
        out.append(float(np.exp(lf[k] + t * (lf[k + 1] - lf[k]))))
    return out


# --------------------------------------------------------------------------- worst case
def lft_blocks(Ps_hat, Cs, Cs_exp):
    """M (K, 9, 9) of the dual-Youla LFT (module docstring), rows [q (3); y, u (6)], columns
    [v (3); r2, r1 (6)], shaped domain ((K, 3, 3) for a single-axis problem)."""
    Nl, Dl, Nc, Dc = fm.controller_factors(Cs_exp)
    ND = fm.model_factors(Ps_hat, Nl, Dl)
    K, m = Ps_hat.shape[0], Ps_hat.shape[-1]
    I3 = np.eye(m)
    M = np.empty((K, 3 * m, 3 * m), complex)
    for k in range(K):
        P, C = Ps_hat[k], Cs[k]
        S = np.linalg.inv(I3 + C @ P)
        Dh_inv = np.linalg.inv(ND[k, m:])
        X = Nc[k] - C @ Dc[k]
        M[k, :m, :m] = Dh_inv @ S @ X
        M[k, :m, m:] = Dh_inv @ S @ np.hstack([C, I3])
        M[k, m:, :m] = np.vstack([Dc[k], -Nc[k]]) + np.vstack([P, I3]) @ S @ X
        M[k, m:, m:] = np.vstack([P, I3]) @ S @ np.hstack([C, I3])
    return M


def fu(M, Delta, nu: int = 3):
    """F_u(M, Delta) = M22 + M21 Delta (I - M11 Delta)^-1 M12 for one frequency."""
    M11, M12, M21, M22 = M[:nu, :nu], M[:nu, nu:], M[nu:, :nu], M[nu:, nu:]
    return M22 + M21 @ Delta @ np.linalg.solve(np.eye(nu) - M11 @ Delta, M12)


def _alpha2(M, g: float, d: float, nu: int):
    W = np.ones(M.shape[0])
    W[:nu] = d
    Q = M.conj().T @ (W[:, None] * M)
    Q[:nu, :nu] -= (d / g ** 2) * np.eye(nu)
    Q11, Q12, Q22 = Q[:nu, :nu], Q[:nu, nu:], Q[nu:, nu:]
    lam = np.linalg.eigvalsh(Q11)
    if lam.max() >= -1e-14 * max(1.0, d):
        return np.inf
    Sc = Q22 - Q12.conj().T @ np.linalg.solve(Q11, Q12)
    return float(np.linalg.eigvalsh(0.5 * (Sc + Sc.conj().T)).max())


def skewed_mu(M, gamma: float, nu: int = 3) -> tuple[float, float]:
    """Upper bound alpha of sup_{||Delta|| <= gamma} sigma_max(F_u(M, Delta)) for one
    frequency (module docstring), and its scaling d. inf if sigma_max(M11) gamma >= 1 (the set
    is not robustly stabilised at this frequency)."""
    g = float(gamma)
    if g <= 0.0:
        return float(np.linalg.norm(M[nu:, nu:], 2)), 0.0
    s11 = np.linalg.norm(M[:nu, :nu], 2)
    if s11 * g >= 1.0 - 1e-12:
        return float("inf"), float("nan")
    # scale: d ~ |M21|^2 / (1/g^2 - s11^2) is where Q11 turns negative
    base = (np.linalg.norm(M[nu:, :nu], 2) ** 2 + 1e-300) / (1.0 / g ** 2 - s11 ** 2)
    ld = np.log(base) + np.linspace(1e-6, 12.0, 19)
    vals = np.array([_alpha2(M, g, np.exp(x), nu) for x in ld])
    k = int(np.argmin(vals))
    lo, hi = ld[max(k - 1, 0)], ld[min(k + 1, len(ld) - 1)]
    r = sopt.minimize_scalar(lambda x: _alpha2(M, g, np.exp(x), nu), bounds=(lo, hi),
                             method="bounded", options={"xatol": 1e-5})
    best = min((float(r.fun), float(np.exp(r.x))), (float(vals[k]), float(np.exp(ld[k]))))
    return float(np.sqrt(max(best[0], 0.0))), best[1]


def worst_case(prob, C: StateSpace, freq_hz=None, dynamic: bool = True) -> dict:
    """J_WC of controller C over P_dyn (``dynamic``: ||Delta(omega)|| <= min(|W_gamma|, gamma),
    the paper's P_dyn within P_sta: the order-2 overbound is fitted on the identification grid
    and grows without meaning below its first bin) or P_sta (||Delta|| <= gamma), with the
    per-bin bound and d scales."""
    f = prob.dense_grid() if freq_hz is None else np.asarray(freq_hz, float)
    Ph, Cf = frf_z(prob.P_hat, f), frf_z(C, f)
    Ce = frf_z(prob.C_exp, f)
    Ps, Cs = shaped(prob, Ph, Cf, f)
    _, Cse = shaped(prob, Ph, Ce, f)
    M = lft_blocks(Ps, Cs, Cse)
    g = np.minimum(prob.w_gamma_mag(f), prob.gamma) if dynamic else np.full(len(f), prob.gamma)
    nu = Ps.shape[-1]
    out = np.array([skewed_mu(M[k], g[k], nu) for k in range(len(f))])
    stable, _ = loop_stable(prob.P_hat, C)
    J = float(out[:, 0].max()) if stable else float("inf")
    return {"J_WC": J, "per_bin": out[:, 0], "d": out[:, 1], "freq_hz": f, "gamma": g,
            "M": M}
