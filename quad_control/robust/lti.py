"""Small state-space helpers for the robust rate design (numpy / scipy; python-control only
for the order reduction).

Systems are :class:`quad_control.blocks.StateSpace` (``dt`` None = continuous, else the sample
time); every helper returns one, in the time domain of its operands (combining a continuous
and a discrete system, or two sample times, is a ``ValueError``). The design runs in the
*Tustin variable* w = (2 / dt) (z - 1) / (z + 1) of the rate-loop sample time dt: the
identified model and the loop-shaping weights are rational in w (``quad_control.ident.fit``),
so a controller designed in w and mapped back by the bilinear map has exactly the frequency
response that was designed, on the warped axis (w = j (2 / dt) tan(omega dt / 2)).
:func:`d2c` and :func:`c2d` are that exact pair.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from quad_control.blocks import StateSpace


def ss(A, B, C, D, dt: float | None = None) -> StateSpace:
    """A :class:`StateSpace` from arrays of any compatible layout (``B`` / ``C`` reshaped to
    (states, inputs) / (outputs, states); empty ``A`` for a static gain), as python-control's
    ``ss``."""
    D = np.atleast_2d(np.asarray(D, float))
    n = np.asarray(A).size and np.atleast_2d(np.asarray(A, float)).shape[0]
    A = np.atleast_2d(np.asarray(A, float)).reshape(n, n)
    B = np.asarray(B, float).reshape(n, D.shape[1])
    C = np.asarray(C, float).reshape(D.shape[0], n)
    return StateSpace(A, B, C, D, dt)


def common_dt(*gs: StateSpace) -> float | None:
    """The one time domain of ``gs`` (None: continuous); ValueError when they differ."""
    dt = gs[0].dt
    for g in gs[1:]:
        if (g.dt is None) != (dt is None) or (dt is not None and abs(g.dt - dt) > 1e-12 * dt):
            raise ValueError(f"systems of different time domains: dt {dt} and {g.dt}")
    return dt


def c2d(sys: StateSpace, dt: float) -> StateSpace:
    """Bilinear (Tustin) map w -> z at dt (scipy's ``cont2discrete(..., 'bilinear')``) of a
    continuous system."""
    if sys.isdtime():
        raise ValueError(f"c2d: the system is already discrete (dt {sys.dt})")
    A, B, C, D = sys.A, sys.B, sys.C, sys.D
    n = A.shape[0]
    if n == 0:
        return StateSpace(A, B, C, D, dt)
    ima = np.eye(n) - 0.5 * dt * A
    Ad = np.linalg.solve(ima, np.eye(n) + 0.5 * dt * A)
    Bd = np.linalg.solve(ima, dt * B)
    Cd = np.linalg.solve(ima.T, C.T).T
    Dd = D + 0.5 * C @ Bd
    return StateSpace(Ad, Bd, Cd, Dd, dt)


def d2c(sys: StateSpace) -> StateSpace:
    """Inverse of :func:`c2d` (z -> w at the system's sample time); needs no eigenvalue of A at
    z = -1."""
    if sys.isctime():
        raise ValueError("d2c: the system is already continuous")
    Ad, Bd, Cd, Dd, dt = sys.A, sys.B, sys.C, sys.D, sys.dt
    n = Ad.shape[0]
    if n == 0:
        return StateSpace(Ad, Bd, Cd, Dd)
    h = 0.5 * dt
    Ac = np.linalg.solve((Ad + np.eye(n)).T, (Ad - np.eye(n)).T).T / h
    ima = np.eye(n) - h * Ac
    Bc = ima @ Bd / dt
    Cc = Cd @ ima
    Dc = Dd - 0.5 * Cc @ Bd
    return StateSpace(Ac, Bc, Cc, Dc)


def series(g2: StateSpace, g1: StateSpace) -> StateSpace:
    """g2 * g1 (g1 first)."""
    dt = common_dt(g2, g1)
    A1, B1, C1, D1 = g1.A, g1.B, g1.C, g1.D
    A2, B2, C2, D2 = g2.A, g2.B, g2.C, g2.D
    n1, n2 = A1.shape[0], A2.shape[0]
    A = np.block([[A1, np.zeros((n1, n2))], [B2 @ C1, A2]])
    B = np.vstack([B1, B2 @ D1])
    C = np.hstack([D2 @ C1, C2])
    return StateSpace(A, B, C, D2 @ D1, dt)


def append(*gs: StateSpace) -> StateSpace:
    """Block-diagonal system diag(g_1, g_2, ...)."""
    dt = common_dt(*gs)
    A = sla.block_diag(*[g.A for g in gs])
    B = sla.block_diag(*[g.B for g in gs])
    C = sla.block_diag(*[g.C for g in gs])
    D = sla.block_diag(*[g.D for g in gs])
    return StateSpace(A, B, C, D, dt)


def neg(g: StateSpace) -> StateSpace:
    """-g."""
    return StateSpace(g.A, g.B, -g.C, -g.D, g.dt)


def transpose(g: StateSpace) -> StateSpace:
    """The dual system g^T: (A^T, C^T, B^T, D^T)."""
    return StateSpace(g.A.T, g.C.T, g.B.T, g.D.T, g.dt)


def frf(sys: StateSpace, s: np.ndarray) -> np.ndarray:
    """G(s_k) (K, p, m) at the complex points ``s`` (z for a discrete system, w or s else)."""
    A, B, C, D = sys.A, sys.B, sys.C, sys.D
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


def feedback_A(P: StateSpace, K: StateSpace) -> np.ndarray:
    """State matrix of the loop u = -K y, y = P u (negative feedback, same time domain)."""
    common_dt(P, K)
    Ap, Bp, Cp, Dp = P.A, P.B, P.C, P.D
    Ak, Bk, Ck, Dk = K.A, K.B, K.C, K.D
    m = Bp.shape[1]
    E = np.linalg.inv(np.eye(m) + Dk @ Dp)          # u = E (Ck xk - Dk Cp xp)
    Uxp, Uxk = -E @ Dk @ Cp, E @ Ck
    Yxp, Yxk = Cp + Dp @ Uxp, Dp @ Uxk              # y
    return np.block([[Ap + Bp @ Uxp, Bp @ Uxk], [-Bk @ Yxp, Ak - Bk @ Yxk]])


def spectral_abscissa(A: np.ndarray, dt: float | None) -> float:
    """max Re(eig) (continuous, ``dt`` None) or max |eig| (discrete) of a state matrix;
    -inf / 0 for no states."""
    if A.shape[0] == 0:
        return 0.0 if dt else -np.inf
    ev = np.linalg.eigvals(A)
    return float(np.max(np.abs(ev)) if dt else np.max(ev.real))


def is_stable(A: np.ndarray, dt: float | None, margin: float = 1e-9) -> bool:
    """Asymptotic stability of the state matrix ``A`` in the time domain ``dt``."""
    r = spectral_abscissa(A, dt)
    return r < 1.0 - margin if dt else r < -margin


def minreal(sys: StateSpace, tol: float = 1e-9) -> StateSpace:
    """Controllable and observable part (python-control ``minreal``, slycot tb01pd: algebraic,
    the result keeps the system's time domain)."""
    import control  # optional heavy dependency: only the order reductions need it

    if sys.nstates == 0:
        return sys
    r = control.ss(sys.A, sys.B, sys.C, sys.D).minreal(tol)
    return ss(r.A, r.B, r.C, r.D, sys.dt)


def balred(sys: StateSpace, order: int) -> StateSpace:
    """Balanced truncation of a continuous system to ``order`` states (python-control, slycot
    ab09md: the unstable part is kept whole)."""
    import control  # optional heavy dependency: only the order reductions need it

    if sys.isdtime():
        raise ValueError("balred: a continuous system (the shaped controller in w)")
    r = control.balred(control.ss(sys.A, sys.B, sys.C, sys.D), order)
    return ss(r.A, r.B, r.C, r.D)


def axis_blocks(sys: StateSpace, input_axis, output_axis) -> list[list[int]]:
    """The states of each axis of a system decoupled by axis, exactly: ``input_axis`` /
    ``output_axis`` give the axis (0, 1, ...) of every input / output; returns per axis the
    states reached from its inputs or seen by its outputs (through A). ``ValueError`` when an
    entry of A, B, C or D couples two axes (a nonzero, however small: the zeros must be exact)
    or a state belongs to no axis."""
    A, B, C, D = sys.A, sys.B, sys.C, sys.D
    ia, oa = np.asarray(input_axis, int), np.asarray(output_axis, int)
    if ia.shape != (B.shape[1],) or oa.shape != (C.shape[0],):
        raise ValueError(f"axis_blocks: {B.shape[1]} inputs, {C.shape[0]} outputs; got "
                         f"{ia.size} input and {oa.size} output axes")
    n_ax = int(max(ia.max(initial=-1), oa.max(initial=-1))) + 1
    bad = [(i, j) for i, j in zip(*np.nonzero(D), strict=True) if oa[i] != ia[j]]
    if bad:
        raise ValueError(f"axis_blocks: D[{bad[0][0]}, {bad[0][1]}] = {D[bad[0]]!r} couples "
                         "two axes")
    axis = np.full(A.shape[0], -1)
    for k in range(n_ax):
        seen = set(np.nonzero(np.any(B[:, ia == k] != 0, axis=1))[0]) \
            | set(np.nonzero(np.any(C[oa == k] != 0, axis=0))[0])
        todo = list(seen)
        while todo:                                  # connected through A (either direction)
            j = todo.pop()
            for q in np.nonzero((A[j] != 0) | (A[:, j] != 0))[0]:
                if q not in seen:
                    seen.add(int(q))
                    todo.append(int(q))
        for j in seen:
            if axis[j] not in (-1, k):
                raise ValueError(f"axis_blocks: state {j} couples axes {axis[j]} and {k}")
            axis[j] = k
    if np.any(axis < 0):
        raise ValueError(f"axis_blocks: states {np.nonzero(axis < 0)[0].tolist()} belong to no "
                         "axis")
    return [np.nonzero(axis == k)[0].tolist() for k in range(n_ax)]


def axis_part(sys: StateSpace, states, inputs, outputs) -> StateSpace:
    """The subsystem on ``states`` from ``inputs`` to ``outputs`` (index lists), e.g. one axis
    of :func:`axis_blocks`."""
    s, i, o = (np.asarray(x, int) for x in (states, inputs, outputs))
    return StateSpace(sys.A[np.ix_(s, s)], sys.B[np.ix_(s, i)], sys.C[np.ix_(o, s)],
                      sys.D[np.ix_(o, i)], sys.dt)


def is_block_diagonal_by_axis(sys: StateSpace, input_axis, output_axis) -> bool:
    """True when :func:`axis_blocks` finds the axes exactly decoupled and each axis's states
    contiguous, in axis order (axis 0's states first): the block-diagonal layout, no
    permutation needed."""
    try:
        blocks = axis_blocks(sys, input_axis, output_axis)
    except ValueError:
        return False
    flat = [j for b in blocks for j in b]
    return flat == list(range(sys.nstates))
