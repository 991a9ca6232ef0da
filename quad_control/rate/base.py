"""The one interface every rate controller implements, and the registry that builds them.

A new rate controller is one new module in this folder that defines a class satisfying
:class:`RateController` and registers it with :func:`register`, plus its test.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class RateController(Protocol):
    """Body-rate controller: rate setpoint and measured rate [rad/s, body FLU] -> torque [N m].

    Attributes
    ----------
    name : str
        Registry name.
    ts : float
        Sampling time [s] the controller was discretised for.
    """

    name: str
    ts: float

    def update(self, rate_sp: np.ndarray, rate: np.ndarray) -> np.ndarray:
        """One sample: torque demand tau_c^d [N m] (3,)."""
        ...

    def inject(self, v_x: np.ndarray) -> None:
        """Add an anti-windup correction to the state after this sample's update
        (x_c+ = A_c x_c + B_c y + v_x). Controllers whose state an AW design does not model
        raise ``NotImplementedError``."""
        ...

    def reset(self) -> None:
        """Return to the initial (zero) state."""
        ...

    @property
    def state(self) -> np.ndarray:
        """Controller state vector (layout documented by each controller)."""
        ...


_REGISTRY: dict[str, Callable[..., RateController]] = {}


def register(name: str) -> Callable[[Callable[..., RateController]], Callable[..., RateController]]:
    """Class decorator: make a rate controller available to :func:`make_rate_controller`."""

    def deco(factory: Callable[..., RateController]) -> Callable[..., RateController]:
        _REGISTRY[name] = factory
        return factory

    return deco


def available() -> list[str]:
    """Names of the registered rate controllers."""
    return sorted(_REGISTRY)


def make_rate_controller(name: str, params: dict, ts: float, **context) -> RateController:
    """Build a registered rate controller and check it satisfies :class:`RateController`."""
    from quad_control.validation import InputError

    if name not in _REGISTRY:
        raise InputError(f"rate_controller: {name!r} unknown, allowed: {available()}")
    ctrl = _REGISTRY[name](params=params, ts=ts, **context)
    if not isinstance(ctrl, RateController):
        raise TypeError(f"rate controller {name!r} does not satisfy the RateController interface")
    return ctrl
