"""The registry that builds mixers (control allocation) and checks them against the interface.

A mixer maps a 6-axis body wrench demand ``w_d = (f_x, f_y, f_z, tau_x, tau_y, tau_z)``
[N, N m] (PX4's control axes; paper 000's y_c is ``w_d[2:6]``) to one command per actuator of
the airframe (rotor thrusts [N] within [0, T_max], then servo angles [rad] within their limits),
allocating on the airframe's controlled axes, and reports the saturation excess of paper 000
(18) on every axis,

    q_X = w_d - B(x_a) u        (u the allocated, bounded controls),

which is what an anti-windup filter needs. For the saturated inverse u = sat(X^-1 y_c) this is
exactly (18); for other strategies it is the same definition with their u. The interface is
:class:`quad_control.interfaces.Mixer`; a new strategy is one module in this folder that
registers a class with :func:`register`, plus its test.
"""

from __future__ import annotations

import numpy as np

from quad_control.interfaces import Mixer
from quad_control.registry import Registry
from quad_sim.airframe import Airframe
from quad_sim.validation import InputError, check_range, check_vector

#: The registered mixers (``mixer.strategy``), built as ``factory(airframe)``.
MIXERS: Registry[Mixer] = Registry("mixer", Mixer, "mixer.strategy")
#: Decorator: ``@register("name")`` adds a mixer.
register = MIXERS.register


def available() -> list[str]:
    return MIXERS.names()


def make_mixer(name: str, airframe: Airframe) -> Mixer:
    """Build a registered mixer for an airframe and check it satisfies :class:`Mixer`."""
    return MIXERS.make(name, airframe)


#: The six channels of a wrench demand, as named in error messages.
CHANNELS = ("f_x", "f_y", "f_z", "tau_x", "tau_y", "tau_z")


def check_demand(demand) -> np.ndarray:
    """Validate a 6-axis wrench demand [N, N m] (finite; the mixer limits what it cannot do).
    A NaN or infinite entry is an InputError naming the channel, ``mixer.demand[3] (tau_x)``;
    nothing is allocated (the node keeps the previous command)."""
    try:
        d = np.asarray(demand, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        d = check_vector("mixer.demand", demand, 6)  # raises, naming the field
    if d.size != 6:
        raise InputError(f"mixer.demand: expected 6 entries, got {d.size}")
    if not all(-1e6 <= x <= 1e6 for x in d.tolist()):  # False for NaN and +-inf too
        for i, x in enumerate(d):
            check_range(f"mixer.demand[{i}] ({CHANNELS[i]})", x, -1e6, 1e6)
    return d


class AllocationAxes:
    """What every allocator needs from an airframe: the controlled axes, the effectiveness on
    them (at the actuator state for airframes with servos), the bounds, and q_X on all axes."""

    def __init__(self, airframe: Airframe) -> None:
        self.airframe = airframe
        self.axes = list(airframe.controlled_axes)
        self.free = [a for a in range(6) if a not in self.axes]
        # the same indices as integer arrays (numpy indexes with these faster than with lists)
        self._ai = np.array(self.axes, dtype=np.intp)
        self._fi = np.array(self.free, dtype=np.intp)
        self.lower = airframe.control_lower
        self.upper = airframe.control_upper
        self.fixed = not airframe.servos
        # constant effectiveness (no servos): computed once
        self.effectiveness = airframe.effectiveness_at()[self.axes]
        self.inverse = np.linalg.pinv(self.effectiveness)
        # the wrench on the uncontrolled axes can be non-zero only if some actuator acts there
        self._free_rows = airframe.effectiveness_at()[self.free]
        self._free_zero = self.fixed and not np.any(self._free_rows)

    def at(self, actuator_state) -> tuple[np.ndarray, np.ndarray]:
        """(X, X^+) on the controlled axes at the actuator state."""
        if self.fixed or actuator_state is None:
            return self.effectiveness, self.inverse
        X = self.airframe.effectiveness_at(actuator_state)[self.axes]
        return X, np.linalg.pinv(X)

    def _linear(self, actuator_state) -> bool:
        """Whether the wrench is taken as linear about the actuator state x0 (airframes with
        tilt servos): w(u) ~ w(x0) + J(x0) (u - x0). Fixed rotors: w(u) = X u exactly."""
        return not (self.fixed or actuator_state is None)

    def solve(self, demand: np.ndarray, actuator_state) -> tuple[np.ndarray, np.ndarray]:
        """(X, u0): the unconstrained allocation of the controlled axes of ``demand``. Fixed
        rotors: u0 = X^+ y. Tilt servos: the increment about the actuator state x0,
        u0 = x0 + J^+ (y - w(x0)) (solving J u = y instead would count the present tilt twice:
        the tilt command would alternate from tick to tick)."""
        X, Xi = self.at(actuator_state)
        if not self._linear(actuator_state):
            return X, Xi @ demand[self._ai]
        x0 = np.asarray(actuator_state, float)
        w0 = self.airframe.wrench(x0)
        return X, x0 + Xi @ (demand[self._ai] - w0[self._ai])

    def excess(self, demand: np.ndarray, u: np.ndarray, X: np.ndarray, limited: bool,
               actuator_state) -> np.ndarray:
        """q_X (6,) = demand - allocated wrench; exactly zero on the controlled axes when
        nothing was limited (u = X^+ y bit for bit). With tilt servos the allocated wrench is
        the linear prediction w(x0) + J(x0) (u - x0) about the actuator state x0."""
        q = np.zeros(6)
        if self._linear(actuator_state):
            x0 = np.asarray(actuator_state, float)
            J = self.airframe.effectiveness_at(x0)
            w = self.airframe.wrench(x0) + J @ (u - x0)
            if limited:
                q[self._ai] = demand[self._ai] - w[self._ai]
            q[self._fi] = demand[self._fi] - w[self._fi]
            return q
        if limited:
            q[self._ai] = demand[self._ai] - X @ u
        if self._free_zero:  # nothing acts on those axes: all of their demand is excess
            q[self._fi] = demand[self._fi]
        else:
            q[self._fi] = demand[self._fi] - self._free_rows @ u
        return q

    def flags(self, u: np.ndarray) -> np.ndarray:
        """Per actuator: at (or beyond) a bound. One definition for every mixer and the
        analysis of bags: exact comparisons on the commands sent."""
        return (u <= self.lower) | (u >= self.upper)
