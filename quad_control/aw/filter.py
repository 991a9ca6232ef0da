"""Runtime AW filter (17)-(18) of paper 000, implementing the loop's ``AntiWindup`` protocol.

    x_aw+ = B_aw q_X
    v_x   = D_bar q_X            (n_c,) = [v_x,pos (6): velocity-PID integ x,y,z, filt x,y,z;
                                           v_x,att (n_r): the rate controller's states, e.g.
                                           the rate PID's integ r,p,y, filt r,p,y, or C_RP's]
    v_y   = x_aw                 (4,)  = added to (T_c^d, tau_c^d) of the next sample

One object holds the whole filter. Split for the ROS nodes: the **cascade node** applies
``v_x[0:6]`` (``update`` first return value) to its velocity PID and ``v_y[0]`` (thrust row) to
T_c^d; the **rate node** applies ``v_x[6:]`` to its rate controller and ``v_y[1:4]`` (torque
rows) to tau_c^d. Both need the same q_X (from the mixer) and the same x_aw, so either node
may run the filter and publish x_aw, or each node runs its own copy fed by the same q_X (the
state update x_aw+ = B_aw q_X is memoryless in x_aw, so two copies cannot drift apart).
"""

from __future__ import annotations

import numpy as np


class LmiAntiWindup:
    """Static full-authority AW with delayed v_y (17)."""

    def __init__(self, B_aw: np.ndarray, D_bar: np.ndarray, name: str = "aw") -> None:
        self.B_aw = np.asarray(B_aw, float).reshape(4, 4)
        self.D_bar = np.asarray(D_bar, float).reshape(-1, 4)
        if self.D_bar.shape[0] < 7:
            raise ValueError(f"aw filter {name}: D_bar has {self.D_bar.shape[0]} rows, needs 6 "
                             "(velocity PID) + the rate controller's states")
        self.name = name
        self.x_aw = np.zeros(4)

    def reset(self) -> None:
        self.x_aw = np.zeros(4)

    def output(self) -> np.ndarray:
        """v_y (4,) = x_aw [N, N m, N m, N m]."""
        return self.x_aw.copy()

    def update(self, q_x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Consume q_X of this sample; return (v_x,pos, v_x,att) and advance x_aw."""
        q = np.asarray(q_x, float)
        v_x = self.D_bar @ q
        self.x_aw = self.B_aw @ q
        return v_x[:6].copy(), v_x[6:].copy()

    @staticmethod
    def heading_to_world(v_x_pos: np.ndarray, yaw: float) -> np.ndarray:
        """v_x,pos of the design (heading frame) -> the world-frame velocity-PID states.

        The linear model (8)-(15) is derived at psi = 0, where the world x1/x2 axes are the
        heading axes that pitch/roll torques act along. The hover model is the same at any
        heading when written in the heading frame, so at yaw psi the horizontal rows
        [integ_vx, integ_vy] and [filt_vx, filt_vy] of v_x,pos are rotated by R_z(psi) before
        they are added to the world-frame velocity PID (identity at psi = 0). Without it a
        roll-torque excess at psi = 150 deg winds the world-y integrator the wrong way."""
        v = np.array(v_x_pos, float)
        c, s = np.cos(yaw), np.sin(yaw)
        R = np.array([[c, -s], [s, c]])
        v[0:2] = R @ v[0:2]
        v[3:5] = R @ v[3:5]
        return v
