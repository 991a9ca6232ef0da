"""The airframe's own effectiveness (``mixer.effectiveness: airframe``), PX4's
``ActuatorEffectiveness`` of a multicopter or a tilting multicopter, from the airframe file.

Fixed rotors (no servos): the wrench is linear in the rotor thrusts, ``w = B u`` with
``B = Airframe.effectiveness_at()`` (6 x n) [N, N m per N]; on the controlled axes
``X = B[axes]`` and the unconstrained allocation is ``u0 = X^+ y`` (``X^+`` the
pseudo-inverse).

Tilt servos: the wrench is linearised about the actuator state x0 passed in (the node and the
loop pass the previous command; None: hover with the servos at 0), ``w(u) ~ w(x0) + J(x0)
(u - x0)``, J the Jacobian ``Airframe.effectiveness_at(x0)``, and the increment is allocated,
``u0 = x0 + J^+ (y - w(x0))`` (solving ``J u = y`` instead would count the present tilt twice:
the tilt command would alternate from tick to tick).
"""

from __future__ import annotations

import numpy as np

from quad_control.mixer.base import register_effectiveness
from quad_sim.airframe import Airframe


@register_effectiveness("airframe", description="the airframe's own effectiveness")
class AirframeEffectiveness:
    """What every method needs from an airframe: the controlled axes, the effectiveness on them
    (at the actuator state for airframes with servos), the bounds, and q_X on all axes."""

    name = "airframe"

    def __init__(self, airframe: Airframe) -> None:
        self.airframe = airframe
        self.axes = list(airframe.controlled_axes)
        self.free = [a for a in range(6) if a not in self.axes]
        # the same indices as integer arrays (numpy indexes with these faster than with lists)
        self._ai = np.array(self.axes, dtype=np.intp)
        self._fi = np.array(self.free, dtype=np.intp)
        self.lower = airframe.control_lower
        self.upper = airframe.control_upper
        self.linear = not airframe.servos
        #: B (6, n) at hover (servos at 0); constant for fixed rotors
        self.full = airframe.effectiveness_at()
        #: X = B[axes] (k, n) and X^+ (n, k), computed once
        self.matrix = self.full[self.axes]
        self.allocation = np.linalg.pinv(self.matrix)
        # the wrench on the uncontrolled axes can be non-zero only if some actuator acts there
        self._free_rows = self.full[self.free]
        self._free_zero = self.linear and not np.any(self._free_rows)

    def at(self, actuator_state) -> tuple[np.ndarray, np.ndarray]:
        """(X, X^+) on the controlled axes at the actuator state."""
        if self.linear or actuator_state is None:
            return self.matrix, self.allocation
        X = self.airframe.effectiveness_at(actuator_state)[self.axes]
        return X, np.linalg.pinv(X)

    def _about_state(self, actuator_state) -> bool:
        """Whether the wrench is taken as linear about the actuator state x0 (airframes with
        tilt servos): w(u) ~ w(x0) + J(x0) (u - x0). Fixed rotors: w(u) = X u exactly."""
        return not (self.linear or actuator_state is None)

    def solve(self, demand: np.ndarray, actuator_state) -> np.ndarray:
        """u0: the unconstrained allocation of the controlled axes of ``demand`` [N, N m].
        Fixed rotors: u0 = X^+ y. Tilt servos: u0 = x0 + J^+ (y - w(x0)) about the actuator
        state x0 (module docstring)."""
        _, Xi = self.at(actuator_state)
        if not self._about_state(actuator_state):
            return Xi @ demand[self._ai]
        x0 = np.asarray(actuator_state, float)
        w0 = self.airframe.wrench(x0)
        return x0 + Xi @ (demand[self._ai] - w0[self._ai])

    def excess(self, demand: np.ndarray, unsaturated: np.ndarray, u: np.ndarray,
               limited: bool, actuator_state) -> np.ndarray:
        """q_X (6,) [N, N m] = demand - allocated wrench; exactly zero on the controlled axes
        when nothing was limited (u = X^+ y bit for bit). With tilt servos the allocated wrench
        is the linear prediction w(x0) + J(x0) (u - x0) about the actuator state x0."""
        q = np.zeros(6)
        if self._about_state(actuator_state):
            x0 = np.asarray(actuator_state, float)
            J = self.airframe.effectiveness_at(x0)
            w = self.airframe.wrench(x0) + J @ (u - x0)
            if limited:
                q[self._ai] = demand[self._ai] - w[self._ai]
            q[self._fi] = demand[self._fi] - w[self._fi]
            return q
        if limited:
            q[self._ai] = demand[self._ai] - self.matrix @ u
        if self._free_zero:  # nothing acts on those axes: all of their demand is excess
            q[self._fi] = demand[self._fi]
        else:
            q[self._fi] = demand[self._fi] - self._free_rows @ u
        return q

    def flags(self, u: np.ndarray) -> np.ndarray:
        """Per actuator: at (or beyond) a bound. One definition for every mixer and the
        analysis of bags: exact comparisons on the commands sent."""
        return (u <= self.lower) | (u >= self.upper)
