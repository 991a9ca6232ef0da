"""The two registries a mixer is built from, as PX4 splits control allocation: an
*effectiveness* (PX4's ``ActuatorEffectiveness``: what the airframe's actuators do) and a
*method* (PX4's ``ControlAllocation``: how a demand is allocated with it and its bounds).

A mixer maps a 6-axis body wrench demand ``w_d = (f_x, f_y, f_z, tau_x, tau_y, tau_z)``
[N, N m] (PX4's control axes; paper 000's y_c is ``w_d[2:6]``) to one command per actuator of
the airframe (rotor thrusts [N] within [0, T_max], then servo angles [rad] within their limits),
allocating on the effectiveness's controlled axes, and reports the saturation excess of paper
000 (18) on every axis,

    q_X = w_d - B(x_a) u        (u the allocated, bounded controls),

which is what an anti-windup filter needs. For the saturated inverse u = sat(X^-1 y_c) this is
exactly (18); for the other methods it is the same definition with their u.

* :data:`EFFECTIVENESSES` (``mixer.effectiveness``): factories ``factory(airframe, **options)``
  returning an :class:`quad_control.interfaces.Effectiveness`.
* :data:`METHODS` (``mixer.method``): factories ``factory(effectiveness, **options)`` returning
  a :class:`quad_control.interfaces.Mixer`; a method that cannot work with an effectiveness
  refuses it at start-up with :func:`incompatible` (an :class:`InputError` naming both).

:func:`make_mixer` builds one of each from a :class:`MixerSpec` (the names and the options, as
the ``mixer`` node's flat parameters ``<name>.<option>``). A new method or effectiveness is one
module in this folder that registers a factory (with its option table), plus its test.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from quad_control.interfaces import Effectiveness, Mixer
from quad_control.registry import Registry
from quad_sim.airframe import Airframe
from quad_sim.validation import InputError, check_range, check_vector

#: The registered effectivenesses (``mixer.effectiveness``), built as
#: ``factory(airframe, **options)``.
EFFECTIVENESSES: Registry[Effectiveness] = Registry("effectiveness", Effectiveness,
                                                    "mixer.effectiveness")
#: The registered allocation methods (``mixer.method``), built as
#: ``factory(effectiveness, **options)``.
METHODS: Registry[Mixer] = Registry("allocation method", Mixer, "mixer.method")
#: Decorator: ``@register_effectiveness("name", params=(...))`` adds an effectiveness.
register_effectiveness = EFFECTIVENESSES.register
#: Decorator: ``@register_method("name", params=(...))`` adds an allocation method.
register_method = METHODS.register


@dataclass(frozen=True)
class MixerSpec:
    """Which mixer: ``method`` applied to ``effectiveness``, with the options of both as the
    ``mixer`` node's flat parameters ``<name>.<option>`` (e.g.
    ``{"sequential_desaturation.airmode": 1}``). Hashable (a cache key); ``options`` is kept as
    sorted ``(key, value)`` pairs (a mapping is accepted and converted)."""

    method: str = "inverse"
    effectiveness: str = "airframe"
    options: tuple[tuple[str, object], ...] = ()

    def __post_init__(self) -> None:
        opts = dict(self.options)
        object.__setattr__(self, "options", tuple(
            (k, tuple(v) if isinstance(v, list) else v) for k, v in sorted(opts.items())))

    @classmethod
    def from_params(cls, params: Mapping) -> MixerSpec:
        """The spec of the ``mixer`` node's (checked) flat parameters: ``method``,
        ``effectiveness`` and the options of those two (the other plug-ins' are left out)."""
        method, eff = str(params["method"]), str(params["effectiveness"])
        mine = (method + ".", eff + ".")
        return cls(method, eff, {k: v for k, v in params.items() if k.startswith(mine)})

    def params(self) -> dict:
        """The spec as ``mixer`` node parameters (a scenario's or a variant's overrides)."""
        return {"method": self.method, "effectiveness": self.effectiveness,
                **{k: list(v) if isinstance(v, tuple) else v for k, v in self.options}}

    def __str__(self) -> str:
        opts = ", ".join(f"{k.split('.', 1)[1]} {v}" for k, v in self.options)
        return f"{self.method}{f' ({opts})' if opts else ''} x {self.effectiveness}"


def make_mixer(spec: MixerSpec, airframe: Airframe) -> Mixer:
    """The mixer ``spec.method`` x ``spec.effectiveness`` for an airframe: the effectiveness
    built as ``factory(airframe, **its options)``, the method as ``factory(effectiveness,
    **its options)``, each checked against its protocol (:class:`Effectiveness`,
    :class:`Mixer`). InputError for an unknown name (listing the registered ones), a bad
    option (naming ``mixer.<name>.<option>``), an option of neither plug-in, or a combination
    the method cannot do (naming both)."""
    m, e = METHODS.entry(spec.method), EFFECTIVENESSES.entry(spec.effectiveness)
    flat = dict(spec.options)
    for k in flat:
        if not k.startswith((m.name + ".", e.name + ".")):
            raise InputError(f"mixer.{k}: not an option of mixer.method {m.name!r} or "
                             f"mixer.effectiveness {e.name!r}")
    eff = EFFECTIVENESSES.make(e.name, airframe,
                               **EFFECTIVENESSES.options(e.name, flat, "mixer"))
    return METHODS.make(m.name, eff, **METHODS.options(m.name, flat, "mixer"))


def incompatible(method: str, effectiveness: Effectiveness, why: str) -> InputError:
    """The refusal of a method that cannot allocate with an effectiveness (raise it from the
    method's factory): names both parameters and says what is missing."""
    return InputError(f"mixer.method {method!r} cannot allocate with mixer.effectiveness "
                      f"{effectiveness.name!r}: {why}")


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


__all__ = [
    "CHANNELS",
    "EFFECTIVENESSES",
    "METHODS",
    "MixerSpec",
    "check_demand",
    "incompatible",
    "make_mixer",
    "register_effectiveness",
    "register_method",
]
