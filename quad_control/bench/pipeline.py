"""``quad bench --pipeline``: the five-node lockstep pipeline against its two references.

In one run it prints

- the in-process closed loop (:func:`quad_control.bench.inprocess.bench_inprocess`);
- the bare ring of four rclpy processes passing one ``sensor_msgs/Imu`` around
  (:mod:`quad_control.ros.ring`) with rclpy's stock executor: the reference floor;
  the same ring with two messages per hop, whose difference is the cost of one more message
  between two nodes; and the ring spun by the nodes' own
  :class:`~quad_control.nodes.executor.LeanExecutor`, the floor of what the nodes run;
- the pipeline (:func:`quad_control.ros.pipeline.run_pipeline`, each node its own process)
  on the step scenario at the default rates (IMU = rate loop = cascade = 250 Hz) and with the
  IMU and rate loop at 500 Hz (cascade 250 Hz): real-time factor excluding start-up (the
  simulator's own: simulated time over the wall time from the truth at t = 0 to the last
  tick; nothing in this process subscribes to the chain) and including it (duration over the
  wall time from the first process start), the control cycles per second (IMU ticks per wall
  second) and their ratio to the ring's, and each node's callback time (median, p99;
  ``QUAD_CALLBACK_TIMING=1``, see :mod:`quad_control.nodes.timing`); the pipeline runs with
  the ``bag_recorder`` on (a bag in a temporary folder, every message counted), as an
  experiment does, and its CPU is shown beside the five nodes';
- the sensor-to-actuator latency and the share of fresh ticks of every run
  (:mod:`quad_control.nodes.realtime`, the simulator's ``realtime quality:`` line), and two
  runs in ``mode: realtime`` at real-time factor 1 (250 Hz, and the rate loop at 500 Hz);
- the 500 / 250 Hz lockstep run once more with every chain node (and the recorder) on
  SCHED_FIFO priority 10 (``realtime_priority: 10``), the scheduling hint a user may set.

Figures, not tests: nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
from pathlib import Path

from quad_control.bench.inprocess import bench_inprocess
from quad_control.loop.configuration import node_parameters
from quad_control.loop.scenario import load_scenario
from quad_control.nodes.realtime import parse_line as parse_quality
from quad_control.nodes.timing import ENV as TIMING_ENV
from quad_control.nodes.timing import parse_timing
from quad_control.ros.pipeline import run_pipeline
from quad_control.ros.ring import HOPS as RING_HOPS
from quad_control.ros.ring import run_ring

#: Rates of the two pipeline runs: name -> node-parameter overrides.
RATE_CASES = {
    "250 Hz": {},
    "500 Hz": {"sensor_emulator": {"imu.rate_hz": 500.0},
               "rate_controller": {"rate_hz": 500.0}},
}
#: The suggested rates with the chain (and the recorder) on SCHED_FIFO priority 10
#: (``realtime_priority``; lockstep runs on the normal scheduler by default).
FIFO_CASES = {"500 Hz FIFO": {**RATE_CASES["500 Hz"], **{
    n: {**RATE_CASES["500 Hz"].get(n, {}), "realtime_priority": 10}
    for n in ("dynamics_sim", "sensor_emulator", "cascade_controller", "rate_controller",
              "mixer")}}}
#: The realtime runs (real-time factor 1, the chain with ``sync: latest``).
REALTIME = {"mode": "realtime", "real_time_factor": 1.0}
REALTIME_CASES = {
    "realtime 250 Hz": {"dynamics_sim": dict(REALTIME)},
    "realtime 500 Hz": {**RATE_CASES["500 Hz"], "dynamics_sim": dict(REALTIME)},
}
NODE_ORDER = ("dynamics_sim", "sensor_emulator", "cascade_controller", "rate_controller",
              "mixer")
#: Reference goals printed beside the figures (issue 18): at the 500 / 250 Hz rates, pipeline
#: cycles >= 62 % of the ring's and RTF >= 1 on a run whose ring does >= 800 cycles/s; at RTF 1
#: and 250 Hz, >= 99 % fresh ticks and a p99 sensor-to-actuator latency below one tick.
RATIO_GOAL = 0.62
RTF_GOAL = 1.0
RING_GOAL = 800.0
FRESH_GOAL = 0.99


def pipeline_figures(sc, run, control_hz: float) -> dict:
    """RTF excluding / including start-up, control cycles/s, per-node callback summaries.

    Excluding start-up: the simulator's own figure (simulated time over the wall time from the
    truth at t = 0 to the last tick, from its final ``/quad/status``: ``run.sim_time_s``,
    ``run.real_time_factor``): no reader in this process adds a delivery to any topic of the
    chain."""
    sim, rtf = run.sim_time_s, run.real_time_factor
    rtf = float("nan") if rtf is None else rtf
    return {
        "sim_s": sim,
        "wall_s": sim / rtf,
        "rtf": rtf,
        "wall_incl_s": run.wall_time_s,
        "rtf_incl": sc.duration / run.wall_time_s,
        "cycles_per_s": rtf * control_hz,
        "control_hz": control_hz,
        "timing": {n: parse_timing(run.node_logs.get(n, ""))
                   for n in (*NODE_ORDER, "bag_recorder")},
        "quality": parse_quality(run.node_logs.get("dynamics_sim", "")),
        "exit_codes": run.exit_codes,
    }


def bench_pipeline(scenario_path: str, overrides: dict | None = None,
                   record: bool = True) -> dict:
    """One pipeline run with callback timing; ``record``: with the ``bag_recorder`` (a bag in
    a temporary folder, deleted after; the runner checks that it got every message)."""
    sc = load_scenario(scenario_path)
    params = node_parameters(sc, "baseline", overrides)
    control_hz = float(params["dynamics_sim"]["control_rate_hz"])
    old = os.environ.get(TIMING_ENV)
    os.environ[TIMING_ENV] = "1"
    try:
        with tempfile.TemporaryDirectory(prefix="quad_bench_") as tmp:
            run = run_pipeline(sc, overrides=overrides, progress=False,
                               bag=Path(tmp) / "bag" if record else None)
    finally:
        if old is None:
            os.environ.pop(TIMING_ENV, None)
        else:
            os.environ[TIMING_ENV] = old
    out = pipeline_figures(sc, run, control_hz)
    out["cascade_hz"] = float(params["cascade_controller"]["rate_hz"])
    out["recorder"] = record
    out["mode"] = params["dynamics_sim"]["mode"]
    return out


def _quality_rows(p: dict) -> tuple[str, str, str, str]:
    q = p.get("quality")
    if not q:
        return "-", "-", "-", "-"
    lat = q["latency_ms"]
    return (f"{q['fresh_share']:.2%}", f"{lat['median']:.2f}", f"{lat['p99']:.2f}",
            f"{lat['max']:.2f}")


def _fmt_us(x) -> str:
    return f"{x:9.0f}" if x == x else "        -"


def print_report(inproc: dict, ring: dict, pipes: dict[str, dict], scenario_name: str,
                 verbose: bool = True, ring2: dict | None = None,
                 ring_lean: dict | None = None) -> None:
    line = "-" * 78
    print(line)
    load = " / ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"pipeline benchmark, scenario {scenario_name}, {os.cpu_count()} CPU(s), "
          f"load average {load} (1/5/15 min, at the end)")
    print(line)
    print(f"in-process closed loop   : {inproc['closed_loop_steps_per_s']:8.0f} physics steps/s"
          f"   RTF {inproc['real_time_factor']:6.2f}   (cascade {inproc['cascade_hz']:.0f} Hz, "
          f"rate loop {inproc['rate_hz']:.0f} Hz)")
    print(f"bare ring, 4 processes   : {ring['cycles_per_s']:8.0f} cycles/s"
          f"   {ring['hop_ms']:.3f} ms per hop   ({ring['cycles']} cycles after warm-up)")
    if "cpu_us_per_cycle" in ring:
        print(f"                           CPU of the four processes: "
              f"{ring['cpu_us_per_cycle']:.0f} us per cycle, "
              f"{ring['cpu_us_per_cycle'] / len(RING_HOPS):.0f} us per delivered message")
    if ring2 is not None:  # the cost of a second message per hop (the pipeline moves 9 / 5)
        extra = ring2["hop_ms"] - ring["hop_ms"]
        print(f"ring, 2 messages per hop : {ring2['cycles_per_s']:8.0f} cycles/s"
              f"   +{extra:.3f} ms per extra message per hop")
    if ring_lean is not None:
        print(f"ring, LeanExecutor       : {ring_lean['cycles_per_s']:8.0f} cycles/s"
              f"   {ring_lean['hop_ms']:.3f} ms per hop   (the nodes' executor)")
    print(line)
    print(f"{'five-node lockstep pipeline':28s}" + "".join(f"{k:>16s}" for k in pipes))
    rows = [
        ("IMU / rate loop [Hz]", lambda p: f"{p['control_hz']:.0f}"),
        ("cascade [Hz]", lambda p: f"{p.get('cascade_hz', math.nan):.0f}"),
        ("simulated time [s]", lambda p: f"{p['sim_s']:.3f}"),
        ("wall time from t = 0 [s]", lambda p: f"{p['wall_s']:.2f}"),
        ("RTF (excl. start-up)", lambda p: f"{p['rtf']:.3f}"),
        ("wall incl. start-up [s]", lambda p: f"{p['wall_incl_s']:.2f}"),
        ("RTF (incl. start-up)", lambda p: f"{p['rtf_incl']:.3f}"),
        ("control cycles/s", lambda p: f"{p['cycles_per_s']:.0f}"),
        ("cycles/s / ring", lambda p: f"{p['cycles_per_s'] / ring['cycles_per_s']:.1%}"
         if p.get("mode") != "realtime" else "(paced)"),
        ("cycles/s / lean ring", lambda p: f"{p['cycles_per_s'] / ring_lean['cycles_per_s']:.1%}"
         if ring_lean and p.get("mode") != "realtime" else "-"),
        ("fresh ticks", lambda p: _quality_rows(p)[0]),
        ("sensor->actuator med [ms]", lambda p: _quality_rows(p)[1]),
        ("sensor->actuator p99 [ms]", lambda p: _quality_rows(p)[2]),
        ("sensor->actuator max [ms]", lambda p: _quality_rows(p)[3]),
        ("bag recorder on", lambda p: "yes" if p.get("recorder") else "no"),
        ("exit codes all 0", lambda p: "yes" if all(c == 0 for c in p["exit_codes"].values())
         else str(p["exit_codes"])),
    ]
    for label, f in rows:
        print(f"  {label:26s}" + "".join(f"{f(p):>16s}" for p in pipes.values()))
    for case, p in pipes.items():
        print(line)
        print(f"callback time per node, {case} (all subscription callbacks of the node; "
              "per tick = busy / ticks)")
        print(f"  {'node':28s}{'callbacks':>10s}{'median us':>11s}{'p99 us':>10s}"
              f"{'max us':>10s}{'busy s':>9s}{'busy/wall':>10s}{'us/tick':>9s}{'CPU us/tick':>12s}")
        ticks = round(p["sim_s"] * p["control_hz"])
        total_tick = 0.0
        total_cpu = 0.0
        for n in (*NODE_ORDER, "bag_recorder") if p.get("recorder") else NODE_ORDER:
            t = p["timing"].get(n)
            if n == "bag_recorder":
                print(f"  {'(recorder, not on the chain)':28s}")
            if t is None:
                print(f"  {n:28s}   (no timing line in its log)")
                continue
            a = t["all"]
            busy = a["total_s"] / p["wall_incl_s"] if p["wall_incl_s"] else float("nan")
            per_tick = a["total_s"] / ticks * 1e6 if ticks else float("nan")
            cpu_tick = t.get("cpu_s", float("nan")) / ticks * 1e6 if ticks else float("nan")
            if n == "bag_recorder":
                p["recorder_cpu_us_per_tick"] = cpu_tick
            else:
                total_tick += per_tick
                total_cpu += cpu_tick
            print(f"  {n:28s}{a['n']:10d}{_fmt_us(a['median_us']):>11s}"
                  f"{_fmt_us(a['p99_us']):>10s}{_fmt_us(a['max_us']):>10s}"
                  f"{a['total_s']:9.2f}{busy:10.1%}{per_tick:9.0f}{cpu_tick:12.0f}")
            if verbose:
                for topic, b in t["topics"].items():
                    print(f"    {topic:26s}{b['n']:10d}{_fmt_us(b['median_us']):>11s}"
                          f"{_fmt_us(b['p99_us']):>10s}{_fmt_us(b['max_us']):>10s}"
                          f"{b['total_s']:9.2f}")
        print(f"  {'sum over the five chain nodes (serial callback time per tick)':79s}"
              f"{total_tick:9.0f}"
              f"{total_cpu:12.0f}   (1 / cycles/s = {1e6 / p['cycles_per_s']:.0f} us)")
        ncpu = os.cpu_count() or 1
        p["cpu_us_per_tick"] = total_cpu
        if total_cpu == total_cpu and total_cpu > 0:
            bound = ncpu * 1e6 / total_cpu
            rec = p.get("recorder_cpu_us_per_tick", 0.0)
            rec = rec if rec == rec else 0.0
            bound_all = ncpu * 1e6 / (total_cpu + rec)
            print(f"  CPU of the five processes (every thread) per tick: {total_cpu:.0f} us, so "
                  f"even with all {ncpu} cores busy all the time at most {bound:.0f} cycles/s "
                  f"({bound / ring['cycles_per_s']:.0%} of the ring); with the recorder's "
                  f"{rec:.0f} us at most {bound_all:.0f}")
    print(line)
    p500 = pipes.get("500 Hz")
    p250 = pipes.get("250 Hz")
    fast = ring["cycles_per_s"] >= RING_GOAL
    print(f"bare ring {ring['cycles_per_s']:.0f} cycles/s: "
          + ("the goals below apply (>= 800)" if fast else
             f"below the {RING_GOAL:.0f} cycles/s the goals assume (a loaded or slower "
             "machine): compare the ratios"))
    pfifo = pipes.get("500 Hz FIFO")
    for case, p in (("500 Hz (the suggested rates)", p500), ("500 Hz, chain on SCHED_FIFO", pfifo),
                    ("250 Hz", p250)):
        if not p:
            continue
        ratio = p["cycles_per_s"] / ring["cycles_per_s"]
        lean = (f"; against the ring with the nodes' LeanExecutor "
                f"{p['cycles_per_s'] / ring_lean['cycles_per_s']:.1%}" if ring_lean else "")
        print(f"goal: pipeline cycles >= {RATIO_GOAL:.0%} of the ring's at {case}: {ratio:.1%} "
              f"-> {'met' if ratio >= RATIO_GOAL else 'NOT met'}{lean}")
    if p500:
        print(f"goal: RTF >= {RTF_GOAL:.1f} with the rate loop at 500 Hz: {p500['rtf']:.3f} "
              f"-> {'met' if p500['rtf'] >= RTF_GOAL else 'NOT met'}"
              f" (RTF at 250 Hz: {p250['rtf']:.3f})" if p250 else "")
    if pfifo:
        print(f"      the same with the chain on SCHED_FIFO (realtime_priority 10): "
              f"{pfifo['rtf']:.3f} -> {'met' if pfifo['rtf'] >= RTF_GOAL else 'NOT met'}")
    for case, p in pipes.items():
        q = p.get("quality")
        if p.get("mode") != "realtime" or not q:
            continue
        tick_ms = 1e3 / p["control_hz"]
        ok = q["fresh_share"] >= FRESH_GOAL and q["latency_ms"]["p99"] < tick_ms
        print(f"goal at {case}: >= {FRESH_GOAL:.0%} fresh ticks and p99 latency < one tick "
              f"({tick_ms:g} ms): {q['fresh_share']:.2%}, p99 {q['latency_ms']['p99']:.2f} ms "
              f"-> {'met' if ok else 'NOT met'} (RTF {p['rtf']:.3f})")
    print(line)


def run(args: argparse.Namespace) -> int:
    sc = load_scenario(args.scenario)
    cycles = getattr(args, "ring_cycles", 3000)
    print("[quad bench] in-process loop ...", flush=True)
    inproc = bench_inprocess(args.scenario, args.repeat)
    print(f"[quad bench] bare ring ({cycles} cycles) ...", flush=True)
    ring = run_ring(cycles=cycles, warmup=500)
    print("[quad bench] ring with 2 messages per hop ...", flush=True)
    ring2 = run_ring(cycles=cycles, warmup=500, per_hop=2)
    print("[quad bench] ring with the nodes' LeanExecutor ...", flush=True)
    ring_lean = run_ring(cycles=cycles, warmup=500, executor="lean")
    pipes = {}
    for case, ov in {**RATE_CASES, **FIFO_CASES, **REALTIME_CASES}.items():
        print(f"[quad bench] pipeline at {case} (bag recorder on) ...", flush=True)
        pipes[case] = bench_pipeline(args.scenario, ov)
    print_report(inproc, ring, pipes, sc.name, ring2=ring2, ring_lean=ring_lean)
    return 0
