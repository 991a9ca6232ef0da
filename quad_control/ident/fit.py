"""Control-relevant nominal model, coprime factors and validation bound (paper 001, Sections 4-6,
7.2): pure numpy / scipy, everything on the FRF grid.

Conventions (``../shared/notes/robust_control.md`` section 3). T(P, C) = [P; I](I + C P)^-1 [C I]
(rows [y; u], columns [r2; r1]); C = C_y of the identified loop (``T`` of ``frf.npz``).
Loop-shaping weights (paper 7.1.1, Glover-McFarlane): W = diag(W2, W1^-1), V = diag(W2^-1, W1),
so W T(P, C) V = T(Ps, Cs), Ps = W2 P W1, Cs = W1^-1 C W2^-1 (the *shaped* domain).

* :func:`loop_weights`: per axis w1(s) = k (s + 2 pi f_bw / 3) / s (integrator, cutoff f_bw / 3),
  w2(s) = 1 / (s / (2 pi 4 f_bw) + 1) (flat around f_bw, roll-off beyond 4 f_bw), k such that
  |w2 P_ii w1| = 1 at f_bw on the FRF (f_bw = 3, 3, 0.5 Hz); evaluated in the Tustin variable
  of the sample time (the weights discretised by the bilinear map).
* :func:`controller_factors`: the normalised left and right coprime factors of Cs on the grid,
  [N~ D~] co-inner and [D_c; -N_c] inner ((21) with the weights; unique up to a unitary per
  frequency, which changes no norm below).
* :func:`fit` (criterion (17) = (19)): P^ = B(w) / a(w), a scalar monic of degree n and B a 3 x 3
  polynomial matrix of degree n in the scaled Tustin variable w / w_s (a common-denominator right
  MFD: (35)-(37) with A = a I), minimising max_k sigma_max(W (T_o - T(P^, C)) V)(w_k) by
  Sanathanan-Koerner iterations (weighted linear least squares on
  W (G_o (a I + C B) - [B; a I]) Y_prev^-1 W1 [Cs I]) then Lawson reweighting to the minimax.
  ``structure="diagonal"``: the off-diagonal terms of B are not parameters but exact zeros (a
  vehicle whose cross-axis FRFs are noise), and the realisation is block-diagonal by axis
  (:meth:`RationalModel.state_space`: the roll states, then pitch, then yaw).
* :func:`model_factors` (18): [N^; D^] = [Ps; I](D~ + N~ Ps)^-1, Bezout D~ D^ + N~ N^ = I.
* :func:`delta` / :func:`gamma_per_bin` (38): Delta = [D_c; -N_c]^H ([N_o; D_o] - [N^; D^]),
  [N_o; D_o] = W T_o V [N~ D~]^H (20); gamma~(w) = sigma_max(Delta(w)) = sigma_max(W (T_o - T^) V).
* :func:`gamma_sigma_per_bin`: the standard deviation of gamma~(w_k) from the validation FRF's
  covariance (first order); gamma~ + 3 sigma is the noise-inflated bound.
* :func:`overbound` (39)-(40): a stable minimum-phase biproper W_gamma(s) of order 2 with
  |W_gamma| >= gamma~ on every bin of every set, as tight as the log-magnitude fit allows.
* :func:`ncf_right`: state-space normalised right coprime factors of a (shaped) model
  (:class:`quad_control.blocks.StateSpace` in and out, as :meth:`RationalModel.state_space`
  and :func:`ss_frf`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.optimize as sopt
import scipy.signal as ssig

from quad_control.blocks import StateSpace

F_BW_HZ = (3.0, 3.0, 0.5)        #: paper 7.1.1: target crossovers roll, pitch, yaw [Hz]
#: model structures of :func:`fit`: "full" (3 x 3 numerator), "diagonal" (off-diagonal terms 0)
STRUCTURES = ("full", "diagonal")


def tustin_w(freq_hz, dt: float | None) -> np.ndarray:
    """The Laplace-like variable on the grid: j 2 pi f (continuous) or (2/dt) (z-1)/(z+1)."""
    f = np.asarray(freq_hz, float)
    if not dt:
        return 2j * np.pi * f
    return 2j / dt * np.tan(np.pi * f * dt)


# --------------------------------------------------------------------------- weights
@dataclass
class Weights:
    """Diagonal loop-shaping weights (module docstring); all [rad/s]."""
    k: np.ndarray          # (3,) gain of w1
    z1: np.ndarray         # (3,) zero of w1 [rad/s] (pole at 0)
    p2: np.ndarray         # (3,) pole of w2 [rad/s] (unit DC gain)
    f_bw_hz: np.ndarray

    def w1(self, w):
        return self.k[None, :] * (w[:, None] + self.z1[None, :]) / w[:, None]

    def w2(self, w):
        return 1.0 / (w[:, None] / self.p2[None, :] + 1.0)

    def as_dict(self) -> dict:
        return {"form": "w1_i(s) = k_i (s + z1_i) / s, w2_i(s) = p2_i / (s + p2_i), "
                        "discretised by Tustin at dt (W = diag(W2, W1^-1), V = diag(W2^-1, W1))",
                "k": self.k.tolist(), "z1_rad_s": self.z1.tolist(), "p2_rad_s": self.p2.tolist(),
                "f_bw_hz": self.f_bw_hz.tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> Weights:
        return cls(np.asarray(d["k"], float), np.asarray(d["z1_rad_s"], float),
                   np.asarray(d["p2_rad_s"], float), np.asarray(d["f_bw_hz"], float))


def loop_weights(freq_hz, P, dt, f_bw_hz=F_BW_HZ) -> Weights:
    """Weights with |w2 P_ii w1| = 1 at f_bw_i (log-interpolated on the FRF diagonal)."""
    fb = np.asarray(f_bw_hz, float)
    om = 2 * np.pi * fb
    wts = Weights(np.ones(3), om / 3.0, 4.0 * om, fb)
    f = np.asarray(freq_hz, float)
    k = np.empty(3)
    for i in range(3):
        mag = np.exp(np.interp(np.log(fb[i]), np.log(f), np.log(np.abs(P[:, i, i]))))
        wb = tustin_w([fb[i]], dt)
        s = abs(wts.w1(wb)[0, i] * wts.w2(wb)[0, i]) * mag
        k[i] = 1.0 / s
    wts.k = k
    return wts


def shape(wts: Weights, w, P, C):
    """(Ps, Cs) on the grid (K, 3, 3)."""
    W1, W2 = wts.w1(w), wts.w2(w)
    Ps = W2[:, :, None] * P * W1[:, None, :]
    Cs = C / W1[:, :, None] / W2[:, None, :]
    return Ps, Cs


def shaped_T(wts: Weights, w, T):
    """W T V on the grid (K, 6, 6)."""
    W1, W2 = wts.w1(w), wts.w2(w)
    wl = np.concatenate([W2, 1.0 / W1], axis=1)
    vr = np.concatenate([1.0 / W2, W1], axis=1)
    return wl[:, :, None] * T * vr[:, None, :]


def T_of(P, C):
    """T(P, C) (K, 6, 6)."""
    K, m = P.shape[0], P.shape[-1]
    out = np.empty((K, 2 * m, 2 * m), complex)
    for k in range(K):
        Si = np.linalg.inv(np.eye(m) + C[k] @ P[k])
        G = np.vstack([P[k], np.eye(m)]) @ Si
        out[k] = G @ np.hstack([C[k], np.eye(m)])
    return out


# --------------------------------------------------------------------------- factors
def _inv_sqrt(H):
    lam, U = np.linalg.eigh(H)
    return (U / np.sqrt(lam)) @ U.conj().T


def controller_factors(Cs):
    """Per bin: left (Nl, Dl) with Cs = Dl^-1 Nl, [Nl Dl] co-inner; right (Nc, Dc) with
    Cs = Nc Dc^-1, [Dc; -Nc] inner. Each (K, 3, 3)."""
    K, m = Cs.shape[0], Cs.shape[-1]
    Nl, Dl, Nc, Dc = (np.empty((K, m, m), complex) for _ in range(4))
    for k in range(K):
        c = Cs[k]
        Dl[k] = _inv_sqrt(np.eye(m) + c @ c.conj().T)
        Nl[k] = Dl[k] @ c
        Dc[k] = _inv_sqrt(np.eye(m) + c.conj().T @ c)
        Nc[k] = c @ Dc[k]
    return Nl, Dl, Nc, Dc


def model_factors(Ps, Nl, Dl):
    """(18): [N^; D^] (K, 6, 3) = [Ps; I](D~ + N~ Ps)^-1."""
    K, m = Ps.shape[0], Ps.shape[-1]
    out = np.empty((K, 2 * m, m), complex)
    for k in range(K):
        out[k] = np.vstack([Ps[k], np.eye(m)]) @ np.linalg.inv(Dl[k] + Nl[k] @ Ps[k])
    return out


def data_factors(WTV, Nl, Dl):
    """(20): [N_o; D_o] (K, 6, 3) = W T_o V [N~ D~]^H."""
    L = np.concatenate([Nl, Dl], axis=2)                   # (K, 3, 6)
    return WTV @ np.conj(np.transpose(L, (0, 2, 1)))


def delta(ND_o, ND_hat, Nc, Dc):
    """Delta (K, 3, 3) = [D_c; -N_c]^H ([N_o; D_o] - [N^; D^])."""
    R = np.concatenate([Dc, -Nc], axis=1)                  # (K, 6, 3)
    return np.conj(np.transpose(R, (0, 2, 1))) @ (ND_o - ND_hat)


def smax(X):
    return np.linalg.norm(X, 2, axis=(-2, -1))


# --------------------------------------------------------------------------- the model
@dataclass
class RationalModel:
    """P^(w) = B(w / w_s) / a(w / w_s); ``a`` (n,) low to high without the monic w^n,
    ``B`` (n + 1, 3, 3) low to high; w the Tustin variable of ``dt`` (or s if dt is None)."""
    a: np.ndarray
    B: np.ndarray
    w_s: float
    dt: float | None

    @property
    def order(self) -> int:
        return len(self.a)

    @property
    def diagonal(self) -> bool:
        """Every off-diagonal numerator coefficient exactly zero (a decoupled model)."""
        off = ~np.eye(self.B.shape[1], dtype=bool)
        return bool(np.all(self.B[:, off] == 0.0))

    def num_den(self, w):
        x = np.asarray(w) / self.w_s
        n = self.order
        V = x[:, None] ** np.arange(n + 1)[None, :]
        den = V[:, :n] @ self.a + V[:, n]
        num = np.einsum("ki,ipq->kpq", V, self.B)
        return num, den

    def frf(self, freq_hz):
        num, den = self.num_den(tustin_w(freq_hz, self.dt))
        return num / den[:, None, None]

    def continuous_ss(self) -> StateSpace:
        """The model in the variable w (continuous, state 3 n): block controller form; for a
        :attr:`diagonal` model one SISO controller form per axis, block-diagonal (roll states
        0 .. n-1, pitch n .. 2n-1, yaw 2n .. 3n-1; every cross entry an exact zero)."""
        if self.diagonal:
            return self._axis_ss(None)
        n, ws = self.order, self.w_s
        I3 = np.eye(3)
        Ac = np.zeros((3 * n, 3 * n))
        if n > 1:
            Ac[: 3 * (n - 1), 3:] = np.eye(3 * (n - 1))
        Ac[3 * (n - 1):, :] = np.hstack([-self.a[i] * I3 for i in range(n)])
        Bc = np.zeros((3 * n, 3))
        Bc[3 * (n - 1):] = I3
        Dm = self.B[n]
        R = self.B[:n] - self.a[:, None, None] * Dm[None]       # strictly proper remainder
        Cm = np.hstack([R[i] for i in range(n)])
        return StateSpace(ws * Ac, ws * Bc, Cm, Dm)

    def _axis_ss(self, dt: float | None) -> StateSpace:
        """Block-diagonal realisation of a diagonal model, each axis's SISO controller form
        built (and, with ``dt``, discretised) on its own, so the zeros between axes are exact."""
        n, ws = self.order, self.w_s
        Ac = np.zeros((n, n))
        if n > 1:
            Ac[: n - 1, 1:] = np.eye(n - 1)
        Ac[n - 1, :] = -self.a
        Bc = np.zeros((n, 1))
        Bc[n - 1, 0] = 1.0
        blocks = []
        for i in range(self.B.shape[1]):
            d = self.B[n, i, i]
            Cm = (self.B[:n, i, i] - self.a * d)[None, :]
            blk = (ws * Ac, ws * Bc, Cm, np.array([[d]]))
            if dt:
                blk = ssig.cont2discrete(blk, dt, method="bilinear")[:4]
            blocks.append(blk)
        A, B, C, D = (sla.block_diag(*[b[j] for b in blocks]) for j in range(4))
        return StateSpace(A, B, C, D, dt or None)

    def state_space(self) -> StateSpace:
        """The model at ``dt``: discrete by the bilinear map (exact: w is its variable), or
        continuous (``dt`` None)."""
        if self.diagonal:
            return self._axis_ss(self.dt)
        c = self.continuous_ss()
        if not self.dt:
            return c
        Ad, Bd, Cd, Dd, _ = ssig.cont2discrete((c.A, c.B, c.C, c.D), self.dt, method="bilinear")
        return StateSpace(Ad, Bd, Cd, Dd, self.dt)


def ss_frf(sys: StateSpace, freq_hz) -> np.ndarray:
    """``sys`` (K, p, m) at ``freq_hz``: on the unit circle at its sample time, or at j 2 pi f
    (continuous)."""
    f = np.asarray(freq_hz, float)
    z = np.exp(2j * np.pi * f * sys.dt) if sys.dt else 2j * np.pi * f
    n = sys.nstates
    return np.array([sys.C @ np.linalg.solve(zk * np.eye(n) - sys.A, sys.B) + sys.D for zk in z])


@dataclass
class FitResult:
    model: RationalModel
    error: np.ndarray          # (K,) sigma_max(W (T_o - T^) V) on the fit data
    history: list              # max error per iteration
    sk_iterations: int
    lawson_iterations: int


def fit(freq_hz, T_o, C, wts: Weights, dt, order: int = 4, w_s: float | None = None,
        n_sk: int = 15, n_lawson: int = 40, lawson_power: float = 1.0,
        structure: str = "full") -> FitResult:
    """The control-relevant fit (module docstring). ``T_o`` (K, 6, 6) = T(P_o, C) of the FRF,
    ``C`` (K, 3, 3) its controller. ``structure``: "full" (every B_i[p, q] a parameter) or
    "diagonal" (B_i[p, q] = 0 exactly for p != q: the parameters are a and the diagonals)."""
    if structure not in STRUCTURES:
        raise ValueError(f"structure: {structure!r}, allowed {STRUCTURES}")
    diag = structure == "diagonal"
    f = np.asarray(freq_hz, float)
    K = len(f)
    w = tustin_w(f, dt)
    if w_s is None:
        w_s = float(np.sqrt(abs(w[0]) * abs(w[-1])))
    x = w / w_s
    n = order
    V = x[:, None] ** np.arange(n + 1)[None, :]           # (K, n+1)
    G_o = T_o[:, :, 3:]                                    # (K, 6, 3) = [P S_i; S_i]
    W1, W2 = wts.w1(w), wts.w2(w)
    wl = np.concatenate([W2, 1.0 / W1], axis=1)            # (K, 6)
    Cs = C / W1[:, :, None] / W2[:, None, :]
    Lam = np.empty((K, 3, 3), complex)                     # W1 (I + Cs Cs^H)^1/2
    for k in range(K):
        lam, U = np.linalg.eigh(np.eye(3) + Cs[k] @ Cs[k].conj().T)
        Lam[k] = W1[k][:, None] * ((U * np.sqrt(lam)) @ U.conj().T)
    #: the numerator entries (p, q) that are parameters, in the order of theta
    entries = [(p, q) for q in range(3) for p in range(3) if not diag or p == q]
    npar = n + len(entries) * (n + 1)

    def linear_terms(k):
        """Residual at bin k as R0 + sum_j theta_j R_j (6 x 3 each), before Y_prev^-1 Lam."""
        R0 = G_o[k] * V[k, n]                    # G_o a_n I (monic)
        R0 = R0 - np.vstack([np.zeros((3, 3)), np.eye(3)]) * V[k, n]
        Rj = np.empty((npar, 6, 3), complex)
        for i in range(n):                        # a_i
            Rj[i] = (G_o[k] - np.vstack([np.zeros((3, 3)), np.eye(3)])) * V[k, i]
        E = np.zeros((3, 3))
        idx = n
        for i in range(n + 1):                    # B_i[p, q]
            for p, q in entries:
                E[:] = 0.0
                E[p, q] = 1.0
                Rj[idx] = (G_o[k] @ (C[k] @ E) - np.vstack([E, np.zeros((3, 3))])) \
                    * V[k, i]
                idx += 1
        return R0, Rj

    terms = [linear_terms(k) for k in range(K)]
    Yinv = [np.eye(3, dtype=complex) for _ in range(K)]
    bw = np.ones(K)
    theta = None
    history = []

    def solve():
        rows_A, rows_b = [], []
        for k in range(K):
            R0, Rj = terms[k]
            post = Yinv[k] @ Lam[k]
            a0 = (wl[k][:, None] * (R0 @ post)).ravel()
            aj = (wl[k][None, :, None] * (Rj @ post)).reshape(npar, -1).T
            s = np.sqrt(bw[k])
            rows_A.append(s * aj)
            rows_b.append(-s * a0)
        A = np.vstack(rows_A)
        b = np.concatenate(rows_b)
        A = np.vstack([A.real, A.imag])
        b = np.concatenate([b.real, b.imag])
        sc = np.linalg.norm(A, axis=0)
        sc[sc == 0] = 1.0
        th = np.linalg.lstsq(A / sc, b, rcond=None)[0] / sc
        return th

    def unpack(th):
        a = th[:n].copy()
        B = np.zeros((n + 1, 3, 3))               # entries not in ``entries`` stay exact zeros
        vals = th[n:].reshape(n + 1, len(entries))
        for j, (p, q) in enumerate(entries):       # index order above: i, then (p, q)
            B[:, p, q] = vals[:, j]
        return RationalModel(a, B, w_s, dt)

    def errors(model):
        P = model.frf(f)
        return smax(shaped_T(wts, w, T_o - T_of(P, C)))

    best = None
    for it in range(n_sk + n_lawson):
        theta = solve()
        model = unpack(theta)
        num, den = model.num_den(w)
        for k in range(K):
            Yk = den[k] * np.eye(3) + C[k] @ num[k]
            Yinv[k] = np.linalg.inv(Yk)
        e = errors(model)
        history.append(float(e.max()))
        if best is None or e.max() < best[0]:
            best = (float(e.max()), model, e)
        if it >= n_sk:                               # Lawson: w_k <- w_k e_k / sum
            bw = bw * e ** lawson_power
            bw = bw / bw.sum() * K
    return FitResult(best[1], best[2], history, n_sk, n_lawson)


# --------------------------------------------------------------------------- validation
def gamma_per_bin(wts, w, T_val, P_hat, C):
    """gamma~(w_k) for one validation FRF T_val (K, 6, 6): sigma_max(Delta) via (20) and the
    direct sigma_max(W (T_val - T^) V) (equal when T_val has the structure of T(P, C))."""
    Ps, Cs = shape(wts, w, P_hat, C)
    Nl, Dl, Nc, Dc = controller_factors(Cs)
    ND_hat = model_factors(Ps, Nl, Dl)
    ND_o = data_factors(shaped_T(wts, w, T_val), Nl, Dl)
    D = delta(ND_o, ND_hat, Nc, Dc)
    direct = smax(shaped_T(wts, w, T_val - T_of(P_hat, C)))
    return smax(D), direct, D


def gamma_sigma_per_bin(wts, w, T_val, T_cov, P_hat, C):
    """Standard deviation (K,) of gamma~(w_k) = sigma_max(Delta(w_k)) from the noise of the
    validation FRF: ``T_cov`` (K, 36, 36) = E[vec(dT) vec(dT)^H] (column-major vec, entry
    (i, j) at i + 6 j; :func:`quad_control.ident.frf.estimate`, from the period-to-period
    variance of the DFTs). Delta is affine in T_val, dDelta = R^H W dT V L^H (R = [D_c; -N_c],
    L = [N~ D~]), and to first order d sigma_max = Re(u^H dDelta v) = Re(c^T vec(dT)) with
    (u, v) the top singular pair and c = kron(V L^H v, conj(W R u)) (W, V diagonal). For
    circular noise var(Re z) = E|z|^2 / 2, so sigma = sqrt(c^T T_cov conj(c) / 2)."""
    Ps, Cs = shape(wts, w, P_hat, C)
    Nl, Dl, Nc, Dc = controller_factors(Cs)
    ND_hat = model_factors(Ps, Nl, Dl)
    ND_o = data_factors(shaped_T(wts, w, T_val), Nl, Dl)
    D = delta(ND_o, ND_hat, Nc, Dc)
    W1, W2 = wts.w1(w), wts.w2(w)
    wl = np.concatenate([W2, 1.0 / W1], axis=1)            # (K, 6): W = diag(wl)
    vr = np.concatenate([1.0 / W2, W1], axis=1)            # V = diag(vr)
    R = np.concatenate([Dc, -Nc], axis=1)                  # (K, 6, 3)
    L = np.concatenate([Nl, Dl], axis=2)                   # (K, 3, 6)
    out = np.empty(len(w))
    for k in range(len(w)):
        U, _, Vh = np.linalg.svd(D[k])
        u, v = U[:, 0], Vh[0].conj()
        alpha = np.conj(wl[k]) * (R[k] @ u)                # u^H R^H W = alpha^H
        beta = vr[k] * (L[k].conj().T @ v)                 # V L^H v
        c = np.kron(beta, np.conj(alpha))                  # z = c^T vec(dT)
        out[k] = np.sqrt(max(float(np.real(c @ T_cov[k] @ np.conj(c))), 0.0) / 2.0)
    return out


@dataclass
class Overbound:
    gain: float
    zeros: np.ndarray      # (2,) [rad/s], W_gamma(s) = gain prod (s + z) / (s + p) * p / z
    poles: np.ndarray

    def mag(self, freq_hz):
        s = 2j * np.pi * np.asarray(freq_hz, float)
        h = np.full(s.shape, self.gain, complex)
        for z, p in zip(self.zeros, self.poles, strict=True):
            h *= (s / z + 1.0) / (s / p + 1.0)
        return np.abs(h)

    def tf(self):
        num = np.poly1d([self.gain])
        den = np.poly1d([1.0])
        for z, p in zip(self.zeros, self.poles, strict=True):
            num *= np.poly1d([1.0 / z, 1.0])
            den *= np.poly1d([1.0 / p, 1.0])
        return num.coeffs.tolist(), den.coeffs.tolist()


def overbound(freq_hz, gtilde, order: int = 2) -> Overbound:
    """(39)-(40): |W_gamma(j w_k)| >= gtilde_k (K,) (the max over the sets), tight in log."""
    f = np.asarray(freq_hz, float)
    g = np.maximum(np.asarray(gtilde, float), 1e-12)
    om = 2 * np.pi * f
    lg = np.log(g)

    lo, hi = np.log(om[0]), np.log(om[-1])
    span = (lo - np.log(10.0), hi + np.log(10.0))    # corners within a decade of the grid

    def build(x):
        x = np.clip(x, *span)
        return Overbound(1.0, np.exp(x[:order]), np.exp(x[order:]))

    def cost(x):
        ob = build(x)
        r = lg - np.log(ob.mag(f))
        r = r - r.max()                      # scaled to touch from above
        return float(np.sum(r ** 2))

    best = None
    for x0z in np.linspace(lo, hi, 4):
        for x0p in np.linspace(lo, hi, 4):
            x0 = np.r_[np.full(order, x0z), np.full(order, x0p)] + 0.01 * np.arange(2 * order)
            r = sopt.minimize(cost, x0, method="Nelder-Mead",
                              options={"maxiter": 2000, "xatol": 1e-6, "fatol": 1e-10})
            if best is None or r.fun < best.fun:
                best = r
    ob = build(best.x)
    ob.gain = float(np.max(g / ob.mag(f))) * (1.0 + 1e-9)
    return ob


# --------------------------------------------------------------------------- ncf of a model
def ncf_right(P: StateSpace) -> tuple[StateSpace, StateSpace]:
    """Normalised right coprime factors P = N M^-1 of ``P`` (continuous or discrete): (N, M),
    sharing their state (the same A and B), with N^~N + M^~M = I."""
    A, B, C, D, dt = P.A, P.B, P.C, P.D, P.dt
    m = B.shape[1]
    R = np.eye(m) + D.T @ D
    if not dt:
        S = np.eye(C.shape[0]) + D @ D.T
        Ri = np.linalg.inv(R)
        Ar = A - B @ Ri @ D.T @ C
        X = sla.solve_continuous_are(Ar, B, C.T @ np.linalg.inv(S) @ C, R)
        F = -Ri @ (D.T @ C + B.T @ X)
        Rh = np.real(_inv_sqrt(R))
        Af, Bf = A + B @ F, B @ Rh
        return StateSpace(Af, Bf, C + D @ F, D @ Rh), StateSpace(Af, Bf, F, Rh)
    # discrete: X = A'XA - (A'XB + C'D)(R + B'XB)^-1(B'XA + D'C) + C'C
    X = sla.solve_discrete_are(A, B, C.T @ C, R, s=C.T @ D)
    H = R + B.T @ X @ B
    F = -np.linalg.solve(H, B.T @ X @ A + D.T @ C)
    Hh = np.real(_inv_sqrt(H))
    Af, Bf = A + B @ F, B @ Hh
    return StateSpace(Af, Bf, C + D @ F, D @ Hh, dt), StateSpace(Af, Bf, F, Hh, dt)
