"""Linearisation near hover of plant (8)-(10) and controller (11)-(15) of paper 000 at t_s.

Everything is derived from a :class:`~quad_control.loop.configuration.LoopConfig` (airframe,
mixer, cascade gains, the rate controller, sampling time); nothing is typed in. Conventions:
world ENU (z up), body FLU, R = I + S(alpha) with alpha = (phi, theta, psi) small.

Plant (continuous, then exact ZOH at t_s), state x_p (16) = [dx (3), alpha (3), dv (3),
omega (3), u_m (4)]:

    d/dt dx    = dv
    d/dt alpha = omega
    m d/dt dv  = m g S(alpha) e3 + dT_m e3 = m g (theta, -phi, 0) + (0, 0, dT_m)
    J d/dt omega = tau_m
    tau_k d/dt u_m,k = u_k - u_m,k   (actuator lag per wrench channel k; u = (dT, tau) applied)

S(alpha) e3 = alpha x e3 = (theta, -phi, 0): a positive roll tilts the thrust towards -y.
The lag acts on each actuator; when all actuators share one time constant (the X quad: the
rotors' mean of tau_up and tau_down, ``motor_lag="mean"``; ``"up"`` / ``"down"`` / ``"none"``
are available) it acts identically on the wrench u. With actuators of different lags (the
tiltquad: large and small rotors, tilt servos) channel k takes the mean of its actuators' time
constants weighted by their share |X_ka T_ak| of the channel (an approximation; the servos'
structural mode is not modelled). Output y (12) = [dx, alpha, dv, omega]; performance output
z (4) = [x1, x2, x3, psi].

Mixer and saturation, any effectiveness (square X of the X quad, the tiltquad's 4 x 6 table
(29)): the unconstrained allocation about hover is u0 = u_h + T y_c (T = d u0 / d y_c, n_a x 4,
from the mixer's own ``solve``), each actuator is clipped to its bounds, phi = u0 - sat(u0)
(n_a) is the dead zone, q_X = X phi (X = d wrench / d u at hover on the four controlled axes,
4 x n_a) is what the mixer reports, and the applied wrench is u = X T y_c - q_X. For the X quad
T = X^-1 and X T = I (taken exactly).

The rate loop is not re-derived here: its rows are the rate controller's own discrete model
(:meth:`~quad_control.interfaces.Linearizable.linear_model`, inputs [omega^d; omega], n_r
states): the rate PID's PIDBlock realisation (6 states) or a state-space design such as paper
001's C_RP (18, 21 states).

Controller (15), state x_c (6 + n_r) = [integ_v (x, y, z), filt_v (x, y, z), x_r (n_r)] with
the velocity PID's exact PIDBlock realisation (integ+ = integ + k_i t_s e; filt+ = filt +
N t_s (y - filt); out = k_p e + integ - k_d N (y - filt)):

    e_v     = k_p,pos (x^d - x) - v                 (world axes)
    f       = PID_v(e_v, v)                          (f_c^d - m g e3)
    b_p3 = e3 + (f_1, f_2, 0)/(m g) + O(2),  R_p e3 = e3 + (theta_p, -phi_p, 0)
    =>  phi_p = -f_2 / (m g),  theta_p = +f_1 / (m g),  psi_p = psi^d
    omega^d = K_att (alpha_p - alpha)               (2 K q_e,vec with q_e = q^-1 q_p)
    x_r+, tau = the rate controller's model on [omega^d; omega]
    y_c     = (dT_c^d, tau) = (f_3, tau)            (||f_c^d|| = m g + f_3 + O(2))

Paper (13)-(14) print phi_p = +f_2/(m g), theta_p = -f_1/(m g): that is the NED/FRD sign
(thrust along -b3); in ENU/FLU both signs flip, as derived above.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import expm

from quad_control.mixer import make_mixer
from quad_control.rate import make_rate_controller

#: the four subsystems of the hover model (altitude, x2-roll, x1-pitch, yaw): decoupled for
#: per-axis controllers; a controller that couples axes joins them (augmented.components)
SUBSYSTEMS = ("altitude", "x2_roll", "x1_pitch", "yaw")
PLANT_IDX = {
    "altitude": [2, 8, 12],
    "x2_roll": [1, 3, 7, 9, 13],
    "x1_pitch": [0, 4, 6, 10, 14],
    "yaw": [5, 11, 15],
}
#: the velocity PID's states of each subsystem (indices in x_c)
CASCADE_IDX = {"altitude": [2, 5], "x2_roll": [1, 4], "x1_pitch": [0, 3], "yaw": []}
#: the body axis (roll 0, pitch 1, yaw 2) of each subsystem's rate loop
RATE_AXIS = {"x2_roll": 0, "x1_pitch": 1, "yaw": 2}
#: index of the subsystem's channel in u / y_c / x_aw / z / w
CHANNEL = {"altitude": 2, "x2_roll": 1, "x1_pitch": 0, "yaw": 3}  # in z and w
INPUT = {"altitude": 0, "x2_roll": 1, "x1_pitch": 2, "yaw": 3}  # in u, y_c, x_aw

PLANT_STATES = ("x1", "x2", "x3", "phi", "theta", "psi", "v1", "v2", "v3", "p", "q", "r",
                "uT", "utau1", "utau2", "utau3")
CASCADE_STATES = ("integ_vx", "integ_vy", "integ_vz", "filt_vx", "filt_vy", "filt_vz")
#: the rate PID's states (its linear model's order)
PID_STATES = ("integ_p", "integ_q", "integ_r", "filt_p", "filt_q", "filt_r")
#: x_c of the rate PID (paper 000 (15))
CTRL_STATES = CASCADE_STATES + PID_STATES


@dataclass
class LinearModel:
    """Discrete plant (10) and controller (15) at ts, with the mixer's linear saturation model."""

    ts: float
    Ap: np.ndarray  # (16, 16)
    Bp: np.ndarray  # (16, 4)   input u = (dT, tau) applied
    Cy: np.ndarray  # (12, 16)  y = [dx, alpha, dv, omega]
    Cz: np.ndarray  # (4, 16)   z = [x1, x2, x3, psi]
    Ac: np.ndarray  # (n_c, n_c)
    Bcy: np.ndarray  # (n_c, 12)
    Bcw: np.ndarray  # (n_c, 4)  w = [x1^d, x2^d, x3^d, psi^d]
    Cc: np.ndarray  # (4, n_c)
    Dcy: np.ndarray  # (4, 12)
    Dcw: np.ndarray  # (4, 4)
    X: np.ndarray  # (4, n_a) d wrench / d u at hover, on (f_z, tau)
    T: np.ndarray  # (n_a, 4) the allocation about hover, u0 - u_h = T y_c
    lower: np.ndarray  # (n_a,) actuator bounds about hover [N, rad] (< 0)
    upper: np.ndarray  # (n_a,) (> 0)
    channel_tau: np.ndarray  # (4,) [s] lag per wrench channel (0: none)
    ctrl_states: tuple[str, ...] = CTRL_STATES
    info: dict = field(default_factory=dict)

    @property
    def bounds(self) -> np.ndarray:
        """Symmetric actuator bounds about hover, min(u_h - lower, upper - u_h) [N, rad]."""
        return np.minimum(-self.lower, self.upper)

    @property
    def n_p(self) -> int:
        return self.Ap.shape[0]

    @property
    def n_c(self) -> int:
        return self.Ac.shape[0]

    @property
    def n_a(self) -> int:
        return self.X.shape[1]

    @property
    def n_r(self) -> int:
        """States of the rate controller (x_c = [velocity PID (6), rate controller])."""
        return self.n_c - len(CASCADE_STATES)

    @property
    def M(self) -> np.ndarray:
        """X T (4 x 4): the wrench the unconstrained allocation applies per unit of y_c
        (the identity for an exact inverse, as the X quad's)."""
        M = self.X @ self.T
        return np.eye(4) if np.abs(M - np.eye(4)).max() <= 1e-9 else M

    def closed_loop(self):
        """Unconstrained loop (u = M y_c): state [x_p; x_c], input w; returns (A, B, Cz, Cyc)."""
        np_, nc = self.n_p, self.n_c
        BpM = self.Bp @ self.M
        A = np.zeros((np_ + nc, np_ + nc))
        A[:np_, :np_] = self.Ap + BpM @ self.Dcy @ self.Cy
        A[:np_, np_:] = BpM @ self.Cc
        A[np_:, :np_] = self.Bcy @ self.Cy
        A[np_:, np_:] = self.Ac
        B = np.vstack([BpM @ self.Dcw, self.Bcw])
        Cz = np.hstack([self.Cz, np.zeros((4, nc))])
        Cyc = np.hstack([self.Dcy @ self.Cy, self.Cc])
        return A, B, Cz, Cyc

    def saturate(self, y_c: np.ndarray, symmetric: bool = False) -> tuple[np.ndarray,
                                                                          np.ndarray]:
        """(phi, q_X) of a demand y_c: the dead zone of u0 - u_h = T y_c in the actuator
        bounds (the true ones [lower, upper], or the symmetric ``bounds``) and q_X = X phi."""
        v = self.T @ y_c
        lo, hi = (-self.bounds, self.bounds) if symmetric else (self.lower, self.upper)
        phi = v - np.clip(v, lo, hi)
        return phi, self.X @ phi


def zoh(Ac: np.ndarray, Bc: np.ndarray, ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation."""
    n, m = Bc.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = Ac
    M[:n, n:] = Bc
    E = expm(M * ts)
    return E[:n, :n], E[:n, n:]


def actuator_time_constants(airframe, motor_lag: str = "mean") -> np.ndarray:
    """Lag [s] of each actuator (rotors, then tilt servos): a rotor's mean of tau_up and
    tau_down (``motor_lag`` "mean"), either of them ("up", "down"), or none ("none": zeros);
    a servo's position time constant."""
    if motor_lag not in ("mean", "up", "down", "none"):
        raise ValueError(f"motor_lag: {motor_lag!r}, allowed mean, up, down, none")
    rot = [{"mean": 0.5 * (r.tau_up + r.tau_down), "up": r.tau_up, "down": r.tau_down,
            "none": 0.0}[motor_lag] for r in airframe.rotors]
    srv = [0.0 if motor_lag == "none" else airframe.rotors[i].tilt.time_constant
           for i in airframe.servos]
    return np.array(rot + srv, float)


def motor_time_constant(airframe, motor_lag: str = "mean") -> float:
    """The rotors' common lag [s] (their mean): what one lag for every channel means."""
    up = float(np.mean([r.tau_up for r in airframe.rotors]))
    dn = float(np.mean([r.tau_down for r in airframe.rotors]))
    return {"mean": 0.5 * (up + dn), "up": up, "down": dn, "none": 0.0}[motor_lag]


def allocation_about_hover(mixer, airframe) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(X, T, u_h): the effectiveness on the controlled axes at hover (4 x n_a), the mixer's
    unconstrained allocation about hover d u0 / d y_c (n_a x 4, by unit differences: it is
    affine) and the hover controls u_h."""
    eff = mixer.effectiveness
    axes = list(eff.axes)
    if len(axes) != 4:
        raise ValueError(f"linearize: the mixer controls {len(axes)} axes; the AW model needs "
                         "four (f_z, tau_x, tau_y, tau_z)")
    u_h = np.asarray(airframe.hover_controls, float)
    X = airframe.effectiveness_at(u_h)[axes]
    d0 = np.zeros(6)
    d0[2] = airframe.mass * airframe.gravity
    base = eff.solve(d0, u_h)
    T = np.zeros((u_h.size, 4))
    for k, a in enumerate(axes):
        d = d0.copy()
        d[a] += 1.0
        T[:, k] = eff.solve(d, u_h) - base
    return X, T, u_h


def channel_time_constants(tau_a: np.ndarray, X: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Lag [s] of each wrench channel: the common one when all actuators share it, else the
    mean of the actuators' lags weighted by their share |X_ka T_ak| of channel k."""
    if np.all(tau_a == tau_a[0]):
        return np.full(4, float(tau_a[0]))
    share = np.abs(X * T.T)  # (4, n_a)
    return share @ tau_a / share.sum(axis=1)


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
    if abs(rlm.dt - ts) > 1e-12 or (rlm.ninputs, rlm.noutputs) != (6, 3):
        raise ValueError(f"linearize: rate controller {config.rate_type!r} has a model at dt = "
                         f"{rlm.dt} s with {rlm.ninputs} inputs and {rlm.noutputs} outputs; "
                         f"the AW model needs [omega^d, omega] -> tau at ts = {ts} s")
    n_r = rlm.nstates
    m, g = af.mass, af.gravity
    J = af.inertia
    X, T, u_h = allocation_about_hover(make_mixer(config.mixer, af), af)
    tau = channel_time_constants(actuator_time_constants(af, motor_lag), X, T)

    # ---- continuous plant
    A = np.zeros((16, 16))
    B = np.zeros((16, 4))
    A[0:3, 6:9] = np.eye(3)
    A[3:6, 9:12] = np.eye(3)
    A[6, 4] = g  # v1' = g theta
    A[7, 3] = -g  # v2' = -g phi
    Jinv = np.linalg.inv(J)
    out = np.zeros((4, 16))  # the applied wrench (dT, tau) as the plant feels it
    for k in range(4):
        if tau[k] > 0:  # lagged: u_m,k drives the body
            out[k, 12 + k] = 1.0
            A[12 + k, 12 + k] = -1.0 / tau[k]
            B[12 + k, k] = 1.0 / tau[k]
        else:  # no lag: the u_m state is unused (kept at zero for one layout)
            B[8, 0] += 1.0 / m if k == 0 else 0.0
            B[9:12, k] += Jinv[:, k - 1] if k else 0.0
    A[8, :] += out[0] / m
    A[9:12, :] += Jinv @ out[1:4]
    Ap, Bp = zoh(A, B, ts)
    Cy = np.zeros((12, 16))
    Cy[:, :12] = np.eye(12)
    Cz = np.zeros((4, 16))
    Cz[0:3, 0:3] = np.eye(3)
    Cz[3, 5] = 1.0

    # ---- controller: linear maps of s = [x_c (6 + n_r), y (12), w (4)]
    g_ = cp.gains
    kpp = np.asarray(g_.kp_pos, float)
    kpv, kiv, kdv, nv = (np.asarray(a, float) for a in (g_.kp_vel, g_.ki_vel, g_.kd_vel, g_.n_vel))
    kpa = np.asarray(cp.kp_att, float)
    nc = 6 + n_r
    ns = nc + 16
    Xc = np.zeros((nc, ns))
    Xc[:, :nc] = np.eye(nc)
    Iv, Fv = Xc[0:3], Xc[3:6]
    Y = np.zeros((12, ns))
    Y[:, nc:nc + 12] = np.eye(12)
    P, AL, V, OM = Y[0:3], Y[3:6], Y[6:9], Y[9:12]
    Wm = np.zeros((4, ns))
    Wm[:, nc + 12:] = np.eye(4)
    xd, psid = Wm[0:3], Wm[3:4]
    e_v = kpp[:, None] * (xd - P) - V
    f = kpv[:, None] * e_v + Iv - (kdv * nv)[:, None] * (V - Fv)
    alpha_p = np.vstack([-f[1:2] / (m * g), f[0:1] / (m * g), psid])
    omega_d = kpa[:, None] * (alpha_p - AL)
    # the rate controller's own discrete model: inputs [omega^d; omega], state x_r
    xr, ur = Xc[6:], np.vstack([omega_d, OM])
    torque = rlm.C @ xr + rlm.D @ ur
    yc = np.vstack([f[2:3], torque])
    nxt = np.vstack([
        Iv + (kiv * ts)[:, None] * e_v,
        Fv + (nv * ts)[:, None] * (V - Fv),
        rlm.A @ xr + rlm.B @ ur,
    ])
    names = CASCADE_STATES + (PID_STATES if config.rate_type == "pid"
                              else tuple(f"x_r{i}" for i in range(n_r)))
    lo = af.control_lower - u_h
    hi = af.control_upper - u_h
    return LinearModel(
        ts=ts, Ap=Ap, Bp=Bp, Cy=Cy, Cz=Cz,
        Ac=nxt[:, :nc], Bcy=nxt[:, nc:nc + 12], Bcw=nxt[:, nc + 12:],
        Cc=yc[:, :nc], Dcy=yc[:, nc:nc + 12], Dcw=yc[:, nc + 12:],
        X=X, T=T, lower=lo, upper=hi, channel_tau=tau, ctrl_states=names,
        info={"motor_lag": motor_lag, "airframe": af.name, "rate_type": config.rate_type,
              "mixer": config.mixer.effectiveness},
    )


def simulate_linear(model: LinearModel, w_of_k, n: int, saturate: bool = True,
                    aw=None, x0=None):
    """Discrete loop at ts: y_c(k) from x(k), the applied wrench u = M y_c - q_X with
    q_X = X phi, phi the dead zone of T y_c in the true (asymmetric) actuator bounds, or
    u = M y_c; optional AW matrices ``aw = (B_aw, D_aw)`` with D_aw ((n_c + 4) x 4) =
    [D_bar; 0]. Returns dict of z (n, 4), y_c, q."""
    M = model.M
    nc = model.n_c
    xp = np.zeros(model.n_p) if x0 is None else np.array(x0[:model.n_p], float)
    xc = np.zeros(nc)
    xaw = np.zeros(4)
    zs, ycs, qs = np.zeros((n, 4)), np.zeros((n, 4)), np.zeros((n, 4))
    for k in range(n):
        w = np.asarray(w_of_k(k), float)
        y = model.Cy @ xp
        zs[k] = model.Cz @ xp
        yc = model.Cc @ xc + model.Dcy @ y + model.Dcw @ w + xaw
        q = model.saturate(yc)[1] if saturate else np.zeros(4)
        u = M @ yc - q
        xp = model.Ap @ xp + model.Bp @ u
        xc = model.Ac @ xc + model.Bcy @ y + model.Bcw @ w
        if aw is not None:
            xc = xc + aw[1][:nc] @ q
            xaw = aw[0] @ q
        ycs[k], qs[k] = yc, q
    return {"z": zs, "y_c": ycs, "q": qs}
