"""Realtime quality (fresh ticks, sensor-to-actuator latency) and the scheduling hint: unit
tests of :mod:`quad_control.nodes.realtime` and ``QuadNode._apply_scheduling`` (no ROS
processes), the fused setpoint's conversion and check."""

from __future__ import annotations

import math
import os
import re
from types import SimpleNamespace

import numpy as np
import pytest

from quad_control.loop.stages import CascadeCommand
from quad_control.nodes import convert, inputs
from quad_control.nodes.realtime import KEPT_SAMPLES, RealtimeQuality, parse_line
from quad_sim.validation import InputError

MS = 1_000_000  # ns


def test_fresh_only_when_the_command_of_that_tick_comes_before_the_next_sample():
    q = RealtimeQuality()
    q.sample(0, 10.000)
    assert q.command(0, 10.002) == pytest.approx(0.002)   # tick 0: fresh, 2 ms
    q.sample(4 * MS, 10.004)
    q.sample(8 * MS, 10.008)                               # tick 1 got nothing: stale
    assert q.command(4 * MS, 10.009) == pytest.approx(0.005)  # late: latency, not fresh
    q.command(8 * MS, 10.0095)                             # tick 2: fresh
    q.sample(12 * MS, 10.012)                              # tick 3: open, no command yet
    s = q.summary()
    assert (s["ticks"], s["fresh"], s["commands"], s["unmatched"]) == (3, 2, 3, 0)
    assert s["fresh_share"] == pytest.approx(2 / 3)
    lat = s["latency_ms"]
    assert lat["samples"] == 3 and lat["max"] == pytest.approx(5.0)
    assert lat["median"] == pytest.approx(2.0)
    q.command(12 * MS, 10.013)                             # the open tick's command came
    assert q.summary()["ticks"] == 4 and q.summary()["fresh"] == 3
    assert q.summary() == q.summary()                      # summary changes nothing


def test_unknown_or_forgotten_samples_count_as_unmatched():
    q = RealtimeQuality()
    assert q.command(5, 1.0) is None  # before any sample
    for k in range(KEPT_SAMPLES + 3):
        q.sample(k * MS, k * 1e-3)
    assert q.command(0, 99.0) is None  # forgotten: older than KEPT_SAMPLES ticks
    assert q.command((KEPT_SAMPLES + 2) * MS, (KEPT_SAMPLES + 2) * 1e-3 + 0.001) is not None
    s = q.summary()
    assert s["unmatched"] == 2 and s["commands"] == 3 and s["latency_ms"]["samples"] == 1


def test_summary_without_commands_and_line_round_trip():
    q = RealtimeQuality()
    s = q.summary()
    assert s["ticks"] == 0 and math.isnan(s["fresh_share"]) and math.isnan(s["latency_ms"]["p99"])
    rng = np.random.default_rng(3)
    for k in range(200):
        q.sample(k * 4 * MS, k * 0.004)
        if k % 5:
            q.command(k * 4 * MS, k * 0.004 + float(rng.uniform(0.001, 0.003)))
    s = q.summary()
    back = parse_line("other line\n[dynamics_sim] " + q.line() + "\nmore")
    assert back["ticks"] == s["ticks"] and back["fresh"] == s["fresh"] == 160
    assert back["commands"] == 160 and back["unmatched"] == 0
    for k in ("median", "p99", "max"):
        assert back["latency_ms"][k] == pytest.approx(s["latency_ms"][k], abs=1e-3)
    assert parse_line("no such line") is None


def _fake(params: dict, latest: bool = False):
    warnings: list[str] = []
    return SimpleNamespace(params=params, latest=latest, AUTO_FIFO_PRIORITY=10,
                           get_logger=lambda: SimpleNamespace(warning=warnings.append)), warnings


@pytest.mark.parametrize(("prio", "latest", "mode", "want"), [
    (0, True, "realtime", None), (-1, False, "lockstep", None), (-1, True, "lockstep", 10),
    (-1, False, "realtime", 10), (42, False, "lockstep", 42)])
def test_scheduling_hint_policy_and_refusal(monkeypatch, prio, latest, mode, want):
    from quad_control.nodes.common import QuadNode

    calls: list[tuple[int, int]] = []

    def refuse(tid, policy, param):
        calls.append((policy, param.sched_priority))
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    node, warnings = _fake({"realtime_priority": prio, "mode": mode}, latest)
    assert QuadNode._apply_scheduling(node) == "normal"
    if want is None:
        assert calls == [] and warnings == []
    else:  # tried with SCHED_FIFO at the priority, refused: one warning naming the parameter
        assert calls and calls[0] == (os.SCHED_FIFO, want)
        assert len(warnings) == 1 and f"realtime_priority = {want}" in warnings[0]
        assert "normal scheduler" in warnings[0]

    applied: list[int] = []
    monkeypatch.setattr(os, "sched_setscheduler",
                        lambda tid, policy, param: applied.append(tid))
    node, warnings = _fake({"realtime_priority": prio, "mode": mode}, latest)
    got = QuadNode._apply_scheduling(node)
    assert got == ("normal" if want is None else f"fifo:{want}")
    if want is not None:  # every thread of the process
        assert len(applied) == len(os.listdir("/proc/self/task")) and warnings == []


def test_fused_setpoint_message_and_its_check():
    c = CascadeCommand(0.008, 19.5, np.array([0.1, -0.2, 0.3]), np.array([0.0, 0.0, 0.0, 1.0]))
    m = convert.rates_setpoint_msg(c)
    assert m.header.frame_id == convert.BODY and convert.seconds(m.header.stamp) == 0.008
    assert (m.twist.linear.x, m.twist.linear.y, m.twist.linear.z) == (0.0, 0.0, 19.5)
    t, thrust, rate = inputs.check_rates_setpoint(m, 50.0)
    assert (t, thrust) == (0.008, 19.5)
    np.testing.assert_array_equal(rate, c.rate_sp)
    # refilled in place: a reused message carries the new values only
    m2 = convert.rates_setpoint_msg(CascadeCommand(0.012, 5.0, np.zeros(3), c.attitude_sp), m)
    assert m2 is m and convert.seconds(m.header.stamp) == 0.012 and m.twist.linear.z == 5.0
    for field, value, why in (("z", math.nan, "not finite"), ("z", 60.0, "outside [0, 50] N"),
                              ("z", -1.0, "outside [0, 50] N")):
        bad = convert.rates_setpoint_msg(c)
        setattr(bad.twist.linear, field, value)
        with pytest.raises(InputError, match=r"twist\.linear\.z.*" + re.escape(why)):
            inputs.check_rates_setpoint(bad, 50.0)
    bad = convert.rates_setpoint_msg(c)
    bad.twist.angular.y = math.inf
    with pytest.raises(InputError, match=r"twist\.angular"):
        inputs.check_rates_setpoint(bad, 50.0)
    bad = convert.rates_setpoint_msg(c)
    bad.header.frame_id = "world"
    with pytest.raises(InputError, match="frame_id"):
        inputs.check_rates_setpoint(bad, 50.0)


def test_recorder_priority_follows_the_chain():
    """A chain on SCHED_FIFO gets a recorder at its highest priority (a normal one loses
    messages beside it); a chain on the normal scheduler a normal recorder."""
    from quad_control.ros.pipeline import recorder_priority

    def params(mode: str, **prios) -> dict:
        out = {n: {"realtime_priority": -1} for n in ("sensor_emulator", "cascade_controller",
                                                      "rate_controller", "mixer")}
        out["dynamics_sim"] = {"mode": mode, "realtime_priority": -1}
        for n, p in prios.items():
            out[n]["realtime_priority"] = p
        return out

    assert recorder_priority(params("lockstep")) == 0
    assert recorder_priority(params("realtime")) == 10
    assert recorder_priority(params("lockstep", mixer=30)) == 30
    assert recorder_priority(params("realtime", mixer=0, cascade_controller=5)) == 10
    assert recorder_priority(params("lockstep", **dict.fromkeys(
        ("sensor_emulator", "cascade_controller", "rate_controller", "mixer", "dynamics_sim"),
        0))) == 0
