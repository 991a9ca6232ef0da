"""Realtime quality of a run: fresh motor commands and sensor-to-actuator latency (pure Python).

The simulator (``dynamics_sim``) calls :meth:`RealtimeQuality.sample` when it publishes a
control tick's sensor sample (``/sim/imu``, stamped with the tick's simulated time) and
:meth:`RealtimeQuality.command` when a ``/motors/command`` arrives (stamped with the sensor
sample it was computed from). From these:

- a tick is **fresh** when the command computed from *that tick's* sample arrived before the
  simulator took the next tick's sample (so the command acts over the tick that follows its
  sample, as in lockstep); the newest tick counts in :meth:`summary` only once its command
  came (before that it is still open, neither fresh nor stale);
- the **sensor-to-actuator latency** of a command is the wall time from the publication of
  its sample to its arrival at the simulator [s]; a command whose sample is no longer known
  (more than :data:`KEPT_SAMPLES` ticks old) counts as ``unmatched``.

:meth:`RealtimeQuality.line` is the simulator's log line, :func:`parse_line` reads it back
(``quad experiment`` stores it in ``metrics.json``, ``quad bench --pipeline`` prints it).
"""

from __future__ import annotations

import math
import re
from collections import deque

import numpy as np

#: sensor samples remembered for matching commands (1 s at 500 Hz)
KEPT_SAMPLES = 500
#: latencies kept for the summary (the last ones; 400 s at 250 Hz)
LATENCIES_KEPT = 100_000

TAG = "realtime quality:"
_LINE = re.compile(
    re.escape(TAG) + r" (\d+) of (\d+) ticks fresh \(([\d.]+) %\), sensor-to-actuator latency "
    r"median ([\d.]+|nan) ms, p99 ([\d.]+|nan) ms, max ([\d.]+|nan) ms \((\d+) commands, "
    r"(\d+) unmatched\)")


class RealtimeQuality:
    """Fresh ticks and latencies of one run (see the module docstring). Times: ``stamp_ns``
    integer nanoseconds of simulated time, ``wall`` seconds of a monotonic clock."""

    def __init__(self) -> None:
        self._sent: dict[int, float] = {}
        self._order: deque[int] = deque()
        self._current: int | None = None
        self._current_fresh = False
        self.ticks = 0
        self.fresh = 0
        self.commands = 0
        self.unmatched = 0
        self.latencies: deque[float] = deque(maxlen=LATENCIES_KEPT)

    def sample(self, stamp_ns: int, wall: float) -> None:
        """The sensor sample of a control tick was published at ``wall``."""
        self._close_tick()
        self._current, self._current_fresh = stamp_ns, False
        self._sent[stamp_ns] = wall
        self._order.append(stamp_ns)
        while len(self._order) > KEPT_SAMPLES:
            self._sent.pop(self._order.popleft(), None)

    def command(self, stamp_ns: int, wall: float) -> float | None:
        """A motor command computed from the sample ``stamp_ns`` arrived at ``wall``; returns
        its latency [s] (None if the sample is not known)."""
        self.commands += 1
        sent = self._sent.get(stamp_ns)
        if sent is None:
            self.unmatched += 1
            return None
        lat = wall - sent
        self.latencies.append(lat)
        if stamp_ns == self._current:
            self._current_fresh = True
        return lat

    def _close_tick(self) -> None:
        if self._current is not None:
            self.ticks += 1
            self.fresh += int(self._current_fresh)
            self._current = None

    def summary(self) -> dict:
        """``ticks``, ``fresh``, ``fresh_share``, ``commands``, ``unmatched`` and
        ``latency_ms`` {median, p99, max, samples} (the newest tick if its command came)."""
        done = int(self._current is not None and self._current_fresh)
        ticks, fresh = self.ticks + done, self.fresh + done
        a = np.asarray(self.latencies, dtype=float) * 1e3
        lat = ({"median": float(np.median(a)), "p99": float(np.percentile(a, 99.0)),
                "max": float(a.max()), "samples": int(a.size)} if a.size else
               {"median": math.nan, "p99": math.nan, "max": math.nan, "samples": 0})
        return {"ticks": ticks, "fresh": fresh,
                "fresh_share": fresh / ticks if ticks else math.nan,
                "commands": self.commands, "unmatched": self.unmatched, "latency_ms": lat}

    def line(self) -> str:
        """The one log line :func:`parse_line` reads."""
        s = self.summary()
        lat = s["latency_ms"]
        share = 100.0 * s["fresh_share"] if s["ticks"] else 0.0
        return (f"{TAG} {s['fresh']} of {s['ticks']} ticks fresh ({share:.2f} %), "
                f"sensor-to-actuator latency median {lat['median']:.3f} ms, p99 "
                f"{lat['p99']:.3f} ms, max {lat['max']:.3f} ms ({s['commands']} commands, "
                f"{s['unmatched']} unmatched)")


def parse_line(log_text: str) -> dict | None:
    """The last :meth:`RealtimeQuality.line` in a log, as the dict of
    :meth:`RealtimeQuality.summary` (None if there is none)."""
    found = list(_LINE.finditer(log_text or ""))
    if not found:
        return None
    m = found[-1]
    fresh, ticks = int(m.group(1)), int(m.group(2))
    return {"ticks": ticks, "fresh": fresh, "fresh_share": fresh / ticks if ticks else math.nan,
            "commands": int(m.group(7)), "unmatched": int(m.group(8)),
            "latency_ms": {"median": float(m.group(4)), "p99": float(m.group(5)),
                           "max": float(m.group(6))}}
