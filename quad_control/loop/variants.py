"""Experiment variants: named node-parameter overrides, the same for the in-process loop and the
ROS pipeline (``quad experiment --variant NAME``).

A variant is data: ``{node_name: {parameter: value}}`` applied on top of ``config/<node>.yaml``.
To add one, add an entry to :data:`VARIANTS` (or call :func:`register_variant`).
"""

from __future__ import annotations

from quad_sim.validation import InputError

_AW = "anti-windup filter of paper 000 (17)-(18), design config/aw/{}.yaml"

#: name -> (description, overrides)
VARIANTS: dict[str, tuple[str, dict]] = {
    "baseline": ("PX4-like cascade (5)-(7), saturated inverse mixer (16)", {}),
    "sequential_mixer": ("baseline with PX4-style sequential desaturation",
                         {"mixer": {"strategy": "sequential"}}),
    "aw_position": ("position priority W = diag(1,1,1,0): " + _AW.format("position"),
                    {"cascade_controller": {"aw_design": "position"},
                     "rate_controller": {"aw_design": "position"}}),
    "aw_yaw": ("yaw and altitude priority W = diag(0,0,1,1): " + _AW.format("yaw"),
               {"cascade_controller": {"aw_design": "yaw"},
                "rate_controller": {"aw_design": "yaw"}}),
    "aw_equal": ("equal weights W = diag(1,1,1,1): " + _AW.format("equal"),
                 {"cascade_controller": {"aw_design": "equal"},
                  "rate_controller": {"aw_design": "equal"}}),
}


def register_variant(name: str, description: str, overrides: dict) -> None:
    VARIANTS[name] = (description, overrides)


def available_variants() -> list[str]:
    return sorted(VARIANTS)


def check_variant(name: str) -> None:
    if name not in VARIANTS:
        raise InputError(f"--variant: {name!r} unknown, allowed: {available_variants()}")


def variant_overrides(name: str) -> dict:
    check_variant(name)
    return VARIANTS[name][1]
