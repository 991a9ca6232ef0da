"""Linearisation near hover of plant (8)-(10) and controller (11)-(15) of paper 000 at t_s.

Everything is derived from a :class:`~quad_control.loop.configuration.LoopConfig` (airframe,
cascade gains, rate-PID gains, sampling time); nothing is typed in. Conventions: world ENU
(z up), body FLU, R = I + S(alpha) with alpha = (phi, theta, psi) small.

Plant (continuous, then exact ZOH at t_s), state x_p (16) = [dx (3), alpha (3), dv (3),
omega (3), u_m (4)]:

    d/dt dx    = dv
    d/dt alpha = omega
    m d/dt dv  = m g S(alpha) e3 + dT_m e3 = m g (theta, -phi, 0) + (0, 0, dT_m)
    J d/dt omega = tau_m
    tau_m d/dt u_m = u - u_m         (motor lag, one time constant; u = (dT, tau) commanded)

S(alpha) e3 = alpha x e3 = (theta, -phi, 0): a positive roll tilts the thrust towards -y.
The lag acts on each rotor thrust; since all rotors share one time constant and u = X u_a is
linear, it acts identically on u. The nonlinear motors have tau_up (rising) and tau_down
(falling); the linear model uses one constant (default: their mean; ``motor_lag="up"`` /
``"down"`` / ``"none"`` are available). Output y (12) = [dx, alpha, dv, omega]; performance
output z (4) = [x1, x2, x3, psi].

The rate loop is not re-derived here: its rows are the rate controller's own discrete model
(:meth:`~quad_control.interfaces.Linearizable.linear_model`, inputs [omega^d; omega]); for the
rate PID that is the PIDBlock realisation below.

Controller (15) with the exact PIDBlock realisation (integ+ = integ + k_i t_s e;
filt+ = filt + N t_s (y - filt); out = k_p e + integ - k_d N (y - filt)), state x_c (12) =
[integ_v (x, y, z), filt_v (x, y, z), integ_w (roll, pitch, yaw), filt_w (roll, pitch, yaw)]:

    e_v     = k_p,pos (x^d - x) - v                 (world axes)
    f       = PID_v(e_v, v)                          (f_c^d - m g e3)
    b_p3 = e3 + (f_1, f_2, 0)/(m g) + O(2),  R_p e3 = e3 + (theta_p, -phi_p, 0)
    =>  phi_p = -f_2 / (m g),  theta_p = +f_1 / (m g),  psi_p = psi^d
    omega^d = K_att (alpha_p - alpha)               (2 K q_e,vec with q_e = q^-1 q_p)
    tau     = PID_w(omega^d - omega, omega)
    y_c     = (dT_c^d, tau) = (f_3, tau)            (||f_c^d|| = m g + f_3 + O(2))

Paper (13)-(14) print phi_p = +f_2/(m g), theta_p = -f_1/(m g): that is the NED/FRD sign
(thrust along -b3); in ENU/FLU both signs flip, as derived above.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import expm

from quad_control.rate import make_rate_controller

#: index sets of the four decoupled subsystems (altitude, x2-roll, x1-pitch, yaw)
SUBSYSTEMS = ("altitude", "x2_roll", "x1_pitch", "yaw")
PLANT_IDX = {
    "altitude": [2, 8, 12],
    "x2_roll": [1, 3, 7, 9, 13],
    "x1_pitch": [0, 4, 6, 10, 14],
    "yaw": [5, 11, 15],
}
CTRL_IDX = {
    "altitude": [2, 5],
    "x2_roll": [1, 4, 6, 9],
    "x1_pitch": [0, 3, 7, 10],
    "yaw": [8, 11],
}
#: index of the subsystem's channel in u / y_c / x_aw / z / w
CHANNEL = {"altitude": 2, "x2_roll": 1, "x1_pitch": 0, "yaw": 3}  # in z and w
INPUT = {"altitude": 0, "x2_roll": 1, "x1_pitch": 2, "yaw": 3}  # in u, y_c, x_aw

PLANT_STATES = ("x1", "x2", "x3", "phi", "theta", "psi", "v1", "v2", "v3", "p", "q", "r",
                "uT", "utau1", "utau2", "utau3")
CTRL_STATES = ("integ_vx", "integ_vy", "integ_vz", "filt_vx", "filt_vy", "filt_vz",
               "integ_p", "integ_q", "integ_r", "filt_p", "filt_q", "filt_r")


@dataclass
class LinearModel:
    """Discrete plant (10) and controller (15) at ts, with the saturation data."""

    ts: float
    Ap: np.ndarray  # (16, 16)
    Bp: np.ndarray  # (16, 4)   input u = (dT, tau) applied
    Cy: np.ndarray  # (12, 16)  y = [dx, alpha, dv, omega]
    Cz: np.ndarray  # (4, 16)   z = [x1, x2, x3, psi]
    Ac: np.ndarray  # (12, 12)
    Bcy: np.ndarray  # (12, 12)
    Bcw: np.ndarray  # (12, 4)  w = [x1^d, x2^d, x3^d, psi^d]
    Cc: np.ndarray  # (4, 12)
    Dcy: np.ndarray  # (4, 12)
    Dcw: np.ndarray  # (4, 4)
    X: np.ndarray  # (4, 4) effectiveness
    hover: np.ndarray  # (4,) rotor hover thrusts [N]
    thrust_max: np.ndarray  # (4,)
    motor_tau: float  # [s] (0: no lag modelled)
    info: dict = field(default_factory=dict)

    @property
    def bounds(self) -> np.ndarray:
        """Symmetric motor-space bounds u_i = min(hover_i, T_max,i - hover_i) [N]."""
        return np.minimum(self.hover, self.thrust_max - self.hover)

    @property
    def n_p(self) -> int:
        return self.Ap.shape[0]

    def closed_loop(self):
        """Unconstrained loop (u = y_c): state [x_p; x_c], input w; returns (A, B, Cz, Cyc)."""
        np_, nc = self.n_p, self.Ac.shape[0]
        A = np.zeros((np_ + nc, np_ + nc))
        A[:np_, :np_] = self.Ap + self.Bp @ self.Dcy @ self.Cy
        A[:np_, np_:] = self.Bp @ self.Cc
        A[np_:, :np_] = self.Bcy @ self.Cy
        A[np_:, np_:] = self.Ac
        B = np.vstack([self.Bp @ self.Dcw, self.Bcw])
        Cz = np.hstack([self.Cz, np.zeros((4, nc))])
        Cyc = np.hstack([self.Dcy @ self.Cy, self.Cc])
        return A, B, Cz, Cyc


def zoh(Ac: np.ndarray, Bc: np.ndarray, ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation."""
    n, m = Bc.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = Ac
    M[:n, n:] = Bc
    E = expm(M * ts)
    return E[:n, :n], E[:n, n:]


def motor_time_constant(airframe, motor_lag: str = "mean") -> float:
    up = float(np.mean([r.tau_up for r in airframe.rotors]))
    dn = float(np.mean([r.tau_down for r in airframe.rotors]))
    return {"mean": 0.5 * (up + dn), "up": up, "down": dn, "none": 0.0}[motor_lag]


def linearize(config, motor_lag: str = "mean") -> LinearModel:
    """Linear model of plant and controller for a LoopConfig (cascade and rate at one ts)."""
    af = config.airframe
    cp = config.cascade
    ts = cp.ts
    if abs(1.0 / config.rate_hz - ts) > 1e-12:
        raise ValueError(f"linearize: cascade rate {cp.rate_hz} Hz and rate loop {config.rate_hz} "
                         "Hz differ; the AW design needs one sampling time")
    rate = make_rate_controller(config.rate_type, config.rate_params, ts,
                                needs_linear_model=True, airframe=config.airframe)
    rlm = rate.linear_model()
    if rlm.nstates != 6 or abs(rlm.dt - ts) > 1e-12:
        raise ValueError(f"linearize: rate controller {config.rate_type!r} has {rlm.nstates} "
                         f"states at dt = {rlm.dt} s; the AW model (15) has 6 at ts = {ts} s")
    m, g = af.mass, af.gravity
    J = af.inertia
    tau_m = motor_time_constant(af, motor_lag)

    # ---- continuous plant
    A = np.zeros((16, 16))
    B = np.zeros((16, 4))
    A[0:3, 6:9] = np.eye(3)
    A[3:6, 9:12] = np.eye(3)
    A[6, 4] = g  # v1' = g theta
    A[7, 3] = -g  # v2' = -g phi
    Jinv = np.linalg.inv(J)
    if tau_m > 0:
        A[8, 12] = 1.0 / m
        A[9:12, 13:16] = Jinv
        A[12:16, 12:16] = -np.eye(4) / tau_m
        B[12:16, :] = np.eye(4) / tau_m
    else:  # no lag: the u_m states are unused (kept at zero for one layout)
        B[8, 0] = 1.0 / m
        B[9:12, 1:4] = Jinv
    Ap, Bp = zoh(A, B, ts)
    Cy = np.zeros((12, 16))
    Cy[:, :12] = np.eye(12)
    Cz = np.zeros((4, 16))
    Cz[0:3, 0:3] = np.eye(3)
    Cz[3, 5] = 1.0

    # ---- controller: linear maps of s = [x_c (12), y (12), w (4)]
    g_ = cp.gains
    kpp = np.asarray(g_.kp_pos, float)
    kpv, kiv, kdv, nv = (np.asarray(a, float) for a in (g_.kp_vel, g_.ki_vel, g_.kd_vel, g_.n_vel))
    kpa = np.asarray(cp.kp_att, float)
    ns = 28
    Xc = np.zeros((12, ns))
    Xc[:, :12] = np.eye(12)
    Iv, Fv = Xc[0:3], Xc[3:6]
    Y = np.zeros((12, ns))
    Y[:, 12:24] = np.eye(12)
    P, AL, V, OM = Y[0:3], Y[3:6], Y[6:9], Y[9:12]
    Wm = np.zeros((4, ns))
    Wm[:, 24:28] = np.eye(4)
    xd, psid = Wm[0:3], Wm[3:4]
    e_v = kpp[:, None] * (xd - P) - V
    f = kpv[:, None] * e_v + Iv - (kdv * nv)[:, None] * (V - Fv)
    alpha_p = np.vstack([-f[1:2] / (m * g), f[0:1] / (m * g), psid])
    omega_d = kpa[:, None] * (alpha_p - AL)
    # the rate controller's own discrete model: inputs [omega^d; omega], state x_c,att
    xr, ur = Xc[6:12], np.vstack([omega_d, OM])
    tau = rlm.C @ xr + rlm.D @ ur
    yc = np.vstack([f[2:3], tau])
    nxt = np.vstack([
        Iv + (kiv * ts)[:, None] * e_v,
        Fv + (nv * ts)[:, None] * (V - Fv),
        rlm.A @ xr + rlm.B @ ur,
    ])
    hover = af.hover_thrusts
    return LinearModel(
        ts=ts, Ap=Ap, Bp=Bp, Cy=Cy, Cz=Cz,
        Ac=nxt[:, :12], Bcy=nxt[:, 12:24], Bcw=nxt[:, 24:28],
        Cc=yc[:, :12], Dcy=yc[:, 12:24], Dcw=yc[:, 24:28],
        X=af.effectiveness.copy(), hover=hover, thrust_max=af.thrust_max.copy(),
        motor_tau=tau_m, info={"motor_lag": motor_lag, "airframe": af.name},
    )


def simulate_linear(model: LinearModel, w_of_k, n: int, saturate: bool = True,
                    aw=None, x0=None):
    """Discrete loop at ts: y_c(k) from x(k), u = X sat(X^-1 y_c) (true asymmetric bounds
    [-hover, T_max - hover]) or u = y_c; optional AW matrices ``aw = (B_aw, D_aw)`` with
    D_aw (16 x 4) = [D_bar (12 x 4); 0]. Returns dict of z (n, 4), y_c, q, u_a."""
    Xinv = np.linalg.inv(model.X)
    lo, hi = -model.hover, model.thrust_max - model.hover
    xp = np.zeros(model.n_p) if x0 is None else np.array(x0[:model.n_p], float)
    xc = np.zeros(12)
    xaw = np.zeros(4)
    zs, ycs, qs = np.zeros((n, 4)), np.zeros((n, 4)), np.zeros((n, 4))
    for k in range(n):
        w = np.asarray(w_of_k(k), float)
        y = model.Cy @ xp
        zs[k] = model.Cz @ xp
        yc = model.Cc @ xc + model.Dcy @ y + model.Dcw @ w + xaw
        if saturate:
            ua = np.clip(Xinv @ yc, lo, hi)
            q = yc - model.X @ ua
        else:
            q = np.zeros(4)
        u = yc - q
        xp = model.Ap @ xp + model.Bp @ u
        xc = model.Ac @ xc + model.Bcy @ y + model.Bcw @ w
        if aw is not None:
            xc = xc + aw[1][:12] @ q
            xaw = aw[0] @ q
        ycs[k], qs[k] = yc, q
    return {"z": zs, "y_c": ycs, "q": qs}
