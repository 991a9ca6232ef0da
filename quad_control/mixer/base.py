"""The one interface every mixer (control allocation) implements.

A mixer maps the demand y_c = (T_c^d [N], tau_c^d [N m] (3)) to rotor thrust commands within
[0, T_max] and reports the saturation excess of paper 000 (18),

    q_X = y_c - X u        (u the allocated, bounded thrusts),

which is what an anti-windup filter needs. For the saturated inverse u = sat(X^-1 y_c) this is
exactly (18); for other strategies it is the same definition with their u.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from quad_sim.airframe import Airframe
from quad_sim.validation import InputError, check_vector


@dataclass
class Allocation:
    """Result of one allocation."""

    thrusts: np.ndarray  # rotor thrust commands [N], each in [0, T_max]
    q_x: np.ndarray  # saturation excess (4,): [N, N m, N m, N m]
    saturated: np.ndarray  # bool per rotor: at (or clipped to) a bound
    unsaturated: np.ndarray  # X^-1 y_c before any limiting [N]

    @property
    def any_saturated(self) -> bool:
        return bool(self.saturated.any())


@runtime_checkable
class Mixer(Protocol):
    """Control allocation with saturation."""

    name: str
    effectiveness: np.ndarray

    def allocate(self, demand: np.ndarray) -> Allocation:
        """Rotor thrusts for y_c = (T, tau_x, tau_y, tau_z) [N, N m]."""
        ...


_REGISTRY: dict[str, Callable[[Airframe], Mixer]] = {}


def register(name: str):
    """Class decorator: make a mixer available to :func:`make_mixer`."""

    def deco(cls):
        _REGISTRY[name] = cls
        return cls

    return deco


def available() -> list[str]:
    return sorted(_REGISTRY)


def make_mixer(name: str, airframe: Airframe) -> Mixer:
    """Build a registered mixer for an airframe and check it satisfies :class:`Mixer`."""
    if name not in _REGISTRY:
        raise InputError(f"mixer: {name!r} unknown, allowed: {available()}")
    m = _REGISTRY[name](airframe)
    if not isinstance(m, Mixer):
        raise TypeError(f"mixer {name!r} does not satisfy the Mixer interface")
    return m


def check_demand(demand) -> np.ndarray:
    """Validate a demand vector y_c (finite, total thrust >= 0 is not required: the mixer clips)."""
    return check_vector("mixer.demand", demand, 4, -1e6, 1e6)
