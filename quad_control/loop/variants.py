"""Experiment variants: named modifications of the loop configuration.

``baseline`` is the PX4-like cascade with the saturated-inverse mixer (paper 000's saturated
controller). ``sequential_mixer`` swaps in PX4-style sequential desaturation. Anti-windup
variants (``aw_position``, ``aw_yaw``, ``aw_equal``) are registered by :mod:`quad_control.aw`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

from quad_control.validation import InputError

_VARIANTS: dict[str, Callable] = {}


def register_variant(name: str, description: str = ""):
    """Decorator for ``f(config) -> config``."""

    def deco(fn):
        fn.description = description
        _VARIANTS[name] = fn
        return fn

    return deco


def available_variants() -> list[str]:
    _load_plugins()
    return sorted(_VARIANTS)


def _load_plugins() -> None:
    try:  # AW variants live with the AW code; absent until it exists
        import quad_control.aw.variants  # noqa: F401
    except ModuleNotFoundError as exc:
        if exc.name not in ("quad_control.aw", "quad_control.aw.variants"):
            raise


def apply_variant(config, name: str):
    _load_plugins()
    if name not in _VARIANTS:
        raise InputError(f"--variant: {name!r} unknown, allowed: {sorted(_VARIANTS)}")
    return _VARIANTS[name](replace(config, variant=name))


@register_variant("baseline", "PX4-like cascade (5)-(7), saturated inverse mixer (16)")
def _baseline(config):
    return config


@register_variant("sequential_mixer", "baseline with PX4-style sequential desaturation")
def _sequential(config):
    return replace(config, mixer="sequential")
