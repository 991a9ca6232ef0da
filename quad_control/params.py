"""Parameter tables: one :class:`Param` type for every parameter of the package (node
parameters, plug-in options, controller gains), and :class:`NodeSchema`, the table of one node.

Pure Python (no ROS). A plug-in declares the table of its own options with :class:`Param`
(:mod:`quad_control.registry`); :mod:`quad_control.schema` builds each node's schema from its
own parameters and the tables of the plug-ins it can load. :func:`check_table` checks a
mapping against a table (a gains-file section, a plug-in's options).

Types: ``bool``, ``int``, ``float``, ``str``, ``float_array``, ``str_array``. ``lo``/``hi``
bound a number or every entry of a float array (closed unless ``lo_open``/``hi_open``),
``length`` fixes an array's length, ``choices`` lists the allowed strings. A ``default`` of
``None`` marks a parameter without a default (it must be given: gains files).
"""

from __future__ import annotations

import difflib
import math
import numbers
from dataclasses import dataclass, field

import numpy as np

from quad_control.limits import MAX_ARRAY_ENTRIES, MAX_STRING_CHARS
from quad_sim.validation import InputError, check_range, check_vector

#: characters of a value echoed in a refusal at most
SHOWN_CHARS = 200


def _r(value) -> str:
    """``repr(value)``, cut to :data:`SHOWN_CHARS` characters (a refused 10 MB value must
    not become a 10 MB message)."""
    if isinstance(value, list | tuple) and len(value) > SHOWN_CHARS:
        value = list(value[:SHOWN_CHARS])
    text = repr(value)
    return text if len(text) <= SHOWN_CHARS else f"{text[:SHOWN_CHARS]}... ({len(text)} characters)"

TYPES = ("bool", "int", "float", "str", "float_array", "str_array")
#: Placeholder for the space inside a range: a comment is not wrapped there.
_NBSP = "\x00"


def _num(x: float) -> str:
    return str(x) if isinstance(x, int) else f"{x:g}"


def _is_number(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool | np.bool_)


@dataclass(frozen=True)
class Param:
    """One parameter: flat dotted ``name``, ``type`` (see :data:`TYPES`), ``default``, ``unit``
    (text, "-" for a pure number, "" for text and switches), ``description``, ``read_only``
    (fixed after start) and the per-field bounds ``lo``/``hi`` (numbers and each array entry;
    ``lo_open``/``hi_open`` make them strict), ``length`` (fixed array length) and
    ``choices`` (allowed strings)."""

    name: str
    type: str
    default: object
    unit: str = ""
    description: str = ""
    read_only: bool = False
    lo: float | None = None
    hi: float | None = None
    length: int | None = None
    choices: tuple[str, ...] | None = None
    lo_open: bool = False
    hi_open: bool = False

    def __post_init__(self) -> None:
        if self.type not in TYPES:
            raise ValueError(f"{self.name}: type {self.type!r}, allowed {TYPES}")
        if isinstance(self.default, list):  # immutable, the check returns a fresh list
            object.__setattr__(self, "default", tuple(self.default))
        if self.choices is not None:
            object.__setattr__(self, "choices", tuple(self.choices))

    @property
    def bounded(self) -> bool:
        return self.lo is not None or self.hi is not None

    def default_value(self):
        """The default as a parameter value (arrays as lists)."""
        return list(self.default) if isinstance(self.default, tuple) else self.default

    def range_text(self, space: str = " ") -> str:
        """``[lo, hi]`` (``(`` / ``)`` for strict or infinite bounds), '' without bounds."""
        if not self.bounded:
            return ""
        lo = -math.inf if self.lo is None else self.lo
        hi = math.inf if self.hi is None else self.hi
        left = "(" if self.lo_open or self.lo is None else "["
        right = ")" if self.hi_open or self.hi is None else "]"
        return f"{left}{_num(lo)},{space}{_num(hi)}{right}"

    def summary(self, space: str = " ") -> str:
        """Unit, description, bounds and read-only as one text (file comment, descriptor).
        ``space``: the space inside a range (the file writer keeps a range on one line)."""
        parts = [(f"[{self.unit}] " if self.unit else "") + self.description]
        if self.length is not None:
            parts.append(f"{self.length} entries")
        if self.bounded:
            parts.append(("each in " if self.type.endswith("array") else "range ")
                         + self.range_text(space))
        if self.choices:
            parts.append("one of: " + ", ".join(self.choices))
        if self.read_only:
            parts.append("read-only")
        return "; ".join(parts)

    # ------------------------------------------------------------------ checking
    def check(self, value, node: str = ""):
        """``value`` converted to this parameter's type, or :class:`InputError` naming
        ``node.name``, the value and the bound."""
        f = f"{node}.{self.name}" if node else self.name
        t = self.type
        if isinstance(value, str) and len(value) > MAX_STRING_CHARS:
            raise InputError(f"{f}: a string of {len(value)} characters ({_r(value)}), allowed "
                             f"at most {MAX_STRING_CHARS} (quad_control.limits.MAX_STRING_CHARS)")
        if t == "bool":
            if isinstance(value, bool | np.bool_):
                return bool(value)
            raise InputError(f"{f}: {_r(value)} is not a boolean (allowed: true, false)")
        if t == "int":
            if isinstance(value, bool) or not isinstance(value, numbers.Integral):
                raise InputError(f"{f}: {_r(value)} is not an integer (allowed: an integer in "
                                 f"{self.range_text() or '(-inf, inf)'})")
            v = int(value)
            lo = -math.inf if self.lo is None else self.lo
            hi = math.inf if self.hi is None else self.hi
            if (v <= lo if self.lo_open else v < lo) or (v >= hi if self.hi_open else v > hi):
                raise InputError(f"{f}: {v} is outside the allowed range {self.range_text()}")
            return v
        if t == "float":
            if not _is_number(value):
                allowed = "a real number" + (f" in {self.range_text()}" if self.bounded else "")
                raise InputError(f"{f}: {_r(value)} is not a number (allowed: {allowed})")
            return check_range(f, value, -math.inf if self.lo is None else self.lo,
                               math.inf if self.hi is None else self.hi,
                               lo_open=self.lo_open, hi_open=self.hi_open)
        if t == "str":
            if not isinstance(value, str):
                raise InputError(f"{f}: {_r(value)} is not a string")
            if self.choices and value not in self.choices:
                raise InputError(f"{f}: {_r(value)}, allowed: {', '.join(self.choices)}")
            return value
        entries = self._entries(f, value)
        if len(entries) > MAX_ARRAY_ENTRIES:
            raise InputError(f"{f}: {len(entries)} entries, allowed at most {MAX_ARRAY_ENTRIES} "
                             "(quad_control.limits.MAX_ARRAY_ENTRIES)")
        if self.length is not None and len(entries) != self.length:
            raise InputError(f"{f}: expected {self.length} entries, got {len(entries)} "
                             f"({_r(entries)})")
        if t == "str_array":
            bad = [e for e in entries if not isinstance(e, str)]
            if bad:
                raise InputError(f"{f}: {_r(bad[0])} is not a string (allowed: a list of strings)")
            if self.choices:
                for i, e in enumerate(entries):
                    if e not in self.choices:
                        raise InputError(f"{f}[{i}]: {_r(e)}, allowed: {', '.join(self.choices)}")
            return [str(e) for e in entries]
        bad = [e for e in entries if not _is_number(e)]
        if bad:
            raise InputError(f"{f}: {_r(bad[0])} is not a number (allowed: a list of numbers)")
        arr = check_vector(f, entries, self.length,
                           -math.inf if self.lo is None else self.lo,
                           math.inf if self.hi is None else self.hi)
        if (self.lo_open and self.lo is not None and np.any(arr <= self.lo)) or \
                (self.hi_open and self.hi is not None and np.any(arr >= self.hi)):
            raise InputError(f"{f}: {_r(arr.tolist())}, allowed each in {self.range_text()}")
        return [float(x) for x in arr]

    def _entries(self, f: str, value) -> list:
        # an empty YAML list reaches rclpy as an unset (None) or byte-array parameter
        if value is None or (isinstance(value, bytes | bytearray) and not value):
            return []
        if isinstance(value, str):
            if self.type == "str_array":  # a single topic typed on the command line
                return [value] if value else []
            raise InputError(f"{f}: {_r(value)} is not a list")
        try:
            return list(value)
        except TypeError:
            raise InputError(f"{f}: {_r(value)} is not a list") from None


@dataclass(frozen=True)
class NodeSchema:
    """The parameters of one node: ``node`` name, ``header`` (the comment of its parameter
    file), ``params`` in file order, and ``groups`` (dotted prefix -> comment above it)."""

    node: str
    header: str
    params: tuple[Param, ...]
    groups: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        names = [p.name for p in self.params]
        if len(set(names)) != len(names):
            raise ValueError(f"{self.node}: duplicate parameter names")
        for n in names:  # a name is not also a group; a group's parameters are contiguous
            parts = n.split(".")
            for k in range(1, len(parts)):
                prefix = ".".join(parts[:k])
                if prefix in names:
                    raise ValueError(f"{self.node}: {prefix} is a parameter and a group")
                idx = [i for i, m in enumerate(names) if m.startswith(prefix + ".")]
                if idx != list(range(idx[0], idx[-1] + 1)):
                    raise ValueError(f"{self.node}: the parameters of {prefix}.* are not "
                                     "contiguous")
        for p in self.params:
            p.check(p.default_value(), self.node)  # every default is valid

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.params)

    def param(self, name: str) -> Param:
        for p in self.params:
            if p.name == name:
                return p
        raise InputError(unknown_message(self.node, name, self.names))

    def defaults(self) -> dict:
        return {p.name: p.default_value() for p in self.params}


def unknown_message(node: str, name: str, allowed) -> str:
    """``node: unknown parameter 'name'`` with the close matches (or the allowed names)."""
    close = (difflib.get_close_matches(name, list(allowed), n=3, cutoff=0.6)
             if len(name) <= SHOWN_CHARS else [])
    hint = (f"did you mean {', '.join(close)}?" if close
            else f"allowed: {', '.join(sorted(allowed))}")
    return f"{node}: unknown parameter {_r(name)}; {hint}"


def check_table(where: str, values: dict, table: tuple[Param, ...], *,
                require_all: bool = True, arrays: bool = False) -> dict:
    """``values`` (a mapping of the table's short names) checked against ``table``: every key
    known, every value converted by :meth:`Param.check` (errors name ``<where>.<name>``, the
    value and the bound); a missing key is refused with ``require_all``, else it takes the
    default. ``arrays``: float arrays as numpy arrays (else lists)."""
    if not isinstance(values, dict):
        raise InputError(f"{where}: expected a mapping of parameters")
    known = {p.name for p in table}
    for k in values:
        if k not in known:
            raise InputError(f"{where}.{k}: unknown parameter, allowed {sorted(known)}")
    out: dict = {}
    for p in table:
        if p.name not in values:
            if require_all or p.default is None:
                raise InputError(f"{where}.{p.name}: missing")
            v = p.default_value()
        else:
            v = values[p.name]
        v = p.check(v, where)
        out[p.name] = np.asarray(v, float) if arrays and p.type == "float_array" else v
    return out
