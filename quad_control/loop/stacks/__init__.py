"""Controller stacks behind one protocol (see ``base.py`` and README.md).

Importing the package registers every stack module in it.
"""

import importlib
import pkgutil

from quad_control.loop.stacks.base import (
    COMMANDS,
    STACKS,
    ControllerStack,
    ControlStage,
    make_stack,
)

for _m in pkgutil.iter_modules(__path__):
    if _m.name != "base" and not _m.name.startswith("_"):
        importlib.import_module(f"{__name__}.{_m.name}")

__all__ = ["COMMANDS", "STACKS", "ControlStage", "ControllerStack", "make_stack"]
