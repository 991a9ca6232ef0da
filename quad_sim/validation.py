"""Validation of user-supplied numbers.

Every refusal in the project goes through these helpers so that the message always names
the field, the offending value and the allowed range.  They raise :class:`InputError`, a
``ValueError`` subclass, so callers may catch either.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np


class InputError(ValueError):
    """A value was refused; the message names the field, the value and the bound."""


def check_finite(field: str, value: float) -> float:
    """Return ``float(value)`` or raise if it is not a finite real number."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{field}: {value!r} is not a number") from None
    if not math.isfinite(x):
        raise InputError(f"{field}: {x} is not finite (allowed: a finite real number)")
    return x


def check_range(
    field: str,
    value: float,
    lo: float = -math.inf,
    hi: float = math.inf,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
) -> float:
    """Return ``float(value)`` if it is finite and inside the range, else raise.

    ``lo_open``/``hi_open`` make the corresponding bound strict.
    """
    x = check_finite(field, value)
    bad_lo = x <= lo if lo_open else x < lo
    bad_hi = x >= hi if hi_open else x > hi
    if bad_lo or bad_hi:
        left = "(" if lo_open else "["
        right = ")" if hi_open else "]"
        raise InputError(f"{field}: {x} is outside the allowed range {left}{lo}, {hi}{right}")
    return x


def check_positive(field: str, value: float) -> float:
    """Finite and strictly positive."""
    return check_range(field, value, 0.0, math.inf, lo_open=True)


def check_vector(
    field: str,
    value: Iterable[float],
    length: int | None = None,
    lo: float = -math.inf,
    hi: float = math.inf,
) -> np.ndarray:
    """Return a float64 array; every entry finite and in [lo, hi]; optional exact length."""
    try:
        arr = np.asarray(list(value) if not isinstance(value, np.ndarray) else value,
                         dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InputError(f"{field}: {value!r} is not a vector of numbers") from None
    if length is not None and arr.size != length:
        raise InputError(f"{field}: expected {length} entries, got {arr.size}")
    if not _all_within(arr.tolist(), lo, hi):  # the loop below names the first bad entry
        for i, x in enumerate(arr):
            check_range(f"{field}[{i}]", x, lo, hi)
    return arr


def _all_within(values: list[float], lo: float, hi: float) -> bool:
    """Whether every value is finite and in [lo, hi] (the test of :func:`check_range`, done
    at once: the hot paths call :func:`check_vector` every tick)."""
    if math.isfinite(lo) and math.isfinite(hi):  # lo <= x <= hi is False for NaN, +-inf
        return all(lo <= x <= hi for x in values)
    return all(lo <= x <= hi and math.isfinite(x) for x in values)


def check_divides(field: str, rate: float, into: float, into_name: str) -> int:
    """The whole number ``into / rate`` [-] (>= 1) of two rates [Hz]; refuses ``rate`` with
    the field, the value and the rate it must divide when the ratio is not whole."""
    r = into / rate
    n = round(r)
    if n < 1 or abs(r - n) > 1e-9:
        raise InputError(f"{field}: {rate} must divide {into_name} {into}")
    return n


def check_keys(field: str, given: Iterable[str], allowed: Sequence[str]) -> None:
    """Refuse unknown keys in a mapping (typos in config files must not pass silently)."""
    unknown = sorted(set(given) - set(allowed))
    if unknown:
        raise InputError(f"{field}: unknown key(s) {unknown}; allowed: {sorted(allowed)}")
