"""Adaptive integral backstepping control (AIBC) of paper 003, Section 4.2, (20)-(45).

Each axis is the design model y_ddot = a + b u + A of (20): y an Euler angle (roll, pitch,
yaw) or the altitude z, a the gyroscopic term of (10), b = 1 / I (attitude), A an unknown
constant (unmodelled torque / inertia error). With a step reference (y_d_dot = y_d_ddot = 0):

    e1 = y_d - y,  chi1 = int e1 dt,  alpha = c1 e1 + lambda chi1       (21), (26), (27)
    e2 = alpha - y_dot,  chi2 = int e2 dt                                (28), (42)
    u  = (1/b) [(1 - c1^2 + lambda) e1 + (c1 + c2) e2 - c1 lambda chi1 - a - A^]     (34)
    A^_dot = -gamma e2   (A^ = -gamma chi2, (40)-(41))

so that, with A^ = A, the error dynamics are e1_dot = -c1 e1 - lambda chi1 + e2,
e2_dot = -c2 e2 - e1, chi1_dot = e1: characteristic polynomial
s^3 + (c1 + c2) s^2 + (c1 c2 + lambda + 1) s + lambda c2 (:func:`characteristic_polynomial`),
and V = lambda chi1^2 / 2 + e1^2 / 2 + e2^2 / 2 + (A^ - A)^2 / (2 gamma) has
V_dot = -c1 e1^2 - c2 e2^2 (43) (:func:`lyapunov`).

Roll / pitch / yaw: y_dot is the Euler-angle rate (3); a = (I_yy - I_zz)/I_xx theta_dot psi_dot,
(I_zz - I_xx)/I_yy phi_dot psi_dot, (I_xx - I_yy)/I_zz phi_dot theta_dot (45); U2..U4 = I u.

Altitude, with an unknown mass (the second adaptive law): z_ddot = cos phi cos theta U1 / m - g,

    v  = g + (1 - c^2 + lambda) e1 + (c + c2) e2 - c lambda chi1 - A^_z
    U1 = m^ v / (cos phi cos theta),   m^_dot = eta_m e2 v   (m^ projected on
    [mass_bounds] x nominal mass),

which gives e2_dot = -c2 e2 - e1 - (m^ - m) v / m and V + (m^ - m)^2 / (2 m eta_m) decreasing.
A^_z = -gamma_z chi2 is the paper's gamma4 chi8 term of (45) (0 turns it off).

``adaptation: false`` freezes A^ = 0 and m^ = nominal mass (integral backstepping only; the
comparison of the Monte Carlo study). Gains: ``c1``, ``c2``, ``lambda`` [1/s, 1/s, 1/s^2] per
axis, ``gamma`` per axis [1/s^3 per (rad|m)], ``eta_m`` [kg s^2 / m^2 per s]; or
``triple_pole`` [1/s] per axis (> 0 overrides c1, c2, lambda with :func:`triple_pole_gains`).

State ``[chi1 (4), chi2 (4), m^]`` (axes roll, pitch, yaw, altitude).

``anti_windup: true`` (beyond paper 003; off by default): conditional integration and frozen
adaptation on the mixer's excess q_X (:class:`~quad_control.attitude_altitude.base.
SaturationConditioning`). How each memory moves U_i: dU/dchi1 = I c2 lambda (U1: m^ c2 lambda /
(cos phi cos theta)), dU/dchi2 = I gamma (through A^ = -gamma chi2; U1: m^ gamma / (cos phi
cos theta)) and dU1/dm^ = v / (cos phi cos theta); each step (chi1 += e1 dt, chi2 += e2 dt,
m^ += eta_m e2 v dt) is skipped while q_i times its effect on U_i is > 0: the axis was
saturated last tick and the step would ask for more of what the rotors did not deliver (A^
and m^ then hold their last values; the projection of m^ on ``mass_bounds`` still applies).
"""

from __future__ import annotations

import math

import numpy as np

from quad_control.attitude_altitude.base import (
    AttAltEstimate,
    AttAltReference,
    SaturationConditioning,
    anti_windup_param,
    register,
    tilt_factor,
    wrap_angle,
)
from quad_control.params import Param, check_table
from quad_sim.validation import InputError

PARAMS = (
    Param("c1", "float_array", None, "1/s",
          "position-error gain per axis (roll, pitch, yaw, altitude)", lo=0.0, hi=1000.0, length=4,
          lo_open=True),
    Param("c2", "float_array", None, "1/s", "velocity-error gain per axis", lo=0.0, hi=1000.0,
          length=4, lo_open=True),
    Param("lambda", "float_array", None, "1/s^2", "integral gain per axis", lo=0.0, hi=100000.0,
          length=4),
    Param("triple_pole", "float_array", None, "1/s",
          "> 0: c1, c2, lambda of the axis from a triple pole at -p (0: use c1, c2, lambda)",
          lo=0.0, hi=1000.0, length=4),
    Param("gamma", "float_array", None, "1/s^3",
          "adaptation gain of A^ per axis (0: no A^ on that axis)", lo=0.0, hi=1000000.0,
          length=4),
    Param("eta_m", "float", None, "kg s^3/m^2", "adaptation gain of the mass estimate (0: fixed)",
          lo=0.0, hi=1000.0),
    Param("mass_bounds", "float_array", None, "-", "projection of m^ on [lo, hi] x nominal mass",
          lo=0.0, hi=100.0, length=2, lo_open=True),
    Param("integral_limit", "float_array", None, "rad s | m s", "clamp of chi1 and chi2 per axis",
          lo=0.0, hi=1000.0, length=4, lo_open=True),
    Param("adaptation", "bool", None, "-",
          "false: A^ = 0 and m^ = m (integral backstepping only)"),
    anti_windup_param("chi1, chi2 (so A^) and m^"),
)


def triple_pole_gains(p: float) -> tuple[float, float, float]:
    """(c1, c2, lambda) placing the three error-dynamics poles at -p [1/s]: c1 + c2 = 3p,
    c1 c2 + lambda + 1 = 3p^2, lambda c2 = p^3, i.e. (c2 - p)^3 = c2 (the real root > p),
    c1 = 3p - c2, lambda = p^3 / c2. p = 6 gives (10, 8, 27)."""
    if not (math.isfinite(p) and p > 0):
        raise InputError(f"attitude_altitude.aibc.triple_pole: {p}, allowed a finite p > 0")
    c2 = p + 1.0
    for _ in range(100):  # Newton on g(c2) = (c2 - p)^3 - c2 from above the root
        g = (c2 - p) ** 3 - c2
        dg = 3.0 * (c2 - p) ** 2 - 1.0
        step = g / dg
        c2 -= step
        if abs(step) < 1e-14 * c2:
            break
    c1 = 3.0 * p - c2
    if c1 <= 0:
        raise InputError(f"attitude_altitude.aibc.triple_pole: {p} gives c1 = {c1:.4g} <= 0; "
                         "allowed p > 0.77 (c1 > 0)")
    return c1, c2, p ** 3 / c2


def characteristic_polynomial(c1: float, c2: float, lam: float) -> np.ndarray:
    """Coefficients [1, c1 + c2, c1 c2 + lambda + 1, lambda c2] of the error dynamics."""
    return np.array([1.0, c1 + c2, c1 * c2 + lam + 1.0, lam * c2])


def error_matrix(c1: float, c2: float, lam: float) -> np.ndarray:
    """The closed-loop error dynamics d/dt [chi1, e1, e2] = M [chi1, e1, e2] (A^ = A)."""
    return np.array([[0.0, 1.0, 0.0], [-lam, -c1, 1.0], [0.0, -1.0, -c2]])


def lyapunov(chi1: float, e1: float, e2: float, lam: float, a_tilde: float = 0.0,
             gamma: float = math.inf) -> float:
    """V of (37): lambda chi1^2 / 2 + e1^2 / 2 + e2^2 / 2 + A~^2 / (2 gamma)."""
    v = 0.5 * lam * chi1 ** 2 + 0.5 * e1 ** 2 + 0.5 * e2 ** 2
    if a_tilde and math.isfinite(gamma):
        v += 0.5 * a_tilde ** 2 / gamma
    return v


@register("aibc", params=PARAMS)
class AIBC(SaturationConditioning):
    """Paper 003's adaptive integral backstepping controller (see the module docstring)."""

    name = "aibc"

    def __init__(self, params: dict, ts: float, airframe, section: str = "aibc",
                 **_context) -> None:
        p = check_table(f"attitude_altitude.{section}", params, PARAMS, arrays=True,
                        require_all=False)
        self.ts = float(ts)
        self._init_saturation(p["anti_windup"])
        self.c1, self.c2, self.lam = p["c1"].copy(), p["c2"].copy(), p["lambda"].copy()
        for i, pole in enumerate(p["triple_pole"]):
            if pole > 0:
                self.c1[i], self.c2[i], self.lam[i] = triple_pole_gains(float(pole))
        self.adaptation = bool(p["adaptation"])
        self.gamma = p["gamma"] if self.adaptation else np.zeros(4)
        self.eta_m = float(p["eta_m"]) if self.adaptation else 0.0
        lo, hi = (float(x) for x in p["mass_bounds"])
        if lo > 1.0 or hi < 1.0:
            raise InputError(f"attitude_altitude.{section}.mass_bounds: [{lo}, {hi}], allowed "
                             "lo <= 1 <= hi (the nominal mass inside)")
        self.mass = float(airframe.mass)
        self.mass_range = (lo * self.mass, hi * self.mass)
        self.gravity = float(airframe.gravity)
        self.inertia = np.diag(airframe.inertia).astype(float)
        self.limit = p["integral_limit"]
        self._chi1 = np.zeros(4)
        self._chi2 = np.zeros(4)
        self._m_hat = self.mass
        #: e1, e2 of the last sample (for the Lyapunov function)
        self.e1 = np.zeros(4)
        self.e2 = np.zeros(4)

    @property
    def state(self) -> np.ndarray:
        return np.concatenate([self._chi1, self._chi2, [self._m_hat]])

    @property
    def a_hat(self) -> np.ndarray:
        """Adaptive estimates A^ = -gamma chi2 per axis [rad/s^2 | m/s^2]."""
        return -self.gamma * self._chi2

    @property
    def mass_estimate(self) -> float:
        """m^ [kg]."""
        return self._m_hat

    def reset(self) -> None:
        self._chi1[:] = 0.0
        self._chi2[:] = 0.0
        self._m_hat = self.mass
        self.e1[:] = 0.0
        self.e2[:] = 0.0
        self.excess[:] = 0.0

    def update(self, ref: AttAltReference, est: AttAltEstimate, dt: float) -> np.ndarray:
        rates = est.euler_rates
        ydot = np.array([rates[0], rates[1], rates[2], float(est.z_dot)])
        e1 = np.empty(4)
        e1[0:2] = np.asarray(ref.euler[:2], float) - est.euler[:2]
        e1[2] = wrap_angle(float(ref.euler[2]) - float(est.euler[2]))
        e1[3] = float(ref.z) - float(est.z)
        c1, c2, lam = self.c1, self.c2, self.lam
        aw = self.anti_windup
        step = e1 * dt
        if aw:  # dU/dchi1 = I c2 lambda
            step[self.held(c2 * lam * e1)] = 0.0
        self._chi1 = np.clip(self._chi1 + step, -self.limit, self.limit)
        e2 = c1 * e1 + lam * self._chi1 - ydot
        step = e2 * dt
        if aw:  # dU/dchi2 = I gamma
            step[self.held(self.gamma * e2)] = 0.0
        self._chi2 = np.clip(self._chi2 + step, -self.limit, self.limit)
        self.e1, self.e2 = e1, e2
        a_hat = -self.gamma * self._chi2
        acc = (1.0 - c1 ** 2 + lam) * e1 + (c1 + c2) * e2 - c1 * lam * self._chi1 - a_hat
        ix, iy, iz = self.inertia
        gyro = np.array([(iy - iz) / ix * rates[1] * rates[2],
                         (iz - ix) / iy * rates[0] * rates[2],
                         (ix - iy) / iz * rates[0] * rates[1]])
        torque = self.inertia * (acc[:3] - gyro)
        v = self.gravity + acc[3]
        if self.eta_m > 0:
            dm = self.eta_m * e2[3] * v * dt
            if not (aw and self.held(np.array([0.0, 0.0, 0.0, dm * v]))[3]):  # dU1/dm^ ~ v
                m = self._m_hat + dm
                self._m_hat = min(max(m, self.mass_range[0]), self.mass_range[1])
        u1 = self._m_hat * v / tilt_factor(est.euler)
        return np.array([u1, torque[0], torque[1], torque[2]])
