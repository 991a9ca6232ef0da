"""Position loop of paper 000 (5)-(6): P on position, PI + filtered D on velocity.

    e_v   = k_p^o (x^d - x) - v                            (sign as in (11): x^d - x)
    f_c^d = PI_x(z) e_v - D_x(z) v + m g e3                [N, world ENU]
    T_c^d = ||f_c^d||                                      [N]

Construction of the attitude reference R_p (printed (6) is garbled; this is the construction
that the legible parts of (6) and the text describe, the one of PX4 and Lee et al.):

    b_p3 = f_c^d / ||f_c^d||
    b_d1 = (cos psi^d, sin psi^d, 0)
    b_p2 = (b_p3 x b_d1) / ||b_p3 x b_d1||
    b_p1 = b_p2 x b_p3
    R_p  = [b_p1  b_p2  b_p3]

For b_p3 = e3 this gives R_p = Rz(psi^d). When b_p3 is parallel to b_d1 (90 deg tilt towards the
heading) the cross product vanishes; R_p then keeps the previous b_p2 projected orthogonal to
b_p3 (a measure-zero case, documented rather than hidden).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quad_control.blocks.pid import PIDBlock
from quad_sim.rotation import rot_to_quat
from quad_sim.validation import InputError, check_vector


@dataclass(frozen=True)
class PositionGains:
    """Gains of (5). Units: kp_pos [1/s]; kp_vel [N/(m/s)]; ki_vel [N/m]; kd_vel [N s/m];
    n_vel [rad/s] (derivative filter)."""

    kp_pos: np.ndarray
    kp_vel: np.ndarray
    ki_vel: np.ndarray
    kd_vel: np.ndarray
    n_vel: np.ndarray


@dataclass
class PositionOutput:
    """One position-loop sample."""

    force: np.ndarray  # f_c^d [N], world ENU (without v_y)
    thrust: float  # T_c^d = ||f_c^d|| [N]
    attitude: np.ndarray  # R_p as quaternion (x, y, z, w)
    rotation: np.ndarray  # R_p (3x3)


class PositionControl:
    """Position/velocity loop (5) and attitude-reference construction (6).

    Parameters
    ----------
    gains : PositionGains
    mass : float
        Vehicle mass [kg] used in the feed-forward m g e3.
    gravity : float
        [m/s^2]
    ts : float
        Sampling time [s].
    """

    def __init__(self, gains: PositionGains, mass: float, gravity: float, ts: float) -> None:
        self.gains = gains
        self.mass = mass
        self.gravity = gravity
        self.ts = ts
        self.kp_pos = check_vector("position.kp_pos", gains.kp_pos, 3, 0.0, 1e3)
        self.velocity_pid = PIDBlock(gains.kp_vel, gains.ki_vel, gains.kd_vel, gains.n_vel, ts,
                                     name="position.velocity")
        self._b2_prev = np.array([0.0, 1.0, 0.0])

    @property
    def state(self) -> np.ndarray:
        """x_c,pos = [integ_v (3), filt_v (3)] (paper 000 (15) rows of the velocity PIDs)."""
        return self.velocity_pid.state

    def set_gains(self, gains: PositionGains) -> None:
        """New gains, same states (integrators, D filters and the previous b_p2)."""
        self.kp_pos = check_vector("position.kp_pos", gains.kp_pos, 3, 0.0, 1e3)
        self.velocity_pid.set_gains(PIDBlock(gains.kp_vel, gains.ki_vel, gains.kd_vel,
                                             gains.n_vel, self.ts, name="position.velocity"))
        self.gains = gains

    def reset(self, velocity: np.ndarray | None = None) -> None:
        self.velocity_pid.reset(velocity)

    def inject(self, v_x: np.ndarray) -> None:
        """Anti-windup state correction v_x,pos (6,), added after this sample's update."""
        self.velocity_pid.inject(v_x)

    def update(self, position: np.ndarray, velocity: np.ndarray, position_sp: np.ndarray,
               yaw_sp: float) -> PositionOutput:
        """One sample of (5)-(6). Inputs in metres, m/s, rad."""
        x = np.asarray(position, float)
        v = np.asarray(velocity, float)
        xd = np.asarray(position_sp, float)
        if not (np.isfinite(xd).all() and math.isfinite(yaw_sp)):
            raise InputError(f"position setpoint: {xd.tolist()}, yaw {yaw_sp}: must be finite")
        e_v = self.kp_pos * (xd - x) - v
        f = self.velocity_pid.update(e_v, v)
        f = f + np.array([0.0, 0.0, self.mass * self.gravity])
        norm = math.sqrt(f.dot(f))  # = np.linalg.norm(f), bit for bit
        R = self.attitude_reference(f, yaw_sp)
        return PositionOutput(force=f, thrust=norm, attitude=rot_to_quat(R), rotation=R)

    def descend(self, velocity: np.ndarray, descend_speed: float, yaw_sp: float
                ) -> PositionOutput:
        """The mo-cap-lost failsafe: level attitude at heading ``yaw_sp`` [rad], vertical speed
        ``-descend_speed`` [m/s] tracked by the z velocity PID on ``velocity`` (the
        IMU-propagated estimate [m/s]). The horizontal PIDs see zero error (their states are
        kept) and their force is not applied."""
        v = np.asarray(velocity, float)
        e_v = np.array([0.0, 0.0, -float(descend_speed) - v[2]])
        f = self.velocity_pid.update(e_v, v)
        f = np.array([0.0, 0.0, float(f[2]) + self.mass * self.gravity])
        R = self.attitude_reference(f, yaw_sp)
        return PositionOutput(force=f, thrust=float(np.linalg.norm(f)), attitude=rot_to_quat(R),
                              rotation=R)

    def attitude_reference(self, force: np.ndarray, yaw_sp: float) -> np.ndarray:
        """R_p of (6) from the desired force [N] and heading [rad].

        Plain floats for the cross products (the same products and differences as
        ``np.cross``); the norms stay numpy dot products (``np.linalg.norm``'s own arithmetic,
        fused multiply-adds where the BLAS uses them), so the result is bit for bit the one of
        the array formulation."""
        force = np.asarray(force, float)
        norm = math.sqrt(force.dot(force))
        b3 = force / norm if norm > 1e-9 else np.array([0.0, 0.0, 1.0])
        a0, a1, a2 = b3.tolist()
        c0, s0 = math.cos(yaw_sp), math.sin(yaw_sp)
        # b3 x (cos, sin, 0)
        c = np.array([a1 * 0.0 - a2 * s0, a2 * c0 - a0 * 0.0, a0 * s0 - a1 * c0])
        cn = math.sqrt(c.dot(c))
        if cn > 1e-9:
            b2 = c / cn
        else:
            b2 = self._b2_prev - b3 * float(b3 @ self._b2_prev)
            b2 /= np.linalg.norm(b2)
        self._b2_prev = b2
        d0, d1, d2 = b2.tolist()
        # b1 = b2 x b3
        e0, e1, e2 = d1 * a2 - d2 * a1, d2 * a0 - d0 * a2, d0 * a1 - d1 * a0
        return np.array([[e0, d0, a0], [e1, d1, a1], [e2, d2, a2]])
