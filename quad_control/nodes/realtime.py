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

Windows (``RealtimeQuality(window=True)``): :meth:`RealtimeQuality.close_window` summarises the
ticks closed and the commands arrived since the previous call and starts a new window; the
simulator calls it right after the sample of a window's first tick (the tick before it is
closed by then, so every tick lands in exactly one window) and logs
:func:`window_line` (``dynamics_sim.quality_window_s``); :func:`parse_windows` reads them back
(``quad bench --soak``).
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
#: the tag of a window's line: ``realtime quality window [t0, t1) s: ...`` (simulated time)
WINDOW_TAG = "realtime quality window"
_BODY = (r" (\d+) of (\d+) ticks fresh \(([\d.]+) %\), sensor-to-actuator latency "
         r"median ([\d.]+|nan) ms, p99 ([\d.]+|nan) ms, max ([\d.]+|nan) ms \((\d+) commands, "
         r"(\d+) unmatched\)")
_LINE = re.compile(re.escape(TAG) + _BODY)
_WINDOW = re.compile(re.escape(WINDOW_TAG) + r" \[([\d.]+), ([\d.]+)\) s:" + _BODY)


class RealtimeQuality:
    """Fresh ticks and latencies of one run (see the module docstring). Times: ``stamp_ns``
    integer nanoseconds of simulated time, ``wall`` seconds of a monotonic clock."""

    def __init__(self, window: bool = False) -> None:
        self._sent: dict[int, float] = {}
        self._order: deque[int] = deque()
        self._current: int | None = None
        self._current_fresh = False
        self.ticks = 0
        self.fresh = 0
        self.commands = 0
        self.unmatched = 0
        self.latencies: deque[float] = deque(maxlen=LATENCIES_KEPT)
        #: ``window``: the latencies [s] since the last :meth:`close_window` (else None: nothing
        #: kept, so a run that never closes a window does not grow)
        self.window_latencies: list[float] | None = [] if window else None
        self._window0 = (0, 0, 0, 0)  # ticks, fresh, commands, unmatched at the window start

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
        if self.window_latencies is not None:
            self.window_latencies.append(lat)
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
        return _summary(self.ticks + done, self.fresh + done, self.commands, self.unmatched,
                        self.latencies)

    def close_window(self) -> dict:
        """The :meth:`summary` of the window that ends now (ticks closed, commands arrived
        since the previous call or the start; the open tick belongs to the next window), and
        start the next one. Needs ``window=True``."""
        if self.window_latencies is None:
            raise RuntimeError("RealtimeQuality(window=True) keeps the window's latencies")
        t0, f0, c0, u0 = self._window0
        out = _summary(self.ticks - t0, self.fresh - f0, self.commands - c0,
                       self.unmatched - u0, self.window_latencies)
        self._window0 = (self.ticks, self.fresh, self.commands, self.unmatched)
        self.window_latencies = []
        return out

    def line(self) -> str:
        """The one log line :func:`parse_line` reads."""
        return f"{TAG} {_text(self.summary())}"


def _summary(ticks: int, fresh: int, commands: int, unmatched: int, latencies) -> dict:
    a = np.asarray(latencies, dtype=float) * 1e3
    lat = ({"median": float(np.median(a)), "p99": float(np.percentile(a, 99.0)),
            "max": float(a.max()), "samples": int(a.size)} if a.size else
           {"median": math.nan, "p99": math.nan, "max": math.nan, "samples": 0})
    return {"ticks": ticks, "fresh": fresh, "fresh_share": fresh / ticks if ticks else math.nan,
            "commands": commands, "unmatched": unmatched, "latency_ms": lat}


def _text(s: dict) -> str:
    lat = s["latency_ms"]
    share = 100.0 * s["fresh_share"] if s["ticks"] else 0.0
    return (f"{s['fresh']} of {s['ticks']} ticks fresh ({share:.2f} %), "
            f"sensor-to-actuator latency median {lat['median']:.3f} ms, p99 "
            f"{lat['p99']:.3f} ms, max {lat['max']:.3f} ms ({s['commands']} commands, "
            f"{s['unmatched']} unmatched)")


def window_line(summary: dict, t0: float, t1: float) -> str:
    """The log line of one window (a :meth:`RealtimeQuality.close_window` summary) of
    simulated time [t0, t1) [s], which :func:`parse_windows` reads."""
    return f"{WINDOW_TAG} [{t0:.3f}, {t1:.3f}) s: {_text(summary)}"


def _parsed(m: re.Match, i: int) -> dict:
    """The summary dict of a match whose body groups start at group ``i``."""
    g = [m.group(i + k) for k in range(8)]
    fresh, ticks = int(g[0]), int(g[1])
    return {"ticks": ticks, "fresh": fresh, "fresh_share": fresh / ticks if ticks else math.nan,
            "commands": int(g[6]), "unmatched": int(g[7]),
            "latency_ms": {"median": float(g[3]), "p99": float(g[4]), "max": float(g[5])}}


def parse_windows(log_text: str) -> list[dict]:
    """Every :func:`window_line` in a log, in order: the summary dict with ``t0_s`` and
    ``t1_s`` (simulated time [s])."""
    return [{"t0_s": float(m.group(1)), "t1_s": float(m.group(2)), **_parsed(m, 3)}
            for m in _WINDOW.finditer(log_text or "")]


def parse_line(log_text: str) -> dict | None:
    """The last :meth:`RealtimeQuality.line` in a log, as the dict of
    :meth:`RealtimeQuality.summary` (None if there is none)."""
    found = list(_LINE.finditer(log_text or ""))
    return _parsed(found[-1], 1) if found else None
