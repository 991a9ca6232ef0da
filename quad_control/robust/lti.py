"""Small state-space helpers for the robust rate design (numpy / scipy; python-control only
for the order reduction).

Systems are plain tuples ``(A, B, C, D)`` (numpy arrays); ``dt`` is passed separately
(``None`` = continuous). The design runs in the *Tustin variable* w = (2 / dt) (z - 1) / (z + 1)
of the rate-loop sample time dt: the identified model and the loop-shaping weights are
rational in w (``quad_control.ident.fit``), so a controller designed in w and mapped back by
the bilinear map has exactly the frequency response that was designed, on the warped axis
(w = j (2 / dt) tan(omega dt / 2)). :func:`d2c` and :func:`c2d` are that exact pair.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

Sys = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def ss(A, B, C, D) -> Sys:
    """Validated (A, B, C, D) as float 2-D arrays."""
    D = np.atleast_2d(np.asarray(D, float))
    n = np.asarray(A).size and np.atleast_2d(np.asarray(A, float)).shape[0]
    A = np.atleast_2d(np.asarray(A, float)).reshape(n, n)
    B = np.asarray(B, float).reshape(n, D.shape[1])
    C = np.asarray(C, float).reshape(D.shape[0], n)
    return A, B, C, D


def c2d(sys: Sys, dt: float) -> Sys:
    """Bilinear (Tustin) map w -> z at dt (scipy's ``cont2discrete(..., 'bilinear')``)."""
    A, B, C, D = sys
    n = A.shape[0]
    if n == 0:
        return sys
    ima = np.eye(n) - 0.5 * dt * A
    Ad = np.linalg.solve(ima, np.eye(n) + 0.5 * dt * A)
    Bd = np.linalg.solve(ima, dt * B)
    Cd = np.linalg.solve(ima.T, C.T).T
    Dd = D + 0.5 * C @ Bd
    return Ad, Bd, Cd, Dd


def d2c(sys: Sys, dt: float) -> Sys:
    """Inverse of :func:`c2d` (z -> w); needs no eigenvalue of A at z = -1."""
    Ad, Bd, Cd, Dd = sys
    n = Ad.shape[0]
    if n == 0:
        return sys
    h = 0.5 * dt
    Ac = np.linalg.solve((Ad + np.eye(n)).T, (Ad - np.eye(n)).T).T / h
    ima = np.eye(n) - h * Ac
    Bc = ima @ Bd / dt
    Cc = Cd @ ima
    Dc = Dd - 0.5 * Cc @ Bd
    return Ac, Bc, Cc, Dc


def series(g2: Sys, g1: Sys) -> Sys:
    """g2 * g1 (g1 first)."""
    A1, B1, C1, D1 = g1
    A2, B2, C2, D2 = g2
    n1, n2 = A1.shape[0], A2.shape[0]
    A = np.block([[A1, np.zeros((n1, n2))], [B2 @ C1, A2]])
    B = np.vstack([B1, B2 @ D1])
    C = np.hstack([D2 @ C1, C2])
    return A, B, C, D2 @ D1


def append(*gs: Sys) -> Sys:
    """Block-diagonal system diag(g_1, g_2, ...)."""
    A = sla.block_diag(*[g[0] for g in gs])
    B = sla.block_diag(*[g[1] for g in gs])
    C = sla.block_diag(*[g[2] for g in gs])
    D = sla.block_diag(*[g[3] for g in gs])
    return A, B, C, D


def neg(g: Sys) -> Sys:
    return g[0], g[1], -g[2], -g[3]


def frf(sys: Sys, s: np.ndarray) -> np.ndarray:
    """G(s_k) (K, p, m) at the complex points ``s`` (z for a discrete system, w or s else)."""
    A, B, C, D = sys
    n = A.shape[0]
    out = np.empty((len(s), D.shape[0], D.shape[1]), complex)
    if n == 0:
        out[:] = D
        return out
    # Hessenberg form once: each point costs a triangular-ish solve
    H, Q = sla.hessenberg(A, calc_q=True)
    Bh, Ch = Q.T @ B, C @ Q
    eye = np.eye(n)
    for k, sk in enumerate(s):
        out[k] = Ch @ np.linalg.solve(sk * eye - H, Bh) + D
    return out


def feedback_A(P: Sys, K: Sys) -> np.ndarray:
    """State matrix of the loop u = -K y, y = P u (negative feedback, same time domain)."""
    Ap, Bp, Cp, Dp = P
    Ak, Bk, Ck, Dk = K
    m = Bp.shape[1]
    E = np.linalg.inv(np.eye(m) + Dk @ Dp)          # u = E (Ck xk - Dk Cp xp)
    Uxp, Uxk = -E @ Dk @ Cp, E @ Ck
    Yxp, Yxk = Cp + Dp @ Uxp, Dp @ Uxk              # y
    return np.block([[Ap + Bp @ Uxp, Bp @ Uxk], [-Bk @ Yxp, Ak - Bk @ Yxk]])


def spectral_abscissa(A: np.ndarray, dt: float | None) -> float:
    """max Re(eig) (continuous) or max |eig| (discrete); -inf / 0 for no states."""
    if A.shape[0] == 0:
        return 0.0 if dt else -np.inf
    ev = np.linalg.eigvals(A)
    return float(np.max(np.abs(ev)) if dt else np.max(ev.real))


def is_stable(A: np.ndarray, dt: float | None, margin: float = 1e-9) -> bool:
    r = spectral_abscissa(A, dt)
    return r < 1.0 - margin if dt else r < -margin


def minreal(sys: Sys, tol: float = 1e-9) -> Sys:
    """Controllable and observable part (python-control ``minreal``, slycot tb01pd)."""
    import control

    A, B, C, D = sys
    if A.shape[0] == 0:
        return sys
    r = control.ss(A, B, C, D).minreal(tol)
    return ss(r.A, r.B, r.C, r.D)


def balred(sys: Sys, order: int) -> Sys:
    """Balanced truncation to ``order`` states (python-control, slycot ab09md: the unstable
    part is kept whole)."""
    import control

    A, B, C, D = sys
    r = control.balred(control.ss(A, B, C, D), order)
    return ss(r.A, r.B, r.C, r.D)
