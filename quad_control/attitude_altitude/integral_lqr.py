"""Integral LQR attitude and altitude control of paper 003, Section 4.1.2, (11)-(19).

Per axis the design model is the double integrator of (18) with an integrator added,

    x = [chi, e, e_dot],  chi = int e dt,  e = y_d - y,
    x_dot = A x + B u,  A = [[0, 1, 0], [0, 0, 1], [0, 0, 0]],  B = [0, 0, -b]^T,

with b = 1 / I_xx, 1 / I_yy, 1 / I_zz (u = U2, U3, U4 [N m]) and, for the altitude,
b = 1 / m with U1 = (m g + u) / (cos phi cos theta) (the weight and the tilt are fed forward,
so u is the force beyond hover along the vertical). Bryson's rule (16) gives
Q = diag(1 / chi_max^2, 1 / e_max^2, 1 / e_dot_max^2), R = 1 / u_max^2; K = R^-1 B^T P with P
from the continuous algebraic Riccati equation (14) (scipy). The law u = -K x runs at the
control rate: chi is integrated by forward Euler over the elapsed ``dt`` (the zero-order-hold
discretisation of the integrator state), e_dot = -y_dot (steps: y_d_dot = 0) from the measured
rate. ``discrete: true`` uses the discrete-time LQR of the ZOH model at ``ts`` instead (DARE).

State ``[chi_roll, chi_pitch, chi_yaw, chi_z]``, each clamped to +-``integral_limit``.

``anti_windup: true`` (beyond paper 003; off by default): conditional integration on the mixer's
excess q_X (:class:`~quad_control.attitude_altitude.base.SaturationConditioning`). A step
chi += e dt changes u by -K_chi e dt (-K_chi > 0: the integral gain), so it is skipped while
-q_i K_chi,i e_i > 0: the axis was saturated last tick and the step would ask for more of what
the rotors did not deliver.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm, solve_continuous_are, solve_discrete_are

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

PARAMS = (
    Param("chi_max", "float_array", None, "rad s | m s",
          "Bryson: largest acceptable integral of the error per axis "
          "(roll, pitch, yaw, altitude)", lo=0.0, hi=1000.0, length=4, lo_open=True),
    Param("e_max", "float_array", None, "rad | m", "Bryson: largest acceptable error", lo=0.0,
          hi=1000.0, length=4, lo_open=True),
    Param("edot_max", "float_array", None, "rad/s | m/s", "Bryson: largest acceptable error rate",
          lo=0.0, hi=1000.0, length=4, lo_open=True),
    Param("u_max", "float_array", None, "N m | N",
          "Bryson: largest acceptable input (U2, U3, U4, U1 beyond " "hover)", lo=0.0, hi=10000.0,
          length=4, lo_open=True),
    Param("integral_limit", "float_array", None, "rad s | m s", "clamp of each integrator", lo=0.0,
          hi=1000.0, length=4, lo_open=True),
    Param("discrete", "bool", None, "-",
          "true: discrete LQR (DARE) of the ZOH model at ts; false: the" " CARE gains of (14)"),
    anti_windup_param(),
)

A3 = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])


def axis_model(b: float) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of one axis' integral design model with input gain ``b``."""
    return A3.copy(), np.array([[0.0], [0.0], [-float(b)]])


def bryson(chi_max: float, e_max: float, edot_max: float, u_max: float):
    """Bryson's rule (16): Q = diag(1 / x_max^2), R = 1 / u_max^2."""
    return (np.diag([1.0 / chi_max ** 2, 1.0 / e_max ** 2, 1.0 / edot_max ** 2]),
            np.array([[1.0 / u_max ** 2]]))


def lqr_gain(b: float, q: np.ndarray, r: np.ndarray, ts: float | None = None) -> np.ndarray:
    """K (1, 3) of one axis: CARE (``ts`` None) or the DARE of the ZOH model at ``ts`` [s]."""
    a, bb = axis_model(b)
    if ts is None:
        p = solve_continuous_are(a, bb, q, r)
        return np.linalg.solve(r, bb.T @ p)
    m = np.zeros((4, 4))
    m[:3, :3], m[:3, 3:] = a * ts, bb * ts
    e = expm(m)
    ad, bd = e[:3, :3], e[:3, 3:]
    # the continuous cost sampled at ts (first-order): Q ts, R ts
    p = solve_discrete_are(ad, bd, q * ts, r * ts)
    return np.linalg.solve(r * ts + bd.T @ p @ bd, bd.T @ p @ ad)


@register("integral_lqr", params=PARAMS)
class IntegralLQR(SaturationConditioning):
    """Paper 003's integral LQR (see the module docstring). ``gains`` (4, 3): K per axis."""

    name = "integral_lqr"

    def __init__(self, params: dict, ts: float, airframe, section: str = "integral_lqr",
                 **_context) -> None:
        p = check_table(f"attitude_altitude.{section}", params, PARAMS, arrays=True,
                        require_all=False)
        self.ts = float(ts)
        self._init_saturation(p["anti_windup"])
        self.mass = float(airframe.mass)
        self.gravity = float(airframe.gravity)
        inertia = np.diag(airframe.inertia)
        self.b = np.array([1.0 / inertia[0], 1.0 / inertia[1], 1.0 / inertia[2], 1.0 / self.mass])
        self.limit = p["integral_limit"]
        self.discrete = bool(p["discrete"])
        self.gains = np.zeros((4, 3))
        for i in range(4):
            q, r = bryson(p["chi_max"][i], p["e_max"][i], p["edot_max"][i], p["u_max"][i])
            self.gains[i] = lqr_gain(self.b[i], q, r, self.ts if self.discrete else None)[0]
        self._chi = np.zeros(4)

    @property
    def state(self) -> np.ndarray:
        return self._chi.copy()

    def reset(self) -> None:
        self._chi[:] = 0.0
        self.excess[:] = 0.0

    def update(self, ref: AttAltReference, est: AttAltEstimate, dt: float) -> np.ndarray:
        e = np.empty(4)
        e[0:2] = np.asarray(ref.euler[:2], float) - est.euler[:2]
        e[2] = wrap_angle(float(ref.euler[2]) - float(est.euler[2]))
        e[3] = float(ref.z) - float(est.z)
        step = e * dt
        if self.anti_windup:
            step[self.held(-self.gains[:, 0] * e)] = 0.0
        self._chi = np.clip(self._chi + step, -self.limit, self.limit)
        edot = np.empty(4)
        edot[0:3] = -est.euler_rates
        edot[3] = -float(est.z_dot)
        k = self.gains
        u = -(k[:, 0] * self._chi + k[:, 1] * e + k[:, 2] * edot)
        u1 = (self.mass * self.gravity + u[3]) / tilt_factor(est.euler)
        return np.array([u1, u[0], u[1], u[2]])
