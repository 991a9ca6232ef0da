"""PX4-like rate PID of paper 000 (7): tau_c^d = PI_R(z)(omega^d - omega) - D_R(z) omega.

State layout: ``[integ_x, integ_y, integ_z, filt_x, filt_y, filt_z]`` (the x_c,att rows of
paper 000 (15)); see :mod:`quad_control.blocks.pid` for the realisation. Supports anti-windup
injection and gives its linear model.
"""

from __future__ import annotations

import numpy as np

from quad_control.blocks import DiscreteStateSpace, PIDBlock
from quad_control.params import Param
from quad_control.rate.base import register

#: options of ``type: pid`` (node parameters ``pid.<name>``), per body axis roll, pitch, yaw
PARAMS = (
    Param("kp", "float_array", [0.30, 0.30, 0.25], "N m/(rad/s)",
          "proportional gains roll, pitch, yaw", False, 0.0, 1e6, length=3),
    Param("ki", "float_array", [0.30, 0.30, 0.10], "N m/rad",
          "integral gains roll, pitch, yaw", False, 0.0, 1e6, length=3),
    Param("kd", "float_array", [0.004, 0.004, 0.0], "N m s/rad",
          "derivative gains roll, pitch, yaw", False, 0.0, 1e6, length=3),
    Param("n_filter", "float_array", [100.0, 100.0, 100.0], "rad/s",
          "derivative filter bandwidth roll, pitch, yaw", False, 0.0, 1e9, length=3),
)


@register("pid", params=PARAMS, description="type: pid, paper 000 (7), per body axis.")
class RatePID:
    """Rate PID with gains per body axis.

    Parameters
    ----------
    params : dict
        ``kp`` [N m/(rad/s)], ``ki`` [N m/rad], ``kd`` [N m s/rad], ``n_filter`` [rad/s];
        each a list of three (roll, pitch, yaw).
    ts : float
        Sampling time [s].
    """

    name = "pid"

    def __init__(self, params: dict, ts: float, **_context) -> None:
        self.ts = ts
        self.params = dict(params)
        self.pid = PIDBlock(params["kp"], params["ki"], params["kd"], params["n_filter"], ts,
                            name="rate_controller.pid")

    @property
    def state(self) -> np.ndarray:
        return self.pid.state

    def reset(self) -> None:
        self.pid.reset()

    def update(self, rate_sp: np.ndarray, rate: np.ndarray, dt: float) -> np.ndarray:
        w = np.asarray(rate, float)
        return self.pid.update(np.asarray(rate_sp, float) - w, w, dt)

    def inject(self, v_x: np.ndarray) -> None:
        self.pid.inject(v_x)

    def take_state(self, other: RatePID) -> None:
        """Keep ``other``'s state (a runtime gain change: new gains, same integrators)."""
        self.pid.state = other.pid.state

    def linear_model(self) -> DiscreteStateSpace:
        """Inputs [omega^d (3), omega (3)] -> tau (3): the PID's model with e = omega^d - omega,
        y = omega."""
        m = self.pid.linear_model()
        Id, Z = np.eye(3), np.zeros((3, 3))
        M = np.block([[Id, -Id], [Z, Id]])  # [e; y] = M [omega^d; omega]
        return DiscreteStateSpace(m.A, m.B @ M, m.C, m.D @ M, m.dt)
