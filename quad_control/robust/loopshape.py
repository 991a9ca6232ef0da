"""Glover-McFarlane loop shaping (normalised coprime-factor robust stabilisation) on the
shaped plant Ps = W2 P^ W1: the baseline robust design (J = 1 / b).

For Ps = (A, B, C, D) (continuous; here in the Tustin variable w), R = I + D^T D,
S = I + D D^T, A_r = A - B R^-1 D^T C (two Riccati equations, scipy's ``solve_continuous_are``
= SLICOT's Schur method):

    X:  A_r^T X + X A_r - X B R^-1 B^T X + C^T S^-1 C = 0
    Z:  A_r Z + Z A_r^T - Z C^T S^-1 C Z + B R^-1 B^T = 0
    gamma_opt = sqrt(1 + lambda_max(X Z)) = 1 / b_opt = min_Cs || T(Ps, Cs) ||_inf.

Central controller at gamma > gamma_opt, F = -R^-1 (D^T C + B^T X), L = (1 - gamma^2) I + X Z:
A_K = A + B F + gamma^2 L^-T Z C^T (C + D F), B_K = gamma^2 L^-T Z C^T, C_K = B^T X,
D_K = -D^T, for *positive* feedback: Cs = -K. At gamma = gamma_opt L is singular (the trap of
python-control's ``hinfsyn`` at gamma_opt, whose controller can destabilise): the design uses
``GAMMA_FACTOR`` = 1.1 gamma_opt. The rate controller is C = W1 Cs W2.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from quad_control.blocks import StateSpace

GAMMA_FACTOR = 1.1


def riccati(Ps: StateSpace) -> tuple[np.ndarray, np.ndarray]:
    """(X, Z) of the module docstring."""
    A, B, C, D = Ps.A, Ps.B, Ps.C, Ps.D
    m, p = B.shape[1], C.shape[0]
    R = np.eye(m) + D.T @ D
    S = np.eye(p) + D @ D.T
    Ri, Si = np.linalg.inv(R), np.linalg.inv(S)
    Ar = A - B @ Ri @ D.T @ C
    X = sla.solve_continuous_are(Ar, B, C.T @ Si @ C, R)
    Z = sla.solve_continuous_are(Ar.T, C.T, B @ Ri @ B.T, S)
    return 0.5 * (X + X.T), 0.5 * (Z + Z.T)


def gamma_opt(Ps: StateSpace) -> float:
    """min over stabilising Cs of || T(Ps, Cs) ||_inf (= 1 / b_opt)."""
    X, Z = riccati(Ps)
    return float(np.sqrt(1.0 + np.max(np.linalg.eigvals(X @ Z).real)))


def central(Ps: StateSpace, gamma: float | None = None,
            factor: float = GAMMA_FACTOR) -> tuple[StateSpace, float, float]:
    """(Cs, gamma, gamma_opt): the negative-feedback central controller at ``gamma``
    (default ``factor`` gamma_opt), in the time domain of ``Ps`` (continuous: w)."""
    A, B, C, D = Ps.A, Ps.B, Ps.C, Ps.D
    m = B.shape[1]
    X, Z = riccati(Ps)
    g_opt = float(np.sqrt(1.0 + np.max(np.linalg.eigvals(X @ Z).real)))
    g = factor * g_opt if gamma is None else float(gamma)
    if g <= g_opt * (1.0 + 1e-9):
        raise ValueError(f"gamma {g} must exceed gamma_opt {g_opt}")
    R = np.eye(m) + D.T @ D
    F = -np.linalg.solve(R, D.T @ C + B.T @ X)
    n = A.shape[0]
    L = (1.0 - g ** 2) * np.eye(n) + X @ Z
    LiT = np.linalg.inv(L.T)
    Bk = g ** 2 * LiT @ Z @ C.T
    Ak = A + B @ F + Bk @ (C + D @ F)
    Ck = B.T @ X
    Dk = -D.T
    return StateSpace(Ak, Bk, -Ck, -Dk, Ps.dt), g, g_opt
