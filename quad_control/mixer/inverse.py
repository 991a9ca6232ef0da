"""Saturated inverse allocation of paper 000 (16), (18) (``mixer.method: inverse``):
u = sat(u0), q_X = y_c - X u, with u0 the effectiveness's unconstrained allocation.

With the airframe's effectiveness u0 = X^+ y_c (X on the controlled axes, X^+ its
pseudo-inverse); with tilt servos u0 = x0 + J^+ (y_c - w(x0)) about the actuator state x0 and
q_X = y_c - (w(x0) + J (u - x0)); with a fixed table about hover (``paper001_29``)
u0 = u_h + T (y_c - y_h). sat clips every control to its bounds. Works with every
effectiveness.
"""

from __future__ import annotations

import numpy as np

from quad_control.interfaces import Allocation, Effectiveness
from quad_control.mixer.base import check_demand, register_method


@register_method("inverse", description="clip the unconstrained allocation to the bounds")
class SaturatedInverse:
    """Per-actuator clipping of the unconstrained allocation u0 to [lower, upper]."""

    name = "inverse"

    def __init__(self, effectiveness: Effectiveness) -> None:
        self.effectiveness = effectiveness

    def allocate(self, demand, actuator_state=None) -> Allocation:
        d = check_demand(demand)
        eff = self.effectiveness
        u0 = eff.solve(d, actuator_state)
        u = np.minimum(np.maximum(u0, eff.lower), eff.upper)
        clipped = (u0 < eff.lower) | (u0 > eff.upper)
        q = eff.excess(d, u0, u, bool(clipped.any()), actuator_state)
        return Allocation(controls=u, q_x=q, saturated=clipped | eff.flags(u), unsaturated=u0)
