"""A position loop above paper 003's attitude/altitude controllers (in process).

Paper 003's controllers take attitude and altitude references; to fly a position setpoint
(paper 000's step) they need a loop above them. :class:`PositionOuterLoop` is paper 000's
position/velocity loop (5)-(6) (:class:`quad_control.cascade.position.PositionControl`, the
cascade's gains): from the estimated position [m] and velocity [m/s] (world ENU) and the
setpoint in force it builds the attitude reference R_p, whose ZYX Euler angles become
(phi_d, theta_d, psi_d), roll and pitch limited to +-``tilt_max`` (45 deg by default, PX4's
MPC_TILTMAX_AIR: the Euler-angle designs of paper 003 are not meant for larger angles); the
altitude reference z_d is the setpoint's z. So the horizontal motion is the cascade's, and
the attitude and the altitude are the paper-003 controller's.
"""

from __future__ import annotations

import math

import numpy as np

from quad_control.attitude_altitude.base import AttAltReference
from quad_control.cascade.position import PositionControl, PositionGains
from quad_control.loop.stages import SetpointSchedule
from quad_sim.rotation import euler_from_quat
from quad_sim.validation import check_range


class PositionOuterLoop:
    """``reference(t, position, velocity) -> AttAltReference | None`` (None before the first
    setpoint). One position-loop sample per call: call it once per control tick (``ts`` [s]).
    ``tilt_max`` [rad] limits the roll and pitch references."""

    def __init__(self, gains: PositionGains, mass: float, gravity: float, ts: float,
                 setpoints: SetpointSchedule, tilt_max: float = math.radians(45.0)) -> None:
        self.position = PositionControl(gains, mass, gravity, ts)
        self.setpoints = setpoints
        self.tilt_max = check_range("position_outer.tilt_max", tilt_max, 0.0,
                                    math.radians(60.0), lo_open=True)

    def reference(self, t: float, position, velocity) -> AttAltReference | None:
        sp = self.setpoints.at(t)
        if sp is None:
            return None
        p_sp, yaw_sp = sp
        out = self.position.update(position, velocity, p_sp, yaw_sp)
        e = np.array(euler_from_quat(out.attitude), float)
        e[:2] = np.clip(e[:2], -self.tilt_max, self.tilt_max)
        return AttAltReference(e, float(p_sp[2]))
