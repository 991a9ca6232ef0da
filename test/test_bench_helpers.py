"""Pure helpers of the benchmarks: callback-timing summaries and log parsing (no ROS graph)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from quad_control.nodes.timing import CallbackTimer, parse_timing, percentile, summarize


@pytest.mark.parametrize("q", [0.0, 10.0, 50.0, 99.0, 100.0])
def test_percentile_matches_numpy(q: float) -> None:
    rng = np.random.default_rng(1)
    x = rng.exponential(size=101).tolist()
    assert percentile(x, q) == pytest.approx(float(np.percentile(x, q)), rel=1e-12)
    assert percentile([3.0], q) == 3.0
    assert math.isnan(percentile([], q))


def test_summarize_units() -> None:
    s = summarize([1e-6, 2e-6, 3e-6])
    assert s["n"] == 3
    assert s["median_us"] == pytest.approx(2.0)
    assert s["max_us"] == pytest.approx(3.0)
    assert s["total_s"] == pytest.approx(6e-6)
    assert summarize([])["n"] == 0


def test_timer_wraps_and_round_trips_through_a_log() -> None:
    t = CallbackTimer("mixer")
    seen = []
    cb = t.wrap("/a", seen.append)
    for i in range(5):
        cb(i)
    assert seen == list(range(5))

    def two(msg, info):  # (msg, message_info) callbacks are left as they are
        return msg

    assert t.wrap("/b", two) is two
    log = "[INFO] [1.0] [mixer]: waiting for x\n" + t.line() + "\n"
    got = parse_timing(log)
    assert got["node"] == "mixer"
    assert got["all"]["n"] == 5 and got["topics"]["/a"]["n"] == 5
    assert 0.0 <= got["cpu_s"] < 1.0  # process CPU time from the first to the last callback
    assert "/b" not in got["topics"]
    assert parse_timing("no summary here") is None


def test_ring_result_parsing() -> None:
    from quad_control.ros.ring import parse_result

    assert parse_result('x\nRING_RESULT {"cycles": 3, "cycles_per_s": 2.0}\n')["cycles"] == 3
    assert parse_result("") is None
    cpu = parse_result('RING_CPU {"hop": "rate", "cpu_s": 1.5}', "RING_CPU")
    assert cpu == {"hop": "rate", "cpu_s": 1.5}


def test_pipeline_figures_come_from_the_simulator_status() -> None:
    from quad_control.bench.pipeline import pipeline_figures

    # sim time and real-time factor: the simulator's final /quad/status (PipelineRun fields)
    run = SimpleNamespace(wall_time_s=4.0, sim_time_s=0.8, real_time_factor=0.4,
                          node_logs={}, exit_codes={"mixer": 0})
    f = pipeline_figures(SimpleNamespace(duration=0.8), run, 250.0)
    assert f["rtf"] == pytest.approx(0.4)
    assert f["wall_s"] == pytest.approx(2.0)
    assert f["rtf_incl"] == pytest.approx(0.2)
    assert f["cycles_per_s"] == pytest.approx(100.0)
    assert f["timing"]["mixer"] is None
