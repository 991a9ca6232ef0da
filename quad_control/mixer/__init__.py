"""Control allocation behind one interface (:class:`quad_control.interfaces.Mixer`), split as
PX4 splits it: a *method* (``mixer.method``: ``inverse``, the saturated inverse of paper 000;
``thrust_raising``; ``sequential_desaturation``, PX4's, with ``airmode`` 0 / 1 / 2) applied to
an *effectiveness* (``mixer.effectiveness``: ``airframe``, the airframe's own; ``paper001_29``,
paper 001's fixed table (29) about hover). :func:`make_mixer` builds one of each
(:class:`MixerSpec`).

Every module of this package is imported here, so a module that registers a plug-in with
``@register_method("name")`` or ``@register_effectiveness("name")`` is found without editing
this file: a new plug-in is one new file (plus its test).
"""

import importlib
import pkgutil

from quad_control.mixer.base import (
    EFFECTIVENESSES,
    METHODS,
    MixerSpec,
    make_mixer,
    register_effectiveness,
    register_method,
)

for _m in pkgutil.iter_modules(__path__):
    if _m.name != "base" and not _m.name.startswith("_"):
        importlib.import_module(f"{__name__}.{_m.name}")

__all__ = ["EFFECTIVENESSES", "METHODS", "MixerSpec", "make_mixer", "register_effectiveness",
           "register_method"]
