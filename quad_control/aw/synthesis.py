"""LMI synthesis of the AW filter (17): Theorem 1 / problem (28) of paper 000.

See ``docs/aw_derivation.md`` for the derivation. The sector condition is written on the
actuators' dead zone phi (n_a, :mod:`~quad_control.aw.augmented`) with a diagonal multiplier
U > 0; the filter sees q_X = X phi. In the scaled coordinates of the augmented system, with
Y = G~ Q and the AW matrices through B^, D^:

    [ -Q          *          *        *  ]
    [ C_v Q - Y   -2 U         *        *  ]
    [ W C_z Q      0        -gamma I   *  ]   < 0           (C_v = T C_y; D_zq = 0 here)
    [ A Q      B_phi0 U + E_c D^ + E_aw B^   0   -Q ]

    [ 1  Y_i ; Y_i^T  Q ] >= 0 (each actuator, bounds scaled to 1),
    [ Q  xi_h ; xi_h^T  1 ] >= 0 (each vertex),

minimise gamma. Four actuators (X square, the X quad): U free, B^ = B_aw X U, D^ = D_bar X U
free, B_aw = B^ (X U)^-1, D_bar = D^ (X U)^-1 (paper (25)-(26) up to the congruence by X).
More actuators than channels (the tiltquad's four rotors and two servos): U = sigma Lambda
with Lambda fixed (``sector_weights``, default I in the scaled coordinates), B^ = Mh X Lambda,
D^ = Nh X Lambda with Mh, Nh free: linear again, B_aw = Mh / sigma, D_bar = Nh / sigma.
The zero block of D_aw (the v_y rows) is structural: v_y = x_aw only.

Structure option ``"block"``: Q block-diagonal over the parts of xi that the linear dynamics
leave uncoupled (:func:`~quad_control.aw.augmented.components`: the four subsystems altitude,
x2-roll, x1-pitch, yaw with per-axis controllers, 12 + 20 + 20 + 12 states with the rate PID;
fewer, larger blocks when the rate controller couples axes); ``"full"``: Q full.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass, field
from unittest import mock

import numpy as np

from quad_control.aw.augmented import N_P, Augmented, components
from quad_control.aw.linearize import INPUT, SUBSYSTEMS

PI6 = float(np.pi / 6)
#: the paper's eight vertices (x1, x2, x3, psi) [m, m, m, rad]
PAPER_VERTICES = np.array(
    [[sx * 4.0, 0.0, 2.0, sy * PI6] for sx in (1, -1) for sy in (1, -1)]
    + [[0.0, sx * 4.0, 2.0, sy * PI6] for sx in (1, -1) for sy in (1, -1)]
)


class SynthesisError(RuntimeError):
    """The LMI problem is infeasible or the solver failed."""


@dataclass
class SynthesisResult:
    B_aw: np.ndarray  # (4, 4)
    D_bar: np.ndarray  # (n_c, 4)
    gamma: float
    Q: np.ndarray  # (n_xi, n_xi) in the unscaled coordinates of the augmented system
    status: str
    solve_time: float
    structure: str
    weights: np.ndarray
    vertices: np.ndarray
    check: dict = field(default_factory=dict)
    Q_scaled: np.ndarray | None = None  # Q in the scaled coordinates xi = S xi~ (Q = S Q~ S)
    scale: np.ndarray | None = None  # diag(S) (n_xi,)

    @property
    def D_aw(self) -> np.ndarray:
        return np.vstack([self.D_bar, np.zeros((4, 4))])

    @property
    def n_c(self) -> int:
        return self.D_bar.shape[0]


def state_scaling(aug: Augmented, vertices: np.ndarray, n: int = 2500) -> tuple[np.ndarray,
                                                                                   np.ndarray]:
    """Diagonal scalings S (states) and Sigma (y_c / q channels).

    S_i = peak |xi_i| of the unconstrained augmented loop over the vertex steps; x_aw and
    Sigma use the largest y_c excess the actuators can cause, sum_i |X_ji| u_i.
    """
    peak = np.zeros(aug.n)
    for r in vertices:
        xi = aug.vertex_state(r)
        for _ in range(n):
            peak = np.maximum(peak, np.abs(xi))
            xi = aug.A @ xi
    lay = aug.layout
    sig = np.abs(aug.X) @ aug.bounds
    peak[lay.aw] = sig
    if aug.coords == "error":  # e = x - x_rm is zero without saturation: use x_rm's peaks
        peak[:lay.aw.start] = peak[lay.rm]
    floor = 1e-9 * max(peak.max(), 1.0)
    return np.maximum(peak, floor), sig


#: gamma_scale values tried in turn when none is given (delta form); the solve is retried when
#: Clarabel stops with NumericalError. The LMI's infimum is not attained (gamma keeps falling
#: while the largest eigenvalue of Q grows), so where the solver stops, and the gamma it
#: returns, depend on this scaling: for W = diag(1,1,1,0), gamma_scale 1 stops at gamma = 163,
#: 5 at 323 and 1e3 at 2092 (same tolerances, with equilibration), each a valid certificate.
#: gamma_scale 1 keeps the objective of order one in the scaled coordinates and gave the lowest
#: gamma for all three shipped weightings (README, "Synthesis time").
GAMMA_SCALES = (1.0, 10.0, 1e2, 1e3)

#: Clarabel settings. Stopping tolerances: relative duality gap 1e-4; the returned point is
#: checked in numpy anyway (the LMI's largest eigenvalue must be negative), so a looser gap
#: costs only optimality of gamma, and far less than the stopping point itself does (see
#: above). No Ruiz equilibration: :func:`state_scaling` has already normalised the states and
#: channels; equilibrating again made every shipped solve slower (30.6 vs 27.6 s for
#: W = diag(1,1,1,0)) and stop at a higher gamma (163 vs 119). One thread: on this 2-core
#: machine faer's two-thread factorisation was slower (30.3 vs 23.8 s for the same 36
#: iterations, gamma 118.6 vs 117.8), and the other core stays free.
SOLVER_OPTS = {"chordal_decomposition_merge_method": "none", "tol_gap_abs": 1e-5,
               "tol_gap_rel": 1e-4, "equilibrate_enable": False, "max_threads": 1}


def synthesize(aug: Augmented, weights, vertices=PAPER_VERTICES, structure: str = "block",
               margin: float = 1e-7, gamma_scale: float | None = None, scale_vertices=None,
               verbose: bool = False, progress=None,
               solver_opts: dict | None = None, form: str = "delta",
               no_aw: bool = False, inject: str = "pos,att",
               vertex_split: str = "exact", solver: str = "CLARABEL",
               sector_weights=None) -> SynthesisResult:
    """Solve (28). Raises :class:`SynthesisError` when infeasible (nothing is returned).

    ``vertex_split``: with Q block-diagonal a vertex condition [[Q, xi_h], [xi_h^T, 1]] >= 0 is
    exactly sum_b xi_h,b^T Q_b^-1 xi_h,b <= 1; ``"exact"`` (default) imposes that with one
    epigraph variable per block, ``"equal"`` (the earlier attempt) gives each block a fixed
    share 1/n_blocks, which is sufficient but conservative (position design: gamma 1.42e5 vs
    3.10e4, and a much worse filter).

    Without ``gamma_scale`` the solve is retried with each of :data:`GAMMA_SCALES` (delta form)
    until one succeeds; ``solve_time`` is the sum over the attempts.

    ``sector_weights``: Lambda (n_a,) of the sector multiplier U = sigma Lambda, in the
    scaled coordinates (actuator bounds 1); used when there are more actuators than channels
    (default ones), or to impose that form on four.

    ``solver``: a cvxpy solver name. :data:`SOLVER_OPTS` apply to Clarabel (the default) only;
    ``solver_opts`` are passed on. CVXOPT (``pip install cvxopt``) is there for a full Q, where
    Clarabel's dense cone blocks need hours (:mod:`quad_control.bench.aw_structure`)."""
    say = progress or (lambda msg: None)
    scales = ([gamma_scale] if gamma_scale is not None
              else list(GAMMA_SCALES) if form == "delta" else [1.0])
    spent = 0.0
    errors = []
    for i, gs in enumerate(scales):
        t0 = time.perf_counter()
        try:
            res = _synthesize_once(aug, weights, vertices, structure, margin, gs, scale_vertices,
                                   verbose, say, solver_opts, form, no_aw, inject,
                                   vertex_split, solver, sector_weights)
        except SynthesisError as exc:
            spent += time.perf_counter() - t0
            errors.append(f"gamma_scale {gs:g}: {exc}")
            if i + 1 < len(scales):
                say(f"attempt with gamma_scale {gs:g} failed ({exc}); retrying")
            continue
        res.solve_time += spent
        res.check["gamma_scale"] = gs
        res.check["attempts"] = i + 1
        return res
    raise SynthesisError("; ".join(errors))


@contextlib.contextmanager
def _stopped_is_inaccurate(solver: str):
    """CVXOPT stops with status ``unknown`` when its KKT system turns singular (after about
    40 iterations on these problems) and returns its last iterate: take it as an inaccurate
    point, which the numpy check of the LMI then certifies or refuses."""
    if solver != "CVXOPT":
        yield
        return
    from cvxpy.reductions.solvers.conic_solvers.cvxopt_conif import CVXOPT
    from cvxpy.settings import OPTIMAL_INACCURATE
    with mock.patch.dict(CVXOPT.STATUS_MAP, {"unknown": OPTIMAL_INACCURATE}):
        yield


def q_blocks(structure: str, aug: Augmented) -> list[list[int]]:
    """State indices of each diagonal block of Q.

    ``"block"``: one block per part of xi that the linear dynamics leave uncoupled
    (:func:`~quad_control.aw.augmented.components`; the four subsystems with per-axis
    controllers, the shipped structure); ``"full"``: one block, a full Q; or subsystem names
    (:data:`~quad_control.aw.linearize.SUBSYSTEMS`) joined by ``+`` within a block and ``/``
    between blocks, each subsystem exactly once, e.g. ``"altitude/x2_roll+x1_pitch/yaw"`` (one
    full block for the two lateral subsystems). Subsystems that the controller couples must
    share a block."""
    if structure == "block":
        return [idx for _, idx in components(aug)]
    text = {"full": "+".join(SUBSYSTEMS)}.get(structure, structure)
    groups = [[p.strip() for p in g.split("+")] for g in str(text).split("/")]
    names = [p for g in groups for p in g]
    if sorted(names) != sorted(SUBSYSTEMS):
        raise ValueError(f"structure: {structure!r}, allowed 'block', 'full' or the subsystems "
                         f"{', '.join(SUBSYSTEMS)} each once, joined by '+' (same block) and "
                         "'/' (next block)")
    group_of = {p: k for k, g in enumerate(groups) for p in g}
    blocks: list[list[int]] = [[] for _ in groups]
    for name, idx in components(aug):
        ks = {group_of[p] for p in name.split("+")}
        if len(ks) != 1:
            hint = "/".join("+".join(g) for g in _merge(groups, name))
            raise ValueError(f"structure: {structure!r} separates {name.replace('+', ' and ')}, "
                             "which the loop couples; put them in one block (joined by '+'), "
                             f"e.g. --structure {hint}")
        blocks[ks.pop()].extend(idx)
    return [sorted(b) for b in blocks if b]


def _merge(groups: list[list[str]], name: str) -> list[list[str]]:
    """``groups`` with the groups of the coupled subsystems in ``name`` merged (a suggestion)."""
    members = set(name.split("+"))
    merged = [p for g in groups if members & set(g) for p in g]
    rest = [g for g in groups if not members & set(g)]
    return [merged, *rest]


def _vx_rows(inject: str, n_c: int) -> list[int]:
    """Controller-state rows of D_bar that are free: 'pos' = velocity PID (v_x,pos, rows 0-5),
    'att' = the rate controller (v_x,att, rows 6 .. n_c - 1); 'none' = v_x = 0 (only
    v_y = x_aw)."""
    parts = {p.strip() for p in str(inject).split(",") if p.strip()}
    if not parts <= {"pos", "att", "none"}:
        raise ValueError(f"inject: {inject!r}, allowed a comma list of 'pos', 'att' or 'none'")
    return ([*range(0, 6)] if "pos" in parts else []) + ([*range(6, n_c)] if "att" in parts
                                                          else [])


def _synthesize_once(aug, weights, vertices, structure, margin, gamma_scale, scale_vertices,
                     verbose, say, solver_opts, form, no_aw, inject,
                     vertex_split="equal", solver="CLARABEL",
                     sector_weights=None) -> SynthesisResult:
    import cvxpy as cp
    w = np.asarray(weights, float)
    vertices = np.atleast_2d(np.asarray(vertices, float))
    if w.shape != (4,) or (w < 0).any() or not (w > 0).any():
        raise ValueError(f"weights: {w.tolist()}, need four values >= 0, not all zero")
    n, nc, na = aug.n, aug.n_c, aug.n_a
    lay = aug.layout
    say("scaling the augmented system")
    s, sig = state_scaling(aug, PAPER_VERTICES if scale_vertices is None else scale_vertices)
    ub = aug.bounds
    blocks = q_blocks(structure, aug)
    perm = np.concatenate(blocks)
    sizes = [len(b) for b in blocks]
    S = s[perm]
    # scaled coordinates: xi = S xi~, phi = ub phi~ (actuator bounds 1), q_X = sig q~
    A = aug.A[np.ix_(perm, perm)] * (1.0 / S)[:, None] * S[None, :]
    Bphi0 = aug.Bphi0[perm] / S[:, None] * ub[None, :]
    sc = s[lay.c]
    Ec = aug.Ec[perm] / S[:, None] * sc[None, :]
    Eaw = aug.Eaw[perm] / S[:, None] * s[lay.aw][None, :]
    Cv = (aug.T @ aug.Cy)[:, perm] / ub[:, None] * S[None, :]
    Cz = aug.Cz[:, perm] * S[None, :]
    Xs = aug.X * ub[None, :] / sig[:, None]  # q~ = Xs phi~
    square = na == 4 and sector_weights is None
    rows = np.nonzero(w > 0)[0]
    WCz = (w[:, None] * Cz)[rows]
    nz = len(rows)
    say(f"building the LMI: n_xi = {n} (controller {nc} states, {na} actuators), Q {structure} "
        f"{sizes}, {len(vertices)} vertices, W = diag({', '.join(f'{x:g}' for x in w)})")

    qb = [cp.Variable((k, k), symmetric=True) for k in sizes]
    if len(qb) == 1:
        Q = qb[0]
    else:
        grid = []
        for i, ki in enumerate(sizes):
            grid.append([qb[i] if i == j else np.zeros((ki, kj)) for j, kj in enumerate(sizes)])
        Q = cp.bmat(grid)
    Y = cp.Variable((na, n))
    free = _vx_rows(inject, nc)

    def rows_of(k):  # an nc x k variable with structural zeros outside the free rows
        if len(free) == nc:
            return cp.Variable((nc, k))
        if free:
            sel = np.zeros((nc, len(free)))
            sel[free, np.arange(len(free))] = 1.0
            return sel @ cp.Variable((len(free), k))
        return cp.Constant(np.zeros((nc, k)))

    if square:  # U free; B^ = B~ Xs U, D^ = D~ Xs U free (Xs U invertible)
        u = cp.Variable(na)
        U = cp.diag(u)
        Bh, Dh = cp.Variable((4, na)), rows_of(na)
        pos = [u >= 1e-6]
    else:  # U = sigma Lambda; B^ = Mh Xs Lambda, D^ = Nh Xs Lambda
        lam = np.ones(na) if sector_weights is None else np.asarray(sector_weights, float)
        if lam.shape != (na,) or not np.all(lam > 0):
            raise ValueError(f"sector_weights: need {na} values > 0, got {lam.tolist()}")
        sigma = cp.Variable()
        U = sigma * np.diag(lam)
        XL = Xs * lam[None, :]
        Mh, Nh = cp.Variable((4, 4)), rows_of(4)
        Bh, Dh = Mh @ XL, Nh @ XL
        pos = [sigma >= 1e-6]
    if no_aw:  # certificate of the loop without AW (B_aw = D_bar = 0), for comparison
        Bh, Dh = cp.Constant(np.zeros((4, na))), cp.Constant(np.zeros((nc, na)))
    gam = cp.Variable()
    M21 = Cv @ Q - Y
    Z = np.zeros
    if form == "discrete":  # (24) as printed: [-Q, *, *, *; ...; A Q, B_q G, 0, -Q]
        M41 = A @ Q
        M42 = Bphi0 @ U + Ec @ Dh + Eaw @ Bh
        lmi = cp.bmat([
            [-Q, M21.T, (WCz @ Q).T, M41.T],
            [M21, -2 * U, Z((na, nz)), M42.T],
            [WCz @ Q, Z((nz, na)), -gamma_scale * gam * np.eye(nz), Z((nz, n))],
            [M41, M42, Z((n, nz)), -Q],
        ])
        gam_factor = 1.0
    elif form == "delta":
        # Exact congruence of (24) (docs/aw_derivation.md, section 3b): with the variables
        # U = U'/t_s, gamma = gamma'/t_s, B^ = B^'/t_s, D^ = D^'/t_s, add block row/column 1 to
        # block row/column 4, then scale the block rows by (1, sqrt t_s, sqrt t_s, 1/sqrt t_s).
        # A_d = (A - I)/t_s; blocks 2-4 become the continuous-time LMI, block 1 (-Q) couples
        # through O(sqrt t_s) terms. The recovery of B_aw and D_bar is unchanged.
        ts = aug.ts
        rt = float(np.sqrt(ts))
        Ad = (A - np.eye(n)) / ts
        K = (Bphi0 @ U + Ec @ Dh + Eaw @ Bh) / ts
        AdQ = Ad @ Q
        lmi = cp.bmat([
            [-Q, rt * M21.T, rt * (WCz @ Q).T, rt * AdQ.T],
            [rt * M21, -2 * U, Z((na, nz)), K.T + M21],
            [rt * (WCz @ Q), Z((nz, na)), -gamma_scale * gam * np.eye(nz), WCz @ Q],
            [rt * AdQ, K + M21.T, (WCz @ Q).T, AdQ + AdQ.T],
        ])
        gam_factor = 1.0 / ts
    else:
        raise ValueError(f"form: {form!r}, allowed 'delta' or 'discrete'")
    N = lmi.shape[0]
    lmi_sym = 0.5 * (lmi + lmi.T)
    cons = [lmi_sym << -margin * np.eye(N), *pos]
    # ellipsoid and vertex conditions: y Q^-1 y^T <= c. With Q block-diagonal this splits
    # exactly into sum_b y_b Q_b^-1 y_b^T <= c (one small cone per block and a linear sum).
    offs = np.concatenate([[0], np.cumsum(sizes)])

    def quad_le(vec_blocks, c):
        ts_ = []
        for b, vb in enumerate(vec_blocks):
            if vb is None:
                continue
            t = cp.Variable((1, 1))
            e = cp.bmat([[t, vb], [vb.T, qb[b]]])
            cons.append(0.5 * (e + e.T) >> 0)
            ts_.append(t[0, 0])
        cons.append(cp.sum(cp.hstack(ts_)) <= c)

    for i in range(na):  # |phi~_i| <= 1 region: scaled bounds
        quad_le([Y[i:i + 1, offs[b]:offs[b + 1]] for b in range(len(sizes))], 1.0)
    for r in vertices:
        xi = aug.vertex_state(r)[perm] / S
        segs = [(b, xi[offs[b]:offs[b + 1]]) for b in range(len(sizes))]
        segs = [(b, sg) for b, sg in segs if np.any(sg)]
        if vertex_split == "equal" or len(segs) == 1:
            for b, sg in segs:  # sum_b xi_b Q_b^-1 xi_b <= 1 with an equal share per block
                e = cp.bmat([[np.array([[1.0 / len(segs)]]), sg[None, :]],
                             [sg[:, None], qb[b]]])
                cons.append(0.5 * (e + e.T) >> 0)
        else:  # exact: one epigraph variable per block, shares summing to 1
            vecs = [None] * len(sizes)
            for b, sg in segs:
                vecs[b] = sg[None, :]
            quad_le(vecs, 1.0)
    prob = cp.Problem(cp.Minimize(gam), cons)
    say(f"solving with {solver} (LMI {N} x {N}, {sum(k * (k + 1) // 2 for k in sizes)} Q "
        "unknowns)")
    t0 = time.perf_counter()
    try:
        opts = dict(SOLVER_OPTS) if solver == "CLARABEL" else {}
        opts.update(solver_opts or {})
        with _stopped_is_inaccurate(solver):
            prob.solve(solver=solver, verbose=verbose, **opts)
    except cp.error.SolverError as exc:
        raise SynthesisError(f"solver failed: {exc}") from None
    except (KeyError, TypeError) as exc:  # CVXOPT stopped without an iterate to return
        raise SynthesisError(f"solver {solver} returned no point: {exc}") from None
    dt = time.perf_counter() - t0
    status = str(prob.status)
    say(f"solver status {status} after {dt:.1f} s")
    if status not in ("optimal", "optimal_inaccurate") or gam.value is None:
        raise SynthesisError(
            f"LMI problem (28) is {status}: no AW filter meets Theorem 1 for these vertices and "
            "weights. Likely causes: vertices too large for the actuator margin (bounds "
            f"{np.round(ub, 3).tolist()} N or rad about hover), an unstable or badly damped "
            "baseline loop, or a too small step-filter epsilon")
    if no_aw:
        Bt, Dt = np.zeros((4, 4)), np.zeros((nc, 4))
    elif square:
        XUi = np.linalg.inv(Xs @ np.diag(u.value))
        Bt, Dt = Bh.value @ XUi, Dh.value @ XUi
    else:
        Bt, Dt = Mh.value / sigma.value, Nh.value / sigma.value
    B_aw = s[lay.aw][:, None] * Bt / sig[None, :]
    D_bar = sc[:, None] * Dt / sig[None, :]
    # numpy check of the LMI in the scaled coordinates (with the recovered matrices)
    Qv = Q.value if len(qb) == 1 else _block_diag([b.value for b in qb])
    Qv = 0.5 * (Qv + Qv.T)
    Mv = lmi_sym.value
    check = {
        "lmi_max_eig": float(np.linalg.eigvalsh(0.5 * (Mv + Mv.T)).max()),
        "Q_min_eig": float(np.linalg.eigvalsh(Qv).min()),
        "u": (u.value.tolist() if square else (sigma.value * lam).tolist()),
        "lmi_size": int(N),
        "q_unknowns": int(sum(k * (k + 1) // 2 for k in sizes)),
        "blocks": [int(k) for k in sizes],
    }
    if check["lmi_max_eig"] >= 0 or check["Q_min_eig"] <= 0:
        # an inaccurate solve whose point violates the strict LMI certifies nothing
        raise SynthesisError(
            f"solver returned {status} but the LMI's largest eigenvalue is "
            f"{check['lmi_max_eig']:.3g} (must be < 0) and min eig(Q) {check['Q_min_eig']:.3g}: "
            "no certificate")
    inv = np.argsort(perm)
    Qs = Qv[np.ix_(inv, inv)]
    Q_orig = s[:, None] * Qs * s[None, :]
    gamma_val = float(gamma_scale * gam.value) * gam_factor
    check["form"] = form
    check["solver"] = solver
    check["sector"] = "free" if square else "sigma Lambda"
    check["settings"] = {k: v for k, v in opts.items() if isinstance(v, int | float | str)}
    say(f"gamma = {gamma_val:.6g}, "
        f"LMI max eigenvalue {check['lmi_max_eig']:.3g}")
    return SynthesisResult(B_aw=B_aw, D_bar=D_bar, gamma=gamma_val, Q=Q_orig,
                           status=status, solve_time=dt, structure=structure, weights=w,
                           vertices=vertices, check=check, Q_scaled=Qs, scale=s)


def _block_diag(mats):
    n = sum(m.shape[0] for m in mats)
    out = np.zeros((n, n))
    i = 0
    for m in mats:
        k = m.shape[0]
        out[i:i + k, i:i + k] = m
        i += k
    return out


def offdiag_ratio(B_aw: np.ndarray, D_bar: np.ndarray, aug: Augmented) -> float:
    """Decentralisation measure: the largest cross-part entry over the largest own entry of
    its row. A controller state's
    own channels are those of the subsystems in its part of xi
    (:func:`~quad_control.aw.augmented.components`); 0 = decentralised."""
    nc = aug.n_c
    own_c = np.zeros((nc, 4), bool)
    own_b = np.zeros((4, 4), bool)
    c0, a0 = aug.layout.c.start, aug.layout.aw.start
    for name, idx in components(aug):
        chans = [INPUT[p] for p in name.split("+")]
        for i in idx:
            if c0 <= i < c0 + nc:
                own_c[i - c0, chans] = True
            elif a0 <= i < a0 + 4:
                own_b[i - a0, chans] = True
    out = 0.0
    for M, own in ((B_aw, own_b), (D_bar, own_c)):
        Mn = np.abs(M)
        ref = Mn.max()
        if ref == 0:
            continue
        for i in range(M.shape[0]):
            if own[i].all():
                continue
            d = Mn[i][own[i]].max() if own[i].any() else ref
            off = Mn[i][~own[i]].max()
            out = max(out, off / max(d, 1e-12 * ref))
    return out


__all__ = ["N_P", "PAPER_VERTICES", "SynthesisError", "SynthesisResult", "offdiag_ratio",
           "state_scaling", "synthesize"]
