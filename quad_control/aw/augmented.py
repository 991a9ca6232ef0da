"""Augmented system (19)-(23) of paper 000 used for the AW synthesis.

State xi (n_xi) = [x_p (16), x_c (n_c), x_aw (4), x_rm (16 + n_c), w (4)], n_c = 6 + n_r
(velocity PID and the rate controller's n_r states; 64 states with the rate PID):

    x_p+  = (A_p + B_p M D_cy C_py) x_p + B_p M C_c x_c + B_p M x_aw + B_p M D_cw w - B_p X phi
    x_c+  = B_cy C_py x_p + A_c x_c + B_cw w + D_bar X phi                (v_x = D_bar q_X)
    x_aw+ = B_aw X phi                                          (v_y = x_aw, one step late)
    x_rm+ = A_cl x_rm + B_cl w                                  (reference model (20))
    w+    = (1 - eps) w                                         (step filter (21))
    y_c   = D_cy C_py x_p + C_c x_c + x_aw + D_cw w             (D_yq = 0: no algebraic loop)
    z_e   = C_pz x_p - C_cl,z x_rm                              (23), D_zq = 0

The nonlinearity is the actuators' dead zone phi = T y_c - sat(T y_c) (n_a, one per actuator;
T the mixer's allocation about hover) and the filter sees q_X = X phi (18), the wrench the
saturation removed; M = X T (the identity for the X quad, where q_X = y_c - X sat(X^-1 y_c)).
The reference model is the unconstrained closed loop (plant + controller, u = M y_c, no AW):
what the loop does when nothing saturates, the behaviour the baseline was tuned for; z_e then
measures only the degradation caused by saturation, and z_e = 0 whenever nothing saturates.

B_phi = B_phi0 + (E_c D_bar + E_aw B_aw) X is affine in the AW matrices.

:func:`components` splits xi into the parts that the linear dynamics (A) leave uncoupled (the
saturation couples everything): the four subsystems for per-axis controllers, fewer when a
controller couples axes (paper 001's C_RP on the tiltquad couples roll, pitch and yaw).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from quad_control.aw.linearize import CHANNEL, INPUT, PLANT_IDX, SUBSYSTEMS, LinearModel

N_P, N_AW, N_W = 16, 4, 4


@dataclass(frozen=True)
class Layout:
    """Offsets of the parts of xi for a controller of ``n_c`` states."""

    n_c: int

    @property
    def c(self) -> slice:
        return slice(N_P, N_P + self.n_c)

    @property
    def aw(self) -> slice:
        return slice(N_P + self.n_c, N_P + self.n_c + N_AW)

    @property
    def rm(self) -> slice:
        o = N_P + self.n_c + N_AW
        return slice(o, o + N_P + self.n_c)

    @property
    def w(self) -> slice:
        o = 2 * (N_P + self.n_c) + N_AW
        return slice(o, o + N_W)

    @property
    def n(self) -> int:
        return 2 * (N_P + self.n_c) + N_AW + N_W


@dataclass
class Augmented:
    A: np.ndarray  # (n_xi, n_xi)
    Bphi0: np.ndarray  # (n_xi, n_a) rows of x_p: -B_p X
    Ec: np.ndarray  # (n_xi, n_c) rows of x_c
    Eaw: np.ndarray  # (n_xi, 4) rows of x_aw
    Cy: np.ndarray  # (4, n_xi) y_c
    Cz: np.ndarray  # (4, n_xi) z_e
    X: np.ndarray  # (4, n_a)
    T: np.ndarray  # (n_a, 4)
    bounds: np.ndarray  # (n_a,) symmetric actuator bounds about hover [N, rad]
    eps: float
    ts: float
    layout: Layout
    coords: str = "plain"  # 'plain': xi as (22); 'error': [x_p; x_c] replaced by e = . - x_rm
    #: the linear model's lower / upper actuator bounds about hover (asymmetric simulation)
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    #: A without the q channels, in plain coordinates (what :func:`components` reads)
    A_plain: np.ndarray | None = field(default=None, repr=False)

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def n_c(self) -> int:
        return self.layout.n_c

    @property
    def n_a(self) -> int:
        return self.X.shape[1]

    def Bphi(self, B_aw: np.ndarray, D_bar: np.ndarray) -> np.ndarray:
        """The input matrix of phi with the AW matrices (n_xi x n_a)."""
        return self.Bphi0 + (self.Ec @ D_bar + self.Eaw @ B_aw) @ self.X

    def vertex_state(self, r: np.ndarray) -> np.ndarray:
        """xi of a step of amplitude r = (x1, x2, x3, psi): everything zero but w = r."""
        xi = np.zeros(self.n)
        xi[self.layout.w] = r
        return xi


def build_augmented(model: LinearModel, eps: float = 0.002, coords: str = "error") -> Augmented:
    Acl, Bcl, Czcl, _ = model.closed_loop()
    lay = Layout(model.n_c)
    n = lay.n
    BpM = model.Bp @ model.M
    A = np.zeros((n, n))
    P, C, AW, RM, W = slice(0, N_P), lay.c, lay.aw, lay.rm, lay.w
    A[P, P] = model.Ap + BpM @ model.Dcy @ model.Cy
    A[P, C] = BpM @ model.Cc
    A[P, AW] = BpM
    A[P, W] = BpM @ model.Dcw
    A[C, P] = model.Bcy @ model.Cy
    A[C, C] = model.Ac
    A[C, W] = model.Bcw
    A[RM, RM] = Acl
    A[RM, W] = Bcl
    A[W, W] = (1.0 - eps) * np.eye(N_W)
    A_plain = A.copy()
    Bphi0 = np.zeros((n, model.n_a))
    Bphi0[P] = -model.Bp @ model.X
    Ec = np.zeros((n, model.n_c))
    Ec[C] = np.eye(model.n_c)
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
        k = N_P + model.n_c
        Tr = np.eye(n)
        Tr[0:k, RM] = -np.eye(k)
        Ti = np.linalg.inv(Tr)
        A, Bphi0, Ec, Eaw = Tr @ A @ Ti, Tr @ Bphi0, Tr @ Ec, Tr @ Eaw
        Cy, Cz = Cy @ Ti, Cz @ Ti
    return Augmented(A=A, Bphi0=Bphi0, Ec=Ec, Eaw=Eaw, Cy=Cy, Cz=Cz, X=model.X.copy(),
                     T=model.T.copy(), bounds=model.bounds, eps=eps, ts=model.ts, layout=lay,
                     coords=coords, lower=model.lower.copy(), upper=model.upper.copy(),
                     A_plain=A_plain)


def subsystem_seeds(name: str, layout: Layout) -> list[int]:
    """Indices in xi that belong to a subsystem by construction: its plant states (and their
    reference-model copies), its x_aw channel and its w channel."""
    p = PLANT_IDX[name]
    return (list(p) + [layout.aw.start + INPUT[name]] + [layout.rm.start + i for i in p]
            + [layout.w.start + CHANNEL[name]])


def components(aug: Augmented, rtol: float = 1e-12) -> list[tuple[str, list[int]]]:
    """The parts of xi that A (plain coordinates, without the saturation) does not couple,
    each named by the subsystems it contains (``"x2_roll+yaw"`` when a controller couples
    them), in the order of :data:`~quad_control.aw.linearize.SUBSYSTEMS`, each part's indices
    ascending. An entry counts as a coupling when |A_ij| > rtol max|A|."""
    A = aug.A_plain
    n = A.shape[0]
    adj = (np.abs(A) > rtol * np.abs(A).max())
    adj = adj | adj.T
    label = -np.ones(n, int)
    comp = 0
    for s in range(n):
        if label[s] >= 0:
            continue
        stack = [s]
        label[s] = comp
        while stack:
            i = stack.pop()
            for j in np.nonzero(adj[i] & (label < 0))[0]:
                label[j] = comp
                stack.append(int(j))
        comp += 1
    parts = []
    for name in SUBSYSTEMS:
        lab = set(label[subsystem_seeds(name, aug.layout)].tolist())
        if len(lab) != 1:
            raise ValueError(f"components: the states of subsystem {name} fall apart")
        parts.append((name, lab.pop()))
    out: dict[int, list[str]] = {}
    for name, lab in parts:
        out.setdefault(lab, []).append(name)
    if set(out) != set(range(comp)):
        # a part holds no subsystem's plant state (an uncoupled controller mode): give it to
        # the first subsystem's part (any part would do; it is only a block of Q)
        first = parts[0][1]
        for lab in range(comp):
            if lab not in out:
                label[label == lab] = first
    return [("+".join(names), sorted(np.nonzero(label == lab)[0].tolist()))
            for lab, names in out.items()]


def simulate(aug: Augmented, xi0: np.ndarray, n: int, B_aw=None, D_bar=None,
             symmetric: bool = True):
    """Saturated augmented loop (22) from xi0. Saturation in actuator space: symmetric bounds
    (the model of Theorem 1) or, if ``symmetric`` is False, the true bounds [lower, upper]
    about hover. Returns xi (n+1, n_xi), z_e (n, 4), q_X (n, 4)."""
    B_aw = np.zeros((4, 4)) if B_aw is None else B_aw
    D_bar = np.zeros((aug.n_c, 4)) if D_bar is None else D_bar
    Bphi = aug.Bphi(B_aw, D_bar)
    lo, hi = (-aug.bounds, aug.bounds) if symmetric else (aug.lower, aug.upper)
    xi = np.zeros((n + 1, aug.n))
    xi[0] = xi0
    ze = np.zeros((n, 4))
    qs = np.zeros((n, 4))
    for k in range(n):
        v = aug.T @ (aug.Cy @ xi[k])
        phi = v - np.clip(v, lo, hi)
        ze[k] = aug.Cz @ xi[k]
        qs[k] = aug.X @ phi
        xi[k + 1] = aug.A @ xi[k] + Bphi @ phi
    return xi, ze, qs
