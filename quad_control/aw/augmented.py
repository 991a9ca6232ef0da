"""Augmented system (19)-(23) of paper 000 used for the AW synthesis.

State xi (64) = [x_p (16), x_c (12), x_aw (4), x_rm (28), w (4)]:

    x_p+  = (A_p + B_p D_cy C_py) x_p + B_p C_c x_c + B_p x_aw + B_p D_cw w - B_p q
    x_c+  = B_cy C_py x_p + A_c x_c + B_cw w + D_bar q            (v_x = D_bar q)
    x_aw+ = B_aw q                                                (v_y = x_aw, one step late)
    x_rm+ = A_cl x_rm + B_cl w                                    (reference model (20))
    w+    = (1 - eps) w                                           (step filter (21))
    y_c   = D_cy C_py x_p + C_c x_c + x_aw + D_cw w               (D_yq = 0: no algebraic loop)
    z_e   = C_pz x_p - C_cl,z x_rm                                (23), D_zq = 0

q = y_c - X sat(X^-1 y_c) (18). The applied input is u = y_c - q. The reference model is the
unconstrained closed loop (plant + controller, u = y_c, no AW): it is what the loop does when no
rotor saturates, which is the behaviour the baseline was tuned for; z_e then measures only the
degradation caused by saturation, and z_e = 0 whenever nothing saturates.

B_q = B_q0 + E_c D_bar + E_aw B_aw is affine in the AW matrices.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quad_control.aw.linearize import CHANNEL, CTRL_IDX, INPUT, PLANT_IDX, LinearModel

N_P, N_C, N_AW, N_W = 16, 12, 4, 4
OFF_C = N_P
OFF_AW = N_P + N_C
OFF_RM = OFF_AW + N_AW
OFF_W = OFF_RM + N_P + N_C
N_XI = OFF_W + N_W


@dataclass
class Augmented:
    A: np.ndarray  # (n_xi, n_xi)
    Bq0: np.ndarray  # (n_xi, 4)
    Ec: np.ndarray  # (n_xi, 12) rows of x_c
    Eaw: np.ndarray  # (n_xi, 4) rows of x_aw
    Cy: np.ndarray  # (4, n_xi)
    Cz: np.ndarray  # (4, n_xi) z_e
    X: np.ndarray
    bounds: np.ndarray  # (4,) symmetric motor bounds [N]
    eps: float
    ts: float
    coords: str = "plain"  # 'plain': xi as (22); 'error': [x_p; x_c] replaced by e = . - x_rm

    @property
    def n(self) -> int:
        return self.A.shape[0]

    def Bq(self, B_aw: np.ndarray, D_bar: np.ndarray) -> np.ndarray:
        return self.Bq0 + self.Ec @ D_bar + self.Eaw @ B_aw

    def vertex_state(self, r: np.ndarray) -> np.ndarray:
        """xi of a step of amplitude r = (x1, x2, x3, psi): everything zero but w = r."""
        xi = np.zeros(self.n)
        xi[OFF_W:OFF_W + 4] = r
        return xi


def build_augmented(model: LinearModel, eps: float = 0.002, coords: str = "error") -> Augmented:
    Acl, Bcl, Czcl, _ = model.closed_loop()
    n = N_XI
    A = np.zeros((n, n))
    P, C, AW, RM, W = (slice(0, N_P), slice(OFF_C, OFF_AW), slice(OFF_AW, OFF_RM),
                       slice(OFF_RM, OFF_W), slice(OFF_W, n))
    A[P, P] = model.Ap + model.Bp @ model.Dcy @ model.Cy
    A[P, C] = model.Bp @ model.Cc
    A[P, AW] = model.Bp
    A[P, W] = model.Bp @ model.Dcw
    A[C, P] = model.Bcy @ model.Cy
    A[C, C] = model.Ac
    A[C, W] = model.Bcw
    A[RM, RM] = Acl
    A[RM, W] = Bcl
    A[W, W] = (1.0 - eps) * np.eye(N_W)
    Bq0 = np.zeros((n, 4))
    Bq0[P] = -model.Bp
    Ec = np.zeros((n, N_C))
    Ec[C] = np.eye(N_C)
    Eaw = np.zeros((n, N_AW))
    Eaw[AW] = np.eye(N_AW)
    Cy = np.zeros((4, n))
    Cy[:, P] = model.Dcy @ model.Cy
    Cy[:, C] = model.Cc
    Cy[:, AW] = np.eye(4)
    Cy[:, W] = model.Dcw
    Cz = np.zeros((4, n))
    Cz[:, P] = model.Cz
    Cz[:, RM] = -Czcl
    if coords == "error":
        # xi' = T xi with e = [x_p; x_c] - x_rm in place of [x_p; x_c]: z_e = C_pz e only,
        # the reference model and w form an autonomous stable part. Same LMI up to congruence.
        T = np.eye(n)
        T[0:OFF_AW, OFF_RM:OFF_W] = -np.eye(OFF_AW)
        Ti = np.linalg.inv(T)
        A, Bq0, Ec, Eaw = T @ A @ Ti, T @ Bq0, T @ Ec, T @ Eaw
        Cy, Cz = Cy @ Ti, Cz @ Ti
    return Augmented(A=A, Bq0=Bq0, Ec=Ec, Eaw=Eaw, Cy=Cy, Cz=Cz, X=model.X.copy(),
                     bounds=model.bounds, eps=eps, ts=model.ts, coords=coords)


def subsystem_index(name: str) -> list[int]:
    """Indices in xi of one decoupled subsystem (plant, controller, x_aw, reference model, w)."""
    p = PLANT_IDX[name]
    c = CTRL_IDX[name]
    return (list(p) + [OFF_C + i for i in c] + [OFF_AW + INPUT[name]]
            + [OFF_RM + i for i in p] + [OFF_RM + N_P + i for i in c] + [OFF_W + CHANNEL[name]])


def simulate(aug: Augmented, xi0: np.ndarray, n: int, B_aw=None, D_bar=None,
             symmetric: bool = True, hover=None, thrust_max=None):
    """Saturated augmented loop (22) from xi0. Saturation in motor space: symmetric bounds
    (the model of Theorem 1) or, if ``symmetric`` is False, [-hover, T_max - hover].
    Returns xi (n+1, n_xi), z_e (n, 4), q (n, 4)."""
    B_aw = np.zeros((4, 4)) if B_aw is None else B_aw
    D_bar = np.zeros((12, 4)) if D_bar is None else D_bar
    Bq = aug.Bq(B_aw, D_bar)
    Xinv = np.linalg.inv(aug.X)
    if symmetric:
        lo, hi = -aug.bounds, aug.bounds
    else:
        lo, hi = -np.asarray(hover), np.asarray(thrust_max) - np.asarray(hover)
    xi = np.zeros((n + 1, aug.n))
    xi[0] = xi0
    ze = np.zeros((n, 4))
    qs = np.zeros((n, 4))
    for k in range(n):
        yc = aug.Cy @ xi[k]
        q = yc - aug.X @ np.clip(Xinv @ yc, lo, hi)
        ze[k] = aug.Cz @ xi[k]
        qs[k] = q
        xi[k + 1] = aug.A @ xi[k] + Bq @ q
    return xi, ze, qs
