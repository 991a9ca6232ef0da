"""Opt-in callback timing of the nodes (``QUAD_CALLBACK_TIMING=1``), for ``quad bench --pipeline``.

With the environment variable set, :class:`quad_control.nodes.common.QuadNode` wraps every
subscription callback with :func:`time.perf_counter` and, when the node is destroyed (SIGINT),
prints one line to stdout::

    QUAD_CALLBACK_TIMING {"node": "mixer", "all": {...}, "topics": {"/control/...": {...}}}

Each summary holds ``n``, ``median_us``, ``p99_us``, ``max_us`` and ``total_s``; ``cpu_s`` is
the CPU time of the whole process (all its threads, the DDS ones included) from the first
callback to the end of the last. The cost is three clock reads and a list append per callback
(about a microsecond). Pure Python; the
helpers :func:`percentile`, :func:`summarize` and :func:`parse_timing` are unit-tested.
"""

from __future__ import annotations

import inspect
import json
import math
import os
import time
from collections.abc import Callable

import numpy as np

ENV = "QUAD_CALLBACK_TIMING"
TAG = "QUAD_CALLBACK_TIMING"


def enabled() -> bool:
    return os.environ.get(ENV, "") not in ("", "0")


def percentile(values: list[float], q: float) -> float:
    """The ``q``-th percentile (0..100), numpy's linear interpolation; nan if empty."""
    return float(np.percentile(values, q)) if len(values) else math.nan


def summarize(durations_s: list[float]) -> dict:
    """``{n, median_us, p99_us, max_us, total_s}`` of callback durations [s]."""
    return {
        "n": len(durations_s),
        "median_us": percentile(durations_s, 50.0) * 1e6,
        "p99_us": percentile(durations_s, 99.0) * 1e6,
        "max_us": max(durations_s) * 1e6 if durations_s else math.nan,
        "total_s": sum(durations_s),
    }


class CallbackTimer:
    """Durations [s] of wrapped callbacks, per name (topic)."""

    def __init__(self, node_name: str) -> None:
        self.node_name = node_name
        self.durations: dict[str, list[float]] = {}
        #: process CPU time [s] (every thread: executor, DDS receive and event threads) at the
        #: start of the first callback and at the end of the last one
        self.cpu_first: float | None = None
        self.cpu_last: float | None = None

    def wrap(self, name: str, callback: Callable) -> Callable:
        """``callback`` timed under ``name``; a callback taking (msg, info) is left as is."""
        try:
            inspect.signature(callback).bind(object())
        except (TypeError, ValueError):
            return callback
        store = self.durations.setdefault(name, [])
        clock = time.perf_counter
        cpu = time.process_time

        def timed(msg):
            if self.cpu_first is None:
                self.cpu_first = cpu()
            t0 = clock()
            try:
                return callback(msg)
            finally:
                store.append(clock() - t0)
                self.cpu_last = cpu()

        return timed

    def summary(self) -> dict:
        every = [d for ds in self.durations.values() for d in ds]
        cpu = (self.cpu_last - self.cpu_first if self.cpu_first is not None
               and self.cpu_last is not None else math.nan)
        return {"node": self.node_name, "all": summarize(every), "cpu_s": cpu,
                "topics": {k: summarize(v) for k, v in self.durations.items() if v}}

    def line(self) -> str:
        return f"{TAG} {json.dumps(self.summary())}"


def parse_timing(log_text: str) -> dict | None:
    """The last timing summary printed in a node's log, or None."""
    out = None
    for line in log_text.splitlines():
        i = line.find(TAG + " {")
        if i >= 0:
            try:
                out = json.loads(line[i + len(TAG) + 1:])
            except json.JSONDecodeError:
                continue
    return out
