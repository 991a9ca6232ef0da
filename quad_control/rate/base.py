"""The registry that builds rate controllers and checks them against the interface.

A new rate controller is one new module in this folder that defines a class satisfying
:class:`quad_control.interfaces.RateController` and registers it with :func:`register`, with
the table of its options (``params=``: they become the node parameters ``<name>.<option>`` of
the rate_controller schema, and ``config/rate_controller.yaml`` is generated from it), plus
its test.
"""

from __future__ import annotations

from quad_control.interfaces import Linearizable, RateController, SupportsInjection
from quad_control.registry import Registry
from quad_sim.validation import InputError

#: The registered rate controllers (the ``type`` parameter of the rate_controller node); each
#: entry's option table becomes the node parameters ``<type>.<option>``.
RATE_CONTROLLERS: Registry[RateController] = Registry("rate controller", RateController,
                                                      "rate_controller.type")
#: Decorator: ``@register("name", params=(...), description="...")`` adds a rate controller.
register = RATE_CONTROLLERS.register


def available() -> list[str]:
    """Names of the registered rate controllers."""
    return RATE_CONTROLLERS.names()


def make_rate_controller(name: str, params: dict, ts: float, *, needs_injection: bool = False,
                         needs_linear_model: bool = False, **context) -> RateController:
    """Build a registered rate controller from its parameter section ``params`` (the keys under
    ``<name>.`` in ``rate_controller``'s parameters) and check it against the interface and the
    capabilities the configuration needs (an AW design needs injection and a linear model).

    A missing parameter is an :class:`InputError` naming ``rate_controller.<name>.<key>``."""
    try:
        ctrl = RATE_CONTROLLERS.make(name, params=params, ts=ts, **context)
    except KeyError as exc:
        raise InputError(f"rate_controller.{name}.{exc.args[0]}: missing (the parameter section "
                         f"'{name}:' of config/rate_controller.yaml lists what {name!r} "
                         "needs)") from None
    if needs_injection and not isinstance(ctrl, SupportsInjection):
        raise InputError(f"rate_controller.type: {name!r} takes no anti-windup state correction; "
                         "an AW design (aw_design) needs a rate controller that supports it "
                         "(pid, statespace)")
    if needs_linear_model and not isinstance(ctrl, Linearizable):
        raise InputError(f"rate_controller.type: {name!r} gives no linear model; the AW "
                         "linearisation needs one")
    return ctrl
