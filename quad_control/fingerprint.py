"""What a design file was made for (its *fingerprint*), hashed and checked: one helper for every
design kind (pure Python; no ROS).

A design file stores a fingerprint: plain data naming what the design was made for (the
airframe file's values, the sample time, controller gains, the hashes of other files it was
made from). The AW designs (``config/aw/*.yaml``, :mod:`quad_control.aw.design_io`), the model
sets (``config/rate/*_model.yaml``, :mod:`quad_control.ident.modelset`) and the rate-controller
designs of ``quad synth-rate`` (``config/rate/*_robust.yaml``,
:mod:`quad_control.robust.design_io`) each build theirs from named parts with :func:`make`;
loading rebuilds it for the present configuration and :func:`check` refuses any difference
with one error (:class:`MismatchError`): the design file, each differing field with its value
then and now, and the command that remakes the design.

* :func:`num`: a number as a fingerprint holds it (12 significant digits: equal for equal
  configurations whatever arithmetic produced the value).
* :func:`make` (``**parts``): numbers through :func:`num`, arrays and lists flattened to lists
  of them, mappings kept nested, strings / booleans / None as they are.
* :func:`airframe_values` (name or path): every value of an airframe file, flattened to
  ``airframe.<key>`` (lists of mappings numbered: ``airframe.rotors.0.thrust_max_n``).
* :func:`sha256`: SHA-256 of the canonical JSON (sorted keys) of a fingerprint or any plain data.
* :func:`fields`: a nested fingerprint as ``{field: value}``, names joined with dots (a key that
  already holds a dot, as :func:`airframe_values` makes them, is a full name).
* :func:`differences` (made, now): ``[(field, then, now)]``, numbers compared as :func:`num`.
* :func:`check` (made, now, source, remake, labels, sealed).
* :func:`shown_path`: a file as a refusal or a fingerprint names it (relative to the working
  folder when inside it).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from quad_control.config import airframe_path
from quad_sim.validation import InputError

DIGITS = 12          #: significant digits of a number in a fingerprint
SHOWN = 12           #: differing fields a refusal lists with their values
MISSING = "(none)"   #: how a field absent on one side is shown


class MismatchError(InputError):
    """A design refused for the present configuration. ``differences``: ``[(field, then,
    now)]``, every one (the message lists the first :data:`SHOWN`); ``source``: the design."""

    def __init__(self, message: str, source: str, differences: list[tuple[str, Any, Any]]):
        super().__init__(message)
        self.source = source
        self.differences = differences


def num(x):
    """``x`` to :data:`DIGITS` significant digits (a float); bool, None and str unchanged."""
    if isinstance(x, bool) or x is None or isinstance(x, str):
        return x
    return float(f"{float(x):.{DIGITS}g}")


def _value(v):
    if isinstance(v, Mapping):
        return {str(k): _value(x) for k, x in v.items()}
    if isinstance(v, np.ndarray):
        return [num(x) for x in np.asarray(v, float).ravel()]
    if isinstance(v, list | tuple):
        if any(isinstance(x, list | tuple | np.ndarray) for x in v):
            return [num(x) for x in np.asarray(v, float).ravel()]
        return [num(x) for x in v]
    return num(v)


def make(**parts) -> dict:
    """A fingerprint of the named parts, in their order (module docstring)."""
    return {k: _value(v) for k, v in parts.items()}


def _flat(d, prefix: str = "") -> dict:
    out: dict = {}
    if isinstance(d, dict):
        for k, v in d.items():
            out.update(_flat(v, f"{prefix}{k}."))
    elif isinstance(d, list | tuple):
        if all(not isinstance(x, dict | list) for x in d):
            out[prefix[:-1]] = [num(x) for x in d]
        else:
            for i, v in enumerate(d):
                out.update(_flat(v, f"{prefix}{i}."))
    else:
        out[prefix[:-1]] = num(d)
    return out


def airframe_values(airframe: str | Path) -> dict:
    """The airframe file's values, flattened (``airframe.<key>``: numbers through :func:`num`);
    InputError when there is no such file (an airframe given by name or path)."""
    p = airframe_path(airframe)
    if not p.is_file():
        raise InputError(f"airframe {str(airframe)!r}: no such file {p}")
    with p.open() as fh:
        return {f"airframe.{k}": v for k, v in _flat(yaml.safe_load(fh)).items()}


def shown_path(path: str | Path) -> str:
    """``path`` relative to the working folder when it lies inside it, else as given."""
    try:
        return str(Path(path).resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def sha256(data) -> str:
    """SHA-256 of the canonical JSON of ``data`` (sorted keys; numpy scalars as floats)."""
    return hashlib.sha256(json.dumps(data, sort_keys=True, default=float).encode()).hexdigest()


def fields(fp: Mapping, prefix: str = "") -> dict:
    """``{field: value}`` of a nested fingerprint (module docstring)."""
    out: dict = {}
    for k, v in fp.items():
        name = str(k) if "." in str(k) or not prefix else f"{prefix}.{k}"
        if isinstance(v, Mapping):
            out.update(fields(v, name))
        else:
            out[name] = v
    return out


def _same(a, b) -> bool:
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    numbers = (int, float, np.integer, np.floating)
    if isinstance(a, numbers) and isinstance(b, numbers) \
            and not isinstance(a, bool) and not isinstance(b, bool):
        return num(a) == num(b)
    return type(a) is type(b) and a == b


def differences(made: Mapping, now: Mapping) -> list[tuple[str, Any, Any]]:
    """``[(field, value then, value now)]`` of the fields that differ, in the order of ``made``
    then ``now``; a field on one side only shows :data:`MISSING` on the other."""
    a, b = fields(made), fields(now)
    out = []
    for k in list(a) + [k for k in b if k not in a]:
        x, y = a.get(k, MISSING), b.get(k, MISSING)
        if (k not in a) != (k not in b) or not _same(x, y):
            out.append((k, x, y))
    return out


def _show(v, width: int = 60) -> str:
    if isinstance(v, str):
        s = v if v == MISSING else repr(v[:12] + "..." if len(v) == 64 else v)  # a SHA-256
    elif isinstance(v, list | tuple):
        s = "[" + ", ".join(_show(x) for x in v) + "]"
    elif isinstance(v, float):
        s = repr(num(v))
    else:
        s = repr(v)
    return s if len(s) <= width else s[: width - 4] + " ..."


def _label(field: str, labels: Mapping[str, str]) -> str:
    return labels.get(field) or labels.get(field.split(".")[0]) or field.split(".")[0]


def check(made: Mapping, now: Mapping, *, source: str, remake: str,
          labels: Mapping[str, str] | None = None, sealed: tuple[Any, str] | None = None) -> None:
    """Refuse (:class:`MismatchError`) a design whose stored fingerprint ``made`` differs from the
    present one ``now`` in any field, or whose stored data ``sealed = (data, its stored
    SHA-256)`` no longer has that hash (the file was edited after it was made).

    ``source`` names the design file; ``remake`` says how to make it for the present
    configuration (the command); ``labels`` name what a field belongs to, by field or by its
    first dotted component (``{"dt_s": "sample time", "controller": "controller C_exp"}``):
    the message says ``made for another <labels of the differing fields>``."""
    if sealed is not None and sha256(sealed[0]) != sealed[1]:
        raise MismatchError(f"{source}: its fingerprint no longer matches its stored SHA-256 "
                            f"{str(sealed[1])[:12]}... (edited after it was made?); remake it "
                            f"for this configuration: {remake}", source, [])
    diff = differences(made, now)
    if not diff:
        return
    what = list(dict.fromkeys(_label(k, labels or {}) for k, _, _ in diff))
    shown = "; ".join(f"{k}: {_show(x)} -> {_show(y)}" for k, x, y in diff[:SHOWN])
    more = f"; and {len(diff) - SHOWN} more" if len(diff) > SHOWN else ""
    raise MismatchError(f"{source}: made for another {', '.join(what)}; differing (then -> "
                        f"now): {shown}{more}. Remake it for this configuration: {remake}",
                        source, diff)
