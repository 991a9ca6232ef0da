"""Rate controllers behind one interface (:class:`quad_control.interfaces.RateController`).

Every module of this package is imported here, so a module that registers a plug-in with
``@register("name")`` is found without editing this file: a new plug-in is one new file
(plus its test; its option table, given to ``register``, becomes part of the rate_controller
schema, from which config/rate_controller.yaml is generated).
"""

import importlib
import pkgutil

from quad_control.rate.base import RATE_CONTROLLERS, available, make_rate_controller, register

for _m in pkgutil.iter_modules(__path__):
    if _m.name != "base" and not _m.name.startswith("_"):
        importlib.import_module(f"{__name__}.{_m.name}")

__all__ = ["RATE_CONTROLLERS", "available", "make_rate_controller", "register"]
