"""Control allocation behind one interface (:class:`quad_control.interfaces.Mixer`): the
saturated inverse of paper 000, the thrust-raising desaturation (``sequential``) and PX4's
sequential desaturation with ``MC_AIRMODE`` 0 / 1 / 2 (``px4_airmode0`` .. ``px4_airmode2``).

Every module of this package is imported here, so a module that registers a plug-in with
``@register("name")`` is found without editing this file: a new plug-in is one new file
(plus its test).
"""

import importlib
import pkgutil

from quad_control.mixer.base import MIXERS, available, make_mixer, register

for _m in pkgutil.iter_modules(__path__):
    if _m.name != "base" and not _m.name.startswith("_"):
        importlib.import_module(f"{__name__}.{_m.name}")

__all__ = ["MIXERS", "available", "make_mixer", "register"]
