"""Throttled logging (pure Python): at most one line per period of wall time per kind of line.

Every log line a node may repeat per message (refusals, "tick refused", resets, failsafe
changes, re-synchronised streams, schedule entries, refused parameter changes) goes through one
:class:`LogThrottle`: the first line of a kind is logged at once, repeats within
``period`` seconds are counted, and the next line says how many were not logged.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable

#: numbers in a line (masked to group repeated lines of one kind)
_NUMBERS = re.compile(r"[-+]?(\d+\.?\d*(e[-+]?\d+)?|nan|inf)")
#: kinds of line a throttle remembers at most (the oldest is forgotten beyond)
MAX_KINDS = 10_000


def kind_of(text: str) -> str:
    """The kind of a line: the text with its numbers masked."""
    return _NUMBERS.sub("#", text)


class LogThrottle:
    """:meth:`admit` says whether a line of kind ``key`` is logged now: None (not: counted),
    or the number of lines of that kind not logged since the previous one. ``clock``: wall
    time [s] (``time.monotonic``)."""

    def __init__(self, period: float = 1.0, clock: Callable[[], float] = time.monotonic) -> None:
        self.period = float(period)
        self.clock = clock
        self._kinds: dict[str, tuple[float, int]] = {}

    def admit(self, key: str) -> int | None:
        now = self.clock()
        last, quiet = self._kinds.get(key, (-math.inf, 0))
        if now - last < self.period:
            self._kinds[key] = (last, quiet + 1)
            return None
        if key not in self._kinds and len(self._kinds) >= MAX_KINDS:
            del self._kinds[next(iter(self._kinds))]
        self._kinds[key] = (now, 0)
        return quiet


__all__ = ["MAX_KINDS", "LogThrottle", "kind_of"]
