"""The soak benchmark (``quad bench --soak``, :mod:`quad_control.bench.soak`): the realtime
quality per window (:meth:`RealtimeQuality.close_window`, its log line), the window figures
from samples, the scenario cut, the ``/proc`` readers, and a 2-minute soak through the
pipeline that checks only what does not depend on the machine's speed (windows complete, RSS
of every node, losses counted, a clean end): no timing or fresh-share assertion."""

from __future__ import annotations

import math
import os

import pytest

from quad_control.bench import soak
from quad_control.nodes.realtime import (
    RealtimeQuality,
    parse_line,
    parse_windows,
    window_line,
)
from quad_control.nodes.status import NodeReport

MS = 1_000_000  # ns


# ---------------------------------------------------------------- realtime quality windows
def _flight(q: RealtimeQuality, n: int, window: int, stale: set[int]) -> list[dict]:
    """``n`` ticks 4 ms apart, the command 1 ms after its sample except for the ticks in
    ``stale`` (their command comes after the next sample); a window closed right after the
    sample of every ``window``-th tick, as the simulator does."""
    out = []
    for k in range(n):
        q.sample(k * 4 * MS, k * 0.004)
        if k and k % window == 0:
            out.append(q.close_window())
        if k - 1 in stale:
            q.command((k - 1) * 4 * MS, k * 0.004 + 0.0005)
        if k not in stale:
            q.command(k * 4 * MS, k * 0.004 + 0.001)
    return out


def test_every_tick_lands_in_exactly_one_window():
    q = RealtimeQuality(window=True)
    stale = {3, 9, 10, 17}
    ws = _flight(q, 31, 10, stale)  # windows of ticks 0-9, 10-19, 20-29; tick 30 open
    assert [w["ticks"] for w in ws] == [10, 10, 10]
    assert [w["fresh"] for w in ws] == [8, 8, 10]
    whole = q.summary()
    assert whole["ticks"] == 31 and whole["fresh"] == 27  # the open tick 30 got its command
    assert sum(w["ticks"] for w in ws) == 30 and sum(w["fresh"] for w in ws) == 26
    assert sum(w["commands"] for w in ws) + 1 == whole["commands"]  # tick 30's after the last
    assert ws[0]["latency_ms"]["median"] == pytest.approx(1.0)
    assert ws[1]["latency_ms"]["max"] == pytest.approx(4.5)  # tick 9's, after tick 10's sample
    assert all(w["unmatched"] == 0 for w in ws)


def test_a_window_without_ticks_and_the_plain_quality_keeps_nothing():
    q = RealtimeQuality(window=True)
    w = q.close_window()
    assert w["ticks"] == 0 and math.isnan(w["fresh_share"]) and w["latency_ms"]["samples"] == 0
    plain = RealtimeQuality()
    _flight(plain, 5, 1000, set())
    assert plain.window_latencies is None  # a run without windows does not grow
    with pytest.raises(RuntimeError):
        plain.close_window()


def test_window_line_round_trip_and_the_whole_run_line_apart():
    q = RealtimeQuality(window=True)
    ws = _flight(q, 21, 10, {4})
    log = "\n".join([
        "[INFO] [1.0] [dynamics_sim]: " + window_line(ws[0], 0.0, 0.04),
        "[INFO] [2.0] [dynamics_sim]: " + window_line(ws[1], 0.04, 0.08),
        "[INFO] [3.0] [dynamics_sim]: " + q.line(),
    ])
    parsed = parse_windows(log)
    assert [(p["t0_s"], p["t1_s"]) for p in parsed] == [(0.0, 0.04), (0.04, 0.08)]
    for p, w in zip(parsed, ws, strict=True):
        assert (p["ticks"], p["fresh"], p["commands"], p["unmatched"]) == (
            w["ticks"], w["fresh"], w["commands"], w["unmatched"])
        assert p["latency_ms"]["p99"] == pytest.approx(w["latency_ms"]["p99"], abs=1e-3)
    whole = parse_line(log)  # the window lines are not taken for the whole run's
    assert whole is not None and whole["ticks"] == q.summary()["ticks"]
    assert parse_line(window_line(ws[0], 0.0, 0.04)) is None


# ---------------------------------------------------------------- figures from samples
def _sample(wall: float, sim: float, rss: int, lost: int = 0, cpu: float = 0.0) -> dict:
    return {"wall_s": wall, "sim_s": sim, "rss_kib": {"a": rss, "b": 1000},
            "cpu_s": {"a": cpu, "b": cpu}, "lost": lost, "load1": 1.0}


def _quality(t0: float, t1: float, ticks: int) -> dict:
    return {"t0_s": t0, "t1_s": t1, "ticks": ticks, "fresh": ticks, "fresh_share": 1.0,
            "commands": ticks, "unmatched": 0,
            "latency_ms": {"median": 1.0, "p99": 2.0, "max": 3.0}}


def test_windows_growth_losses_and_completeness():
    samples = [_sample(t, t, 1000 + 10 * t, lost=(3 if t >= 70 else 0), cpu=0.5 * t)
               for t in range(0, 180, 5)]
    quality = [_quality(0, 60, 15000), _quality(60, 120, 15000), _quality(120, 180, 14999)]
    ws = soak.soak_windows(samples, quality, 180.0, 60.0, 250.0, nodes=("a", "b"))
    assert [(w["t0_s"], w["t1_s"]) for w in ws] == [(0, 60), (60, 120), (120, 180)]
    assert [w["samples"] for w in ws] == [12, 12, 12]
    assert ws[0]["rss_kib"]["a"] == {"end": 1550, "max": 1550}
    assert ws[2]["growth"]["a"] == pytest.approx(2750 / 1550 - 1)
    assert ws[2]["growth"]["b"] == 0.0 and ws[0]["growth"]["a"] == 0.0
    assert [w["lost"] for w in ws] == [0, 3, 0]
    assert ws[1]["rtf"] == pytest.approx(1.0) and ws[1]["cpu_share"] == pytest.approx(1.0)
    assert [w["complete"] for w in ws] == [True, True, False]  # one tick short
    assert [w["max_sample_gap_s"] for w in ws] == [5, 5, 5]
    missing = soak.soak_windows(samples[:20], quality, 180.0, 60.0, 250.0, nodes=("a", "b"))
    assert not missing[2]["complete"] and missing[2]["samples"] == 0
    assert not soak.soak_windows(samples, quality, 180.0, 60.0, 250.0,
                                 nodes=("a", "c"))[0]["complete"]  # no RSS of node c


def test_goals():
    samples = [_sample(t, t, 1000 + t // 2) for t in range(0, 120, 5)]
    ws = soak.soak_windows(samples, [_quality(0, 60, 15000), _quality(60, 120, 15000)], 120.0,
                           60.0, 250.0, nodes=("a", "b"))
    g = soak.soak_goals(ws, lost=0, drained=True)
    assert g["rss"]["met"] and g["rss"]["node"] == "a" and g["fresh"]["met"] and g["lost"]["met"]
    ws[1]["quality"]["fresh_share"] = 0.98
    g = soak.soak_goals(ws, lost=2, drained=True)
    assert not g["fresh"]["met"] and g["fresh"]["min_share"] == 0.98 and not g["lost"]["met"]
    assert not soak.soak_goals(ws, lost=0, drained=False)["lost"]["met"]


def test_lost_total_sums_the_recorders_lost_counts():
    r = NodeReport("bag_recorder", "running", values={"lost:/a": "2", "lost:/b": "3", "x": "9"})
    assert soak.lost_total(r) == 5 and soak.lost_total(None) == 0


def test_scenario_cut_and_window_length():
    sc = soak.soak_scenario(2)
    assert sc.duration == 120.0 and sc.setpoints[0].t == 0.0
    assert all(sp.t < 120.0 for sp in sc.setpoints) and len(sc.setpoints) == 4
    assert sc.gusts and max(g.t_end for g in sc.gusts) <= 120.0
    full = soak.soak_scenario(30)
    assert full.duration == 1800.0 and len(full.setpoints) == 60
    assert full.params["dynamics_sim"]["mode"] == "realtime"
    assert soak.window_length(120.0) == 60.0 and soak.window_length(1800.0) == 300.0


def test_the_30_minute_soak_parameter_files_pass_the_size_limits(tmp_path):
    """The gusts of 30 min are the simulator's largest parameter: its file must stay under
    :data:`quad_control.limits.MAX_FILE_BYTES`, which every node checks before rcl reads it."""
    from quad_control.limits import MAX_FILE_BYTES
    from quad_control.loop.configuration import node_parameters
    from quad_control.nodes.common import check_params_file
    from quad_control.ros.graph import write_params_file

    sc = soak.soak_scenario(30)
    params = node_parameters(sc, "baseline", {"dynamics_sim": {"quality_window_s": 300.0}})
    for node, p in params.items():
        f = write_params_file(tmp_path / f"{node}.yaml", node, p)
        assert f.stat().st_size < MAX_FILE_BYTES, (node, f.stat().st_size)
        check_params_file(node, str(f))


def test_proc_readers():
    assert soak.read_rss_kib(os.getpid()) > 0
    assert soak.read_cpu_s(os.getpid()) > 0
    gone = 2 ** 22 + 12345  # above the default pid_max: no such process
    assert soak.read_rss_kib(gone) is None and soak.read_cpu_s(gone) is None


# ---------------------------------------------------------------- a 2-minute soak
@pytest.mark.integration
@pytest.mark.realtime
def test_two_minute_soak(tmp_path):
    """Two 1-minute windows through the five-node pipeline with the recorder at real-time
    factor 1. Checked: both windows complete (the simulator's window line with all 15 000 ticks,
    RSS samples of every node), RSS > 0 for every node in every window, the recorder's loss
    count reported and 0 with every published message in the bag, every node exited 0, the
    report prints. Not checked: fresh share, latency, RSS growth, the flight (machine speed)."""
    r = soak.run_soak(2.0, keep=tmp_path / "soak", progress=False)
    assert r["error"] is None, r["error"]
    assert r["exit_codes"] and all(c == 0 for c in r["exit_codes"].values()), r["exit_codes"]
    ws = r["windows"]
    assert [(w["t0_s"], w["t1_s"]) for w in ws] == [(0.0, 60.0), (60.0, 120.0)]
    for w in ws:
        assert w["complete"], w
        assert w["quality"]["ticks"] == w["ticks_expected"] == 15000
        assert set(w["rss_kib"]) == set(soak.NODES)
        assert all(v["end"] > 0 and v["max"] >= v["end"] for v in w["rss_kib"].values())
        assert w["lost"] == 0
    assert r["lost"] == 0 and r["drained"]
    assert r["published"] and all(n > 0 for n in r["published"].values())
    assert (tmp_path / "soak" / "soak.json").is_file()
    import io

    buf = io.StringIO()
    soak.print_soak(r, out=buf)
    text = buf.getvalue()
    assert "goal: RSS growth" in text and "goal: 0 messages lost" in text
