"""Experiment variants: named node-parameter overrides, the same for the in-process loop and the
ROS pipeline (``quad experiment --variant NAME``).

A variant is data: a name, a description, the controller stack it flies (``stack``,
default ``cascade_rate``; :mod:`quad_control.loop.stacks`) and ``params: {node_name:
{parameter: value}}`` applied on top of ``config/<node>.yaml``. The built-in ones (``baseline``,
``sequential_mixer``, ``aw_position``, ``aw_yaw``, ``aw_equal``) are read from
``config/variants.yaml`` into :data:`VARIANTS`; a scenario defines its own under its
``variants:`` key (:mod:`quad_control.loop.scenario`, ``Scenario.variant_defs``), and Python
code may add one with :func:`register_variant`. Every lookup takes the scenario, so a
scenario's variants are found next to the built-in ones. The file format is that of
:func:`parse_variants`.
"""

from __future__ import annotations

import re
from typing import NamedTuple

from quad_control.config import CONFIG_DIR
from quad_control.topics import DEFAULT_STACK, STACK_NODES
from quad_control.yaml_load import load_yaml_file
from quad_sim.validation import InputError, check_keys

#: the file the built-in variants are read from
VARIANTS_FILE = CONFIG_DIR / "variants.yaml"
#: a variant name is also a folder name (``out/<scenario>/bags/<variant>``)
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")
_KEYS = ("description", "stack", "params")


class Variant(NamedTuple):
    """A variant: its description, node-parameter overrides ``{node: {param: value}}`` and
    the controller stack it flies."""

    description: str
    params: dict
    stack: str = DEFAULT_STACK


def parse_variant(name, value, source: str = "variants") -> Variant:
    """One variant definition ``{description: text, stack: name, params: {node: {param:
    value}}}`` -> :class:`Variant`; InputError naming ``source``, the variant and the key.
    Node and parameter names are checked when the variant is used
    (:func:`quad_control.loop.configuration.node_parameters`)."""
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise InputError(f"{source}: variant name {name!r}: allowed letters, digits, '_', '.', "
                         "'-' (it names the variant's bag folder)")
    f = f"{source}.{name}"
    if not isinstance(value, dict):
        raise InputError(f"{f}: expected a mapping {{description: text, params: {{node: "
                         "{parameter: value}}}}")
    check_keys(f, value.keys(), _KEYS)
    params = value.get("params") or {}
    if not isinstance(params, dict):
        raise InputError(f"{f}.params: expected a mapping node -> {{parameter: value}}")
    for node, values in params.items():
        if values is not None and not isinstance(values, dict):
            raise InputError(f"{f}.params.{node}: expected a mapping {{parameter: value}}")
    stack = value.get("stack", DEFAULT_STACK)
    if stack not in STACK_NODES:
        raise InputError(f"{f}.stack: {stack!r}, allowed: {', '.join(STACK_NODES)}")
    return Variant(str(value.get("description", "") or ""),
                   {n: dict(v or {}) for n, v in params.items()}, str(stack))


def parse_variants(data, source: str = "variants") -> dict[str, Variant]:
    """A mapping ``name -> {description, stack, params}`` (``config/variants.yaml``) ->
    ``{name: Variant}``."""
    if not isinstance(data, dict):
        raise InputError(f"{source}: expected a mapping name -> {{description, params}}")
    return {name: parse_variant(name, v, source) for name, v in data.items()}


def load_variants(path=VARIANTS_FILE) -> dict[str, Variant]:
    """The variants of a file (strict YAML, :func:`parse_variants`)."""
    return parse_variants(load_yaml_file(path, "variants file"), str(path))


#: name -> Variant: the built-in variants (``config/variants.yaml``)
VARIANTS: dict[str, Variant] = load_variants()


def register_variant(name: str, description: str, overrides: dict,
                     stack: str = DEFAULT_STACK) -> None:
    """Add a variant for this process (a scenario's ``variants:`` key is the file-based way)."""
    VARIANTS[name] = parse_variant(name, {"description": description, "params": overrides,
                                          "stack": stack}, "register_variant")


def _all(scenario=None) -> dict[str, Variant]:
    return {**VARIANTS, **(getattr(scenario, "variant_defs", None) or {})}


def available_variants(scenario=None) -> list[str]:
    """The built-in variants, plus those ``scenario`` defines."""
    return sorted(_all(scenario))


def check_variant(name: str, scenario=None) -> None:
    if name not in _all(scenario):
        raise InputError(f"--variant: {name!r} unknown, allowed: {available_variants(scenario)}")


def variant_overrides(name: str, scenario=None) -> dict:
    """``{node: {parameter: value}}`` of variant ``name`` (built in or defined by
    ``scenario``)."""
    check_variant(name, scenario)
    return _all(scenario)[name].params


def variant_description(name: str, scenario=None) -> str:
    check_variant(name, scenario)
    return _all(scenario)[name].description


def variant_stack(name: str, scenario=None) -> str:
    """The controller stack variant ``name`` flies."""
    check_variant(name, scenario)
    return _all(scenario)[name].stack
