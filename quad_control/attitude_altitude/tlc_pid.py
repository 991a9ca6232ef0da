"""PID attitude and altitude control of paper 003, Section 4.1.1, Table 1 (TLC tuning).

Four independent loops, one per axis (roll, pitch, yaw, altitude), each

    u_i = Kp_i e_i + Ki_i int(e_i) dt - Kd_i y_dot_i,      e_i = y_d,i - y_i,

with the derivative on the measurement (the Euler-angle rate of paper 003 (3), or z_dot), so a
reference step gives no derivative kick. U2..U4 = u_roll, u_pitch, u_yaw [N m]; the altitude
loop gives U1 = (m g + u_z) / (cos phi cos theta) [N] with the gravity feed-forward
(``gravity_feedforward``), else U1 = u_z + m g (the paper's Fig. 4 does not say; the
integrator carries the weight either way at steady state).

State ``[int e_roll, int e_pitch, int e_yaw, int e_z]`` [rad s, rad s, rad s, m s], each
clamped to +-``integral_limit``.

``anti_windup: true`` (beyond paper 003; off by default): conditional integration on the mixer's
excess q_X (:class:`~quad_control.attitude_altitude.base.SaturationConditioning`). The
integrator of axis i changes U_i by Ki_i e_i dt (U1 by that / (cos phi cos theta) > 0), so its
step is skipped while q_i Ki_i e_i > 0: the axis was saturated last tick and the step would ask
for more of what the rotors did not deliver.

Gains: Kp [N m/rad | N/m], Ki [N m/(rad s) | N/(m s)], Kd [N m s/rad | N s/m]. Table 1 prints
them for the paper's X-Pro; the Tyreus-Luyben rules (:func:`tlc_gains`) Kp = Ku / 2.2,
Ti = 2.2 Pu, Td = Pu / 6.3 reproduce it with Ku = 22.0 / 12.0 / 20.0 and Pu = 0.79 / 0.71 /
2.0 s (roll-pitch / yaw / altitude; Kd within 4 %).
"""

from __future__ import annotations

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

PARAMS = (
    Param("kp", "float_array", None, "N m/rad | N/m",
          "proportional gain per axis (roll, pitch, yaw, altitude)", lo=0.0, hi=10000.0, length=4),
    Param("ki", "float_array", None, "N m/(rad s) | N/(m s)", "integral gain per axis", lo=0.0,
          hi=10000.0, length=4),
    Param("kd", "float_array", None, "N m s/rad | N s/m",
          "derivative gain per axis (on the measured rate)", lo=0.0, hi=1000.0, length=4),
    Param("integral_limit", "float_array", None, "rad s | m s", "clamp of each integrator", lo=0.0,
          hi=1000.0, length=4, lo_open=True),
    Param("gravity_feedforward", "bool", None, "-", "U1 = (m g + u_z) / (cos phi cos theta)"),
    anti_windup_param(),
)


def tlc_gains(ku: float, pu: float) -> tuple[float, float, float]:
    """Tyreus-Luyben PID rules: ultimate gain ``ku`` and period ``pu`` [s] -> (Kp, Ki, Kd)
    with Kp = Ku / 2.2, Ti = 2.2 Pu, Td = Pu / 6.3 (Ki = Kp / Ti, Kd = Kp Td)."""
    kp = ku / 2.2
    return kp, kp / (2.2 * pu), kp * pu / 6.3


@register("tlc_pid", params=PARAMS)
class TlcPID(SaturationConditioning):
    """Paper 003's PID loops (see the module docstring)."""

    name = "tlc_pid"

    def __init__(self, params: dict, ts: float, airframe, section: str = "tlc_pid",
                 **_context) -> None:
        p = check_table(f"attitude_altitude.{section}", params, PARAMS, arrays=True,
                        require_all=False)
        self.ts = float(ts)
        self.kp, self.ki, self.kd = p["kp"], p["ki"], p["kd"]
        self._init_saturation(p["anti_windup"])
        self.limit = p["integral_limit"]
        self.feedforward = bool(p["gravity_feedforward"])
        self.mass = float(airframe.mass)
        self.gravity = float(airframe.gravity)
        self._integ = np.zeros(4)

    @property
    def state(self) -> np.ndarray:
        return self._integ.copy()

    def reset(self) -> None:
        self._integ[:] = 0.0
        self.excess[:] = 0.0

    def errors(self, ref: AttAltReference, est: AttAltEstimate) -> np.ndarray:
        """(e_roll, e_pitch, e_yaw [rad], e_z [m]); the yaw error wrapped to [-pi, pi)."""
        e = np.empty(4)
        e[0:2] = np.asarray(ref.euler[:2], float) - est.euler[:2]
        e[2] = wrap_angle(float(ref.euler[2]) - float(est.euler[2]))
        e[3] = float(ref.z) - float(est.z)
        return e

    def update(self, ref: AttAltReference, est: AttAltEstimate, dt: float) -> np.ndarray:
        e = self.errors(ref, est)
        step = e * dt
        if self.anti_windup:
            step[self.held(self.ki * e)] = 0.0
        self._integ = np.clip(self._integ + step, -self.limit, self.limit)
        rate = np.empty(4)
        rate[0:3] = est.euler_rates
        rate[3] = float(est.z_dot)
        u = self.kp * e + self.ki * self._integ - self.kd * rate
        weight = self.mass * self.gravity
        u1 = ((weight + u[3]) / tilt_factor(est.euler) if self.feedforward else weight + u[3])
        return np.array([u1, u[0], u[1], u[2]])
