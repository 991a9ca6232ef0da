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
from quad_sim.rotation import euler_from_quat
from quad_sim.validation import check_range, check_vector


class PositionOuterLoop:
    """``reference(t, position, velocity) -> AttAltReference | None`` (None before the first
    setpoint). One position-loop sample per call: call it once per control tick (``ts`` [s]).
    ``setpoints``: the schedule (an object with ``at(t) -> (position [m], yaw [rad]) | None``,
    :class:`quad_control.loop.stages.SetpointSchedule`); ``tilt_max`` [rad] limits the roll
    and pitch references."""

    def __init__(self, gains: PositionGains, mass: float, gravity: float, ts: float,
                 setpoints, tilt_max: float = math.radians(45.0)) -> None:
        self.position = PositionControl(gains, mass, gravity, ts)
        self.setpoints = setpoints
        self.tilt_max = check_range("position_outer.tilt_max", tilt_max, 0.0,
                                    math.radians(60.0), lo_open=True)

    @classmethod
    def from_params(cls, params: dict, mass: float, gravity: float, ts: float,
                    setpoints) -> PositionOuterLoop:
        """From the ``attitude_altitude_controller`` parameters (``kp_pos`` .. ``n_vel`` as the
        cascade's, ``tilt_max_deg``) and the setpoint schedule; InputError naming the key and
        the bound."""
        f = "attitude_altitude_controller"
        v = {k: check_vector(f"{f}.{k}", params[k], 3, 0.0, 1e4)
             for k in ("kp_pos", "kp_vel", "ki_vel", "kd_vel", "n_vel")}
        gains = PositionGains(v["kp_pos"], v["kp_vel"], v["ki_vel"], v["kd_vel"], v["n_vel"])
        return cls(gains, mass, gravity, ts, setpoints,
                   math.radians(float(params["tilt_max_deg"])))

    def reference(self, t: float, position, velocity, setpoint=None) -> AttAltReference | None:
        """The reference of the setpoint in force at ``t`` [s] (``setpoint``: this (position
        [m], yaw [rad]) instead, e.g. a landing's)."""
        sp = self.setpoints.at(t) if setpoint is None else setpoint
        if sp is None:
            return None
        p_sp, yaw_sp = sp
        out = self.position.update(position, velocity, p_sp, yaw_sp)
        e = np.array(euler_from_quat(out.attitude), float)
        e[:2] = np.clip(e[:2], -self.tilt_max, self.tilt_max)
        return AttAltReference(e, float(p_sp[2]))
