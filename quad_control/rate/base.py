"""The registry that builds rate controllers and checks them against the interface.

A new rate controller is one new module in this folder that defines a class satisfying
:class:`quad_control.interfaces.RateController` and registers it with :func:`register`, plus
its test and its parameter section ``<name>: {...}`` in ``config/rate_controller.yaml``.
"""

from __future__ import annotations

from collections.abc import Callable

from quad_control.interfaces import Linearizable, RateController, SupportsInjection
from quad_sim.validation import InputError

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


def make_rate_controller(name: str, params: dict, ts: float, *, needs_injection: bool = False,
                         needs_linear_model: bool = False, **context) -> RateController:
    """Build a registered rate controller from its parameter section ``params`` (the keys under
    ``<name>.`` in ``rate_controller``'s parameters) and check it against the interface and the
    capabilities the configuration needs (an AW design needs injection and a linear model).

    A missing parameter is an :class:`InputError` naming ``rate_controller.<name>.<key>``."""
    if name not in _REGISTRY:
        raise InputError(f"rate_controller.type: {name!r} unknown, allowed: {available()}")
    try:
        ctrl = _REGISTRY[name](params=params, ts=ts, **context)
    except KeyError as exc:
        raise InputError(f"rate_controller.{name}.{exc.args[0]}: missing (the parameter section "
                         f"'{name}:' of config/rate_controller.yaml lists what {name!r} "
                         "needs)") from None
    if not isinstance(ctrl, RateController):
        raise TypeError(f"rate controller {name!r} does not satisfy the RateController interface")
    if needs_injection and not isinstance(ctrl, SupportsInjection):
        raise InputError(f"rate_controller.type: {name!r} takes no anti-windup state correction; "
                         "an AW design (aw_design) needs a rate controller that supports it "
                         "(pid)")
    if needs_linear_model and not isinstance(ctrl, Linearizable):
        raise InputError(f"rate_controller.type: {name!r} gives no linear model; the AW "
                         "linearisation needs one")
    return ctrl
