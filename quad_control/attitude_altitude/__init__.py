"""Paper 003's attitude and altitude controllers behind one interface (see README.md).

Importing the package registers every controller module in it.
"""

from __future__ import annotations

import importlib
import pkgutil

from quad_control.attitude_altitude.base import (
    AttAltEstimate,
    AttAltReference,
    AttitudeAltitudeController,
    available,
    controller_from_gains,
    load_gains,
    make_attitude_altitude_controller,
)

# the modules that are not controller plug-ins
_SKIP = {"base", "position_outer"}
for _m in pkgutil.iter_modules(__path__):
    if _m.name not in _SKIP:
        importlib.import_module(f"{__name__}.{_m.name}")

__all__ = ["AttAltEstimate", "AttAltReference", "AttitudeAltitudeController", "available",
           "controller_from_gains", "load_gains", "make_attitude_altitude_controller"]
