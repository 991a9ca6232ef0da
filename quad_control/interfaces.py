"""The typed interfaces every plug-in satisfies, and the data that crosses them.

Each protocol is ``runtime_checkable``: the registries (:mod:`quad_control.rate`,
:mod:`quad_control.cascade.attitude`, :mod:`quad_control.mixer`) check a new object against it
when a configuration is built, so a plug-in that misses a method is refused with a clear error
at start-up, not in the middle of a run. Optional capabilities are protocols of their own
(:class:`SupportsInjection`, :class:`Linearizable`) and are checked where they are needed (an
anti-windup design needs a rate controller that supports injection).

Conventions: SI units, body axes FLU, world ENU, quaternions (x, y, z, w) body -> world.

Wrench vectors are PX4's six control axes in the order of :attr:`Airframe.wrench_matrix`
(``[f_x, f_y, f_z, tau_x, tau_y, tau_z]`` [N, N m], body axes). Paper 000's demand
``y_c = (T, tau_x, tau_y, tau_z)`` is the sub-vector :data:`YC_AXES` of it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from quad_control.blocks.statespace import DiscreteStateSpace

if TYPE_CHECKING:
    from quad_sim.airframe import Airframe

#: Indices of paper 000's y_c = (f_z, tau_x, tau_y, tau_z) in a 6-axis wrench.
YC_AXES = (2, 3, 4, 5)


def wrench_from_yc(y_c: np.ndarray) -> np.ndarray:
    """6-axis body wrench [N, N m] of a demand y_c = (T, tau_x, tau_y, tau_z)."""
    w = np.zeros(6)
    w[2:6] = y_c
    return w


# ----------------------------------------------------------------------------- rate loop
@runtime_checkable
class RateController(Protocol):
    """Body-rate controller: rate setpoint and measured rate [rad/s, body] -> torque [N m].

    ``ts`` is the sample time the controller was designed for; :meth:`update` gets the time
    that really passed since the previous sample (a whole number of ``ts`` in lockstep, more
    when ticks are skipped in realtime mode) and must use it.
    """

    name: str
    ts: float

    def update(self, rate_sp: np.ndarray, rate: np.ndarray, dt: float) -> np.ndarray:
        """One sample: torque demand tau_c^d (3,) [N m]; ``dt`` [s] since the last sample."""
        ...

    def reset(self) -> None:
        """Return to the initial (zero) state."""
        ...

    @property
    def state(self) -> np.ndarray:
        """Controller state vector (layout documented by each controller)."""
        ...


@runtime_checkable
class SupportsInjection(Protocol):
    """A controller whose state an anti-windup filter may correct: x_c+ = A_c x_c + B_c y + v_x
    (paper 000 (15)); :meth:`inject` is called after the sample's update."""

    def inject(self, v_x: np.ndarray) -> None:
        ...


@runtime_checkable
class Linearizable(Protocol):
    """A controller that gives its own discrete linear model, so that analyses (the AW
    linearisation) compose it instead of re-deriving its equations."""

    def linear_model(self) -> DiscreteStateSpace:
        """Inputs ``[rate_sp (3), rate (3)]`` [rad/s], output torque (3) [N m], state =
        :attr:`RateController.state`, ``dt`` = ``ts``."""
        ...


# ----------------------------------------------------------------------------- attitude loop
@runtime_checkable
class AttitudeController(Protocol):
    """Attitude law: current and desired attitude -> body-rate setpoint [rad/s]."""

    name: str

    def update(self, attitude: np.ndarray, attitude_sp: np.ndarray,
               yaw_rate_ff: float = 0.0) -> np.ndarray:
        """Rate setpoint omega^d (3,) [rad/s, body] from quaternions (x, y, z, w); the yaw-rate
        feed-forward [rad/s] about world z is used by laws that have one (the cascade passes
        it, by keyword, only with ``cascade_controller.yaw_rate_ff``)."""
        ...


@dataclass(frozen=True)
class AttitudeAltitudeReference:
    """What a thrust-and-torque controller tracks: Euler angles (roll, pitch, yaw) [rad] (ZYX)
    and altitude [m] (world z), with their first derivatives [rad/s, m/s]."""

    euler: np.ndarray
    altitude: float
    euler_rate: np.ndarray = field(default_factory=lambda: np.zeros(3))
    climb_rate: float = 0.0


@runtime_checkable
class ThrustTorqueController(Protocol):
    """Attitude and altitude straight to (U1, U2, U3, U4) = (T [N], tau [N m]) (paper 003's
    controllers); it replaces the attitude and rate stages and the altitude part of the
    position loop."""

    name: str
    ts: float

    def update(self, reference: AttitudeAltitudeReference, position: np.ndarray,
               velocity: np.ndarray, attitude: np.ndarray, rate: np.ndarray,
               dt: float) -> np.ndarray:
        """y_c (4,) = (T, tau_x, tau_y, tau_z) from the estimate (world position [m] and
        velocity [m/s], attitude quaternion, body rate [rad/s]); ``dt`` [s] since the last."""
        ...

    def reset(self) -> None:
        ...


# ----------------------------------------------------------------------------- allocation
@dataclass
class Allocation:
    """Result of one allocation.

    ``controls`` holds one command per actuator of the airframe, in its order (rotor thrusts
    [N], then servo angles [rad]); ``q_x`` (6,) is the saturation excess, demanded minus
    allocated wrench ``w_d - B(x_a) u`` on every axis (paper 000 (18) on the y_c axes), exactly
    zero when nothing is limited; ``saturated`` flags each actuator whose command is at (or was
    clipped to) a bound; ``unsaturated`` is the allocation before any limiting.
    """

    controls: np.ndarray
    q_x: np.ndarray
    saturated: np.ndarray
    unsaturated: np.ndarray

    @property
    def any_saturated(self) -> bool:
        return bool(self.saturated.any())


@runtime_checkable
class Mixer(Protocol):
    """Control allocation with saturation over the airframe's actuators (an allocation method
    applied to an :class:`Effectiveness`, :mod:`quad_control.mixer`)."""

    name: str

    def allocate(self, demand: np.ndarray,
                 actuator_state: np.ndarray | None = None) -> Allocation:
        """Commands for the 6-axis body wrench ``demand`` [N, N m]; ``actuator_state`` (the
        actuators' present outputs) for airframes whose effectiveness depends on it."""
        ...


@runtime_checkable
class Effectiveness(Protocol):
    """What a mixer's method allocates with (PX4's ``ActuatorEffectiveness``): the wrench the
    actuators of one airframe make, on its controlled axes, with their bounds.

    ``airframe``: the (nominal) airframe it was built for. ``axes``: the controlled wrench
    axes (indices into ``(f_x, f_y, f_z, tau_x, tau_y, tau_z)``), ``free`` the others.
    ``lower`` / ``upper`` (n,): the bounds of every control (rotor thrusts [N], then servo
    angles [rad]). ``full`` (6, n), ``matrix`` = ``full[axes]`` (k, n) [N or N m per control
    unit] and ``allocation`` (n, k): the effectiveness and the allocation matrix.
    ``linear`` True: the wrench is ``full @ u`` exactly for every u (fixed rotors) and
    ``solve`` is ``allocation @ y`` with ``allocation`` = pinv(``matrix``); False: they hold at
    an operating point (hover, or the actuator state) and ``solve`` allocates about it (a
    method that needs a linear one refuses it).
    """

    name: str
    airframe: Airframe
    axes: list[int]
    free: list[int]
    lower: np.ndarray
    upper: np.ndarray
    linear: bool
    matrix: np.ndarray
    allocation: np.ndarray
    full: np.ndarray

    def solve(self, demand: np.ndarray, actuator_state: np.ndarray | None) -> np.ndarray:
        """u0 (n,): the unconstrained allocation of the controlled axes of the 6-axis
        ``demand`` [N, N m] (before any limiting)."""
        ...

    def excess(self, demand: np.ndarray, unsaturated: np.ndarray, u: np.ndarray,
               limited: bool, actuator_state: np.ndarray | None) -> np.ndarray:
        """q_X (6,) [N, N m]: demanded minus allocated wrench of the bounded controls ``u``
        (``unsaturated`` = :meth:`solve`'s u0), exactly zero on the controlled axes unless
        ``limited``."""
        ...

    def flags(self, u: np.ndarray) -> np.ndarray:
        """Per control: at (or beyond) a bound (the saturation flag of every mixer)."""
        ...


# ----------------------------------------------------------------------------- anti-windup
@runtime_checkable
class AntiWindup(Protocol):
    """Runtime AW filter, paper 000 (17): x_aw+ = B_aw q_X, v = [0; I] x_aw + D_aw q_X."""

    def output(self) -> np.ndarray:
        """v_y (4,) = x_aw: added to y_c = (T_c^d, tau_c^d) of the current sample [N, N m]."""
        ...

    def update(self, q_x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Consume q_X (4,) on the y_c axes of this sample; return (v_x,pos (6,),
        v_x,att (6,)) and advance x_aw."""
        ...


__all__ = [
    "YC_AXES",
    "Allocation",
    "AntiWindup",
    "AttitudeAltitudeReference",
    "AttitudeController",
    "Effectiveness",
    "Linearizable",
    "Mixer",
    "RateController",
    "SupportsInjection",
    "ThrustTorqueController",
    "wrench_from_yc",
]
