"""Saturated inverse allocation of paper 000 (16), (18): u = sat(X^-1 y_c), q_X = y_c - X u."""

from __future__ import annotations

import numpy as np

from quad_control.mixer.base import Allocation, check_demand, register
from quad_sim.airframe import Airframe


@register("inverse")
class SaturatedInverse:
    """Per-rotor clipping of X^-1 y_c to [0, T_max]."""

    name = "inverse"

    def __init__(self, airframe: Airframe) -> None:
        self.effectiveness = airframe.effectiveness
        self.inverse = airframe.effectiveness_inverse
        self.upper = airframe.thrust_max

    def allocate(self, demand) -> Allocation:
        y = check_demand(demand)
        u0 = self.inverse @ y
        u = np.minimum(np.maximum(u0, 0.0), self.upper)
        clipped = (u0 < 0.0) | (u0 > self.upper)
        # q_X is exactly zero when nothing clips (u == u0 bit for bit).
        q = y - self.effectiveness @ u if clipped.any() else np.zeros(4)
        sat = clipped | (u <= 0.0) | (u >= self.upper)
        return Allocation(thrusts=u, q_x=q, saturated=sat, unsaturated=u0)
