"""``quad bench --soak``: a long realtime flight through the five-node pipeline, per window.

The flight is ``config/experiments/soak.yaml`` (30 min; ``--minutes N`` flies its first N
minutes): real-time factor 1, a setpoint change every 30 s, gusts all along, the five chain
nodes each in its own process with the ``bag_recorder`` on (:func:`quad_control.ros.pipeline.
run_pipeline`). The run is cut into windows of simulated time, 5 min long (1 min for a run
shorter than :data:`LONG_RUN_S`), and for each window the script prints

- each node's resident set size (``VmRSS`` of ``/proc/<pid>/status``, read by this process
  every :data:`RSS_PERIOD_S` s of wall time, not by the nodes) at the window's end, its
  maximum in the window and its growth since the end of the first window (the first window
  holds the start-up: imports, DDS discovery, first allocations);
- the share of fresh ticks and the sensor-to-actuator latency (median, p99, max) of the
  window: the simulator's ``realtime quality window`` lines (``dynamics_sim.
  quality_window_s``, :mod:`quad_control.nodes.realtime`), the same measure as the whole-run
  figure of ``quad bench --pipeline``;
- the messages lost before the bag (the recorder's ``lost:<topic>`` on ``/quad/status``:
  publication sequence numbers skipped), and at the end the publishers' counts against the
  recorder's (the runner waits for both to agree before it stops the recorder);
- the simulated time over the wall time, the CPU time of the six processes and the load
  average of the machine (1 min) in the window;
- how the vehicle flies (from the bag's ``/sim/odom``, the truth): the largest distance from the
  setpoint over the last :data:`SETTLE_S` s of each setpoint hold ending in the window (a lost
  vehicle shows here).

Then it says whether each goal is met: RSS growth below :data:`RSS_GROWTH_GOAL` for every node,
at least :data:`FRESH_GOAL` fresh ticks in every window (a goal for an idle machine: the load
average beside it tells whether the machine was one), no message lost. Figures, not a test:
nothing here asserts a time; the exit code is 0 when the run ended cleanly (every node exited
0, the bag holds every published message), 1 otherwise.

Control rate: 250 Hz (IMU = rate loop = cascade), the shipped rates. The chain costs about
3.5-3.8 ms of CPU per tick at the 500 Hz rate loop, more than the 2 ms tick on 2 cores, so it
does not keep up there (9-89 % fresh ticks measured); at 250 Hz it has a 4 ms tick for the same
work and keeps up (99 % and more on a quiet machine, ``docs/time.md``).
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path

from quad_control.bag import open_bag
from quad_control.config import CONFIG_DIR
from quad_control.loop.configuration import node_parameters
from quad_control.loop.scenario import Scenario, scenario_from_dict
from quad_control.nodes.realtime import parse_windows
from quad_control.ros.pipeline import PipelineError, bag_topics, graph_of, run_pipeline
from quad_control.yaml_load import load_yaml_file

#: The soak scenario (30 min of simulated time).
SOAK_SCENARIO = CONFIG_DIR / "experiments" / "soak.yaml"
#: Window length [s] of simulated time, for runs of at least LONG_RUN_S and for shorter ones.
WINDOW_LONG_S = 300.0
WINDOW_SHORT_S = 60.0
LONG_RUN_S = 600.0
#: Wall time [s] between two samples of the processes' RSS, CPU time and the load average.
RSS_PERIOD_S = 2.0
#: Goals printed beside the figures: RSS growth of every node below 10 % (last window against
#: the first), >= 99 % fresh ticks in every window (on an idle machine), no message lost.
RSS_GROWTH_GOAL = 0.10
FRESH_GOAL = 0.99
LOST_GOAL = 0
#: [s] The end of each setpoint hold over which the settled position error is taken.
SETTLE_S = 5.0
#: [m] A settled position error beyond this: the vehicle is reported lost in that window.
LOST_M = 2.0
#: Process order of the tables: the chain as the ticks flow, then the recorder.
NODES = ("dynamics_sim", "sensor_emulator", "cascade_controller", "rate_controller", "mixer",
         "bag_recorder")
_CLK_TCK = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100


def window_length(duration_s: float) -> float:
    """Window length [s] of simulated time for a run of ``duration_s`` [s]: 5 min for a run of
    at least 10 min, else 1 min."""
    return WINDOW_LONG_S if duration_s >= LONG_RUN_S - 1e-9 else WINDOW_SHORT_S


def soak_scenario(minutes: float = 30.0, path: str | Path = SOAK_SCENARIO) -> Scenario:
    """The soak scenario file cut to ``minutes`` [min] of simulated time: the setpoints at or
    after the end dropped, the gusts clipped (raises InputError for a duration the format
    refuses)."""
    data = load_yaml_file(path, "scenario")
    duration = float(minutes) * 60.0
    data["duration_s"] = duration
    if isinstance(data.get("setpoints"), list):
        data["setpoints"] = [s for s in data["setpoints"]
                             if not isinstance(s, dict) or float(s.get("t_s", 0.0)) < duration]
    return scenario_from_dict(data, str(path))


def read_rss_kib(pid: int) -> int | None:
    """``VmRSS`` of process ``pid`` [KiB] (``/proc/<pid>/status``); None if it is gone."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except (OSError, ValueError, IndexError):
        return None
    return None


def read_cpu_s(pid: int) -> float | None:
    """User + system CPU time of process ``pid`` [s] (``/proc/<pid>/stat``, every thread);
    None if it is gone."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / _CLK_TCK  # utime, stime (fields 14, 15)
    except (OSError, ValueError, IndexError):
        return None


def lost_total(report) -> int:
    """Messages the recorder counts as lost before the bag (``lost:<topic>`` summed) in one
    ``/quad/status`` report (a :class:`~quad_control.nodes.status.NodeReport`); 0 if none."""
    if report is None:
        return 0
    return sum(int(v) for k, v in report.values.items() if k.startswith("lost:"))


class Sampler:
    """The ``during(graph, board)`` hook of :func:`run_pipeline`: every ``period_s`` [s] of wall
    time one sample of each node process's RSS [KiB] and CPU time [s], the simulator's simulated
    time [s], the recorder's lost count and the 1-minute load average (``samples``: dicts with
    ``wall_s``, ``sim_s``, ``rss_kib``, ``cpu_s``, ``lost``, ``load1``)."""

    def __init__(self, period_s: float = RSS_PERIOD_S) -> None:
        self.period_s = period_s
        self.samples: list[dict] = []
        self._next = -math.inf
        self._t0 = time.monotonic()

    def __call__(self, graph, board) -> None:
        now = time.monotonic()
        if now < self._next:
            return
        self._next = now + self.period_s
        sim = board.latest.get("dynamics_sim")
        rss: dict[str, int] = {}
        cpu: dict[str, float] = {}
        for p in graph.processes:
            r, c = read_rss_kib(p.popen.pid), read_cpu_s(p.popen.pid)
            if r is not None:
                rss[p.name] = r
            if c is not None:
                cpu[p.name] = c
        self.samples.append({"wall_s": now - self._t0,
                             "sim_s": (sim.sim_time_s or 0.0) if sim else 0.0,
                             "rss_kib": rss, "cpu_s": cpu,
                             "lost": lost_total(board.latest.get("bag_recorder")),
                             "load1": os.getloadavg()[0]})


def soak_windows(samples: list[dict], quality: list[dict], duration_s: float,
                 window_s: float, control_hz: float,
                 nodes: tuple[str, ...] = NODES) -> list[dict]:
    """The figures of every window [k w, (k + 1) w) of simulated time [s] up to ``duration_s``:
    ``t0_s``, ``t1_s``, ``quality`` (the simulator's window summary, None if missing),
    ``samples`` (how many), ``rss_kib`` (per node: ``end``, ``max``), ``growth`` (per node:
    RSS at the window's end over that at the end of the first window, minus 1), ``lost``
    (messages lost in the window), ``rtf`` (simulated over wall time between the window's
    first and last sample), ``cpu_share`` (CPU seconds of the processes per wall second) and
    ``load1`` (mean 1-minute load average), ``max_sample_gap_s`` (the longest wall time
    between two samples, from the previous window's last one: this process's own starvation
    shows here), ``ticks_expected`` (the window's length times
    ``control_hz`` [Hz]); ``complete`` when it has its quality line with the expected ticks and
    an RSS sample of every node of ``nodes``."""
    n = max(1, math.ceil(duration_s / window_s - 1e-9))
    out: list[dict] = []
    prev_lost = 0
    prev_last: dict | None = None
    for k in range(n):
        t0, t1 = k * window_s, min((k + 1) * window_s, duration_s)
        last_window = k == n - 1
        ss = [s for s in samples if t0 <= s["sim_s"] < t1 or (last_window and s["sim_s"] >= t1)]
        q = next((w for w in quality if abs(w["t0_s"] - t0) < 1e-6), None)
        rss = {}
        for node in nodes:
            vals = [s["rss_kib"][node] for s in ss if node in s["rss_kib"]]
            if vals:
                rss[node] = {"end": vals[-1], "max": max(vals)}
        lost = ss[-1]["lost"] - prev_lost if ss else 0
        first = prev_last if prev_last is not None else (ss[0] if ss else None)
        last = ss[-1] if ss else None
        rtf = cpu = math.nan
        if first is not None and last is not None and last["wall_s"] > first["wall_s"]:
            wall = last["wall_s"] - first["wall_s"]
            rtf = (last["sim_s"] - first["sim_s"]) / wall
            cpu = sum(last["cpu_s"].get(p, 0.0) - first["cpu_s"].get(p, 0.0)
                      for p in last["cpu_s"] if p in first["cpu_s"]) / wall
        ticks_expected = round((t1 - t0) * control_hz)
        walls = [x["wall_s"] for x in ([prev_last] if prev_last is not None else []) + ss]
        gap = max((b - a for a, b in itertools.pairwise(walls)), default=math.nan)
        out.append({"t0_s": t0, "t1_s": t1, "quality": q, "samples": len(ss), "rss_kib": rss,
                    "max_sample_gap_s": gap,
                    "lost": lost, "rtf": rtf, "cpu_share": cpu,
                    "load1": (sum(s["load1"] for s in ss) / len(ss)) if ss else math.nan,
                    "complete": bool(q is not None and ss and all(n_ in rss for n_ in nodes)
                                     and abs(q["t1_s"] - t1) < 1e-6
                                     and q["ticks"] == ticks_expected),
                    "ticks_expected": ticks_expected})
        if ss:
            prev_lost, prev_last = ss[-1]["lost"], ss[-1]
    base = out[0]["rss_kib"] if out else {}
    for w in out:
        w["growth"] = {node: v["end"] / base[node]["end"] - 1.0
                       for node, v in w["rss_kib"].items()
                       if node in base and base[node]["end"] > 0}
    return out


def flight_figures(bag: Path, sc: Scenario, window_s: float,
                   settle_s: float = SETTLE_S) -> list[dict]:
    """Per window of :func:`soak_windows`: ``settled_error_m``, the largest distance [m] of the
    true position (the bag's ``/sim/odom``) from the setpoint over the last ``settle_s`` [s] of
    every setpoint hold that ends in the window (the run's end closes the last hold), and
    ``holds``, how many holds that is (nan and 0 for a window without one)."""
    import numpy as np

    ends = [sp.t for sp in sc.setpoints[1:]] + [sc.duration]
    n = max(1, math.ceil(sc.duration / window_s - 1e-9))
    worst = [math.nan] * n
    holds = [0] * n
    for end in ends:
        holds[min(n - 1, int((end - 1e-9) // window_s))] += 1
    t_list, p_list = [], []
    with open_bag(bag) as b:
        for _topic, msgtype, _ns, raw in b.messages(["/sim/odom"]):
            m = b.deserialize(raw, msgtype)
            st, pos = m.header.stamp, m.pose.pose.position
            t_list.append(st.sec + st.nanosec * 1e-9)
            p_list.append((pos.x, pos.y, pos.z))
    t, p = np.asarray(t_list), np.asarray(p_list).reshape(-1, 3)
    for end in ends:
        sp = sc.setpoint_at(end - settle_s)
        sel = (t >= end - settle_s - 1e-9) & (t < end - 1e-9)
        if not sel.any():
            continue
        err = float(np.sqrt(((p[sel] - sp.position) ** 2).sum(axis=1)).max())
        w = min(n - 1, int((end - 1e-9) // window_s))
        worst[w] = err if worst[w] != worst[w] else max(worst[w], err)
    return [{"settled_error_m": e, "holds": h} for e, h in zip(worst, holds, strict=True)]


def bag_counts(bag: Path) -> tuple[dict[str, int], int]:
    """Messages per topic in a finalized bag and the losses its recorder stored
    (``lost:<topic>`` of ``metadata.yaml``'s ``custom_data``, summed): what is left to report
    when the run failed before the runner's final counts."""
    with open_bag(bag) as b:
        counts = {t: i.count for t, i in b.topics.items()}
        lost = sum(int(v) for k, v in b.custom_data.items() if k.startswith("lost:"))
    return counts, lost


def soak_goals(windows: list[dict], lost: int, drained: bool) -> dict:
    """The three goals with their figures: ``rss`` (the largest growth of any node in the last
    window, and the node), ``fresh`` (the smallest fresh share of a window), ``lost`` (every
    message lost before the bag); each with ``met``."""
    last = windows[-1]["growth"] if windows else {}
    node = max(last, key=last.get) if last else None
    growth = last[node] if node else math.nan
    shares = [w["quality"]["fresh_share"] for w in windows if w["quality"]]
    fresh = min(shares) if shares else math.nan
    return {"rss": {"growth": growth, "node": node, "met": bool(node) and growth < RSS_GROWTH_GOAL},
            "fresh": {"min_share": fresh, "met": bool(shares) and fresh >= FRESH_GOAL},
            "lost": {"lost": lost, "met": drained and lost <= LOST_GOAL}}


def run_soak(minutes: float = 30.0, scenario_path: str | Path = SOAK_SCENARIO,
             keep: Path | None = None, progress: bool = True,
             period_s: float = RSS_PERIOD_S) -> dict:
    """Fly the soak scenario for ``minutes`` [min] through the pipeline with the recorder and
    return the figures: ``windows`` (:func:`soak_windows`), ``goals`` (:func:`soak_goals`),
    ``lost`` (total), ``published`` / ``recorded`` (per bag topic), ``exit_codes``, ``error``
    (the :class:`PipelineError` text, or None), ``wall_s``, ``load_avg`` (1/5/15 min at the
    end), ``duration_s``, ``window_s``, ``control_hz``. ``keep``: a folder (must not exist) for
    the bag, the node logs and ``soak.json``; else a temporary one, deleted after."""
    sc = soak_scenario(minutes, scenario_path)
    window_s = window_length(sc.duration)
    overrides = {"dynamics_sim": {"quality_window_s": window_s}}
    params = node_parameters(sc, "baseline", overrides)
    control_hz = float(params["dynamics_sim"]["control_rate_hz"])
    topics = bag_topics(graph_of(params))
    tmp = None
    if keep is None:
        tmp = tempfile.TemporaryDirectory(prefix="quad_soak_")
        folder = Path(tmp.name)
    else:
        folder = Path(keep)
        folder.mkdir(parents=True, exist_ok=False)
    sampler = Sampler(period_s)
    t0 = time.monotonic()
    run = error = None
    try:
        try:
            run = run_pipeline(sc, overrides=overrides, progress=progress,
                               log_dir=folder / "logs", bag=folder / "bag",
                               timeout_s=sc.duration * 2.0 + 600.0,
                               during=sampler)
        except PipelineError as exc:
            error = str(exc)
        logs = sorted((folder / "logs").glob("dynamics_sim_*.log"))
        sim_log = logs[-1].read_text(errors="replace") if logs else ""
        windows = soak_windows(sampler.samples, parse_windows(sim_log), sc.duration, window_s,
                               control_hz)
        flight = None
        if (folder / "bag").exists():
            try:
                flight = flight_figures(folder / "bag", sc, window_s)
            except Exception as exc:  # a damaged bag: the other figures still count
                error = (error + "\n" if error else "") + f"flight figures: {exc}"
        for w, f in zip(windows, flight or [{}] * len(windows), strict=True):
            w["flight"] = f or None
        rec = run.status.get("bag_recorder") if run else None
        lost = lost_total(rec) if rec else (sampler.samples[-1]["lost"] if sampler.samples
                                            else 0)
        published = {t: run.published.get(t, 0) for t in topics} if run else {}
        recorded = {t: run.recorded.get(t, 0) for t in topics} if run else {}
        if run is None and (folder / "bag").exists():  # the bag's own counts and losses
            try:
                recorded, bag_lost = bag_counts(folder / "bag")
                lost = max(lost, bag_lost)
            except Exception as exc:
                error = (error or "") + f"\nbag counts: {exc}"
        drained = run is not None and all(recorded[t] == published[t] for t in topics)
        result = {"scenario": sc.name, "duration_s": sc.duration, "window_s": window_s,
                  "control_hz": control_hz, "windows": windows, "lost": lost,
                  "published": published, "recorded": recorded, "drained": drained,
                  "exit_codes": run.exit_codes if run else {}, "error": error,
                  "wall_s": time.monotonic() - t0, "load_avg": list(os.getloadavg()),
                  "cpus": os.cpu_count(), "samples": len(sampler.samples),
                  "goals": soak_goals(windows, lost, drained)}
        if keep is not None:
            (folder / "soak.json").write_text(json.dumps(result, indent=1, default=str))
        return result
    finally:
        if tmp is not None:
            tmp.cleanup()


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown CPU"


def _pct(x: float) -> str:
    return f"{100 * x:.2f} %" if x == x else "-"


def print_soak(r: dict, out=None) -> None:
    """The report of a :func:`run_soak` result: one column per window, then the goals."""
    out = out or sys.stdout
    line = "-" * 78
    ws = r["windows"]
    w_min = r["window_s"] / 60.0

    def row(label: str, cells) -> None:
        print(f"  {label:28s}" + "".join(f"{c:>11s}" for c in cells), file=out)

    print(line, file=out)
    load = " / ".join(f"{x:.2f}" for x in r["load_avg"])
    print(f"soak: {r['duration_s'] / 60:g} min realtime at real-time factor 1, "
          f"{r['control_hz']:.0f} Hz ticks, scenario {r['scenario']}, recorder on; "
          f"{len(ws)} windows of {w_min:g} min", file=out)
    print(f"{_cpu_model()}, {r['cpus']} CPU(s); load average {load} (1/5/15 min, at the end); "
          f"{r['wall_s']:.0f} s wall in all", file=out)
    print(line, file=out)
    row("window [min]", [f"{w['t0_s'] / 60:g}-{w['t1_s'] / 60:g}" for w in ws])
    q = [w["quality"] or {} for w in ws]
    row("ticks", [str(x.get("ticks", "-")) for x in q])
    row("fresh ticks", [_pct(x["fresh_share"]) if x else "-" for x in q])
    for k in ("median", "p99", "max"):
        row(f"sensor->actuator {k} [ms]",
            [f"{x['latency_ms'][k]:.2f}" if x else "-" for x in q])
    row("settled position error [m]",
        [f"{w['flight']['settled_error_m']:.3f}" if w.get("flight") and
         w["flight"]["settled_error_m"] == w["flight"]["settled_error_m"] else "-" for w in ws])
    row("unmatched commands", [str(x.get("unmatched", "-")) for x in q])
    row("lost before the bag", [str(w["lost"]) for w in ws])
    row("sim / wall time", [f"{w['rtf']:.4f}" if w["rtf"] == w["rtf"] else "-" for w in ws])
    row("CPU of the 6 processes", [f"{w['cpu_share']:.2f}" if w["cpu_share"] == w["cpu_share"]
                                   else "-" for w in ws])
    row("load average (1 min, mean)", [f"{w['load1']:.2f}" if w["load1"] == w["load1"] else "-"
                                       for w in ws])
    row("RSS samples", [str(w["samples"]) for w in ws])
    row("longest sample gap [s]", [f"{w['max_sample_gap_s']:.1f}"
                                   if w.get("max_sample_gap_s", math.nan) == w.get(
                                       "max_sample_gap_s", math.nan) else "-" for w in ws])
    row("complete", ["yes" if w["complete"] else "NO" for w in ws])
    print("  RSS at the window's end [MiB]", file=out)
    for node in NODES:
        row(f"  {node}", [f"{w['rss_kib'][node]['end'] / 1024:.1f}" if node in w["rss_kib"]
                          else "-" for w in ws])
    print("  RSS growth since the end of the first window", file=out)
    for node in NODES:
        row(f"  {node}", [f"{100 * w['growth'][node]:+.2f} %" if node in w["growth"] else "-"
                          for w in ws])
    print(line, file=out)
    short = {t: (r["published"][t], r["recorded"].get(t, 0)) for t in r["published"]
             if r["recorded"].get(t, 0) != r["published"][t]}
    print(f"bag: {sum(r['recorded'].values())} messages on {len(r['recorded'])} topics, "
          + ("every published message recorded" if r["drained"] else
             "the publishers' final counts are unknown (the run failed)" if not r["published"]
             else
             "NOT every published message recorded: " + ", ".join(
                 f"{t} published {p}, recorded {n}" for t, (p, n) in short.items())), file=out)
    codes = r["exit_codes"]
    print("exit codes: " + (("all 0" if all(c == 0 for c in codes.values()) else str(codes))
                            if codes else "-"), file=out)
    if r["error"]:
        print(f"the run did not end cleanly:\n{r['error']}", file=out)
    errs = [(w["t0_s"], w["flight"]["settled_error_m"]) for w in ws if w.get("flight")
            and w["flight"]["settled_error_m"] == w["flight"]["settled_error_m"]]
    lost_at = next((t for t, e in errs if e > LOST_M), None)
    print("flight: " + ("no figures (no bag)" if not errs else
                        f"settled position error at most {max(e for _, e in errs):.3f} m"
                        + (f"; the vehicle was LOST in the window from {lost_at / 60:g} min "
                           f"(error > {LOST_M:g} m): the later figures are of a chain that "
                           "no longer controls" if lost_at is not None else
                           " (the chain controls in every window)")), file=out)
    g = r["goals"]
    verdict = {True: "met", False: "NOT met"}
    node = g["rss"]["node"] or "-"
    print(f"goal: RSS growth < {RSS_GROWTH_GOAL:.0%} for every node (last window against the "
          f"first): largest {_pct(g['rss']['growth'])} ({node}) -> {verdict[g['rss']['met']]}",
          file=out)
    loads = [w["load1"] for w in ws if w["load1"] == w["load1"]]
    own = [w["cpu_share"] for w in ws if w["cpu_share"] == w["cpu_share"]]
    mean_load = sum(loads) / len(loads) if loads else math.nan
    mean_own = sum(own) / len(own) if own else math.nan
    print(f"goal: >= {FRESH_GOAL:.0%} fresh ticks in every window, on an idle machine: lowest "
          f"{_pct(g['fresh']['min_share'])} -> {verdict[g['fresh']['met']]} (load average "
          f"{mean_load:.2f} during the run, of which the soak's own processes used "
          f"{mean_own:.2f} CPUs; with more the machine was not idle and this goal cannot be "
          "judged)", file=out)
    print(f"goal: {LOST_GOAL} messages lost: {g['lost']['lost']} lost before the bag"
          + ("" if r["drained"] else ", and the bag lacks published messages")
          + f" -> {verdict[g['lost']['met']]}", file=out)
    print(line, file=out)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """``--soak``, ``--minutes``, ``--soak-keep`` on the ``quad bench`` parser."""
    p.add_argument("--soak", action="store_true",
                   help="a long realtime flight through the pipeline with the recorder: RSS, "
                        "fresh ticks, latency and lost messages per window "
                        "(quad_control.bench.soak)")
    p.add_argument("--minutes", type=float, default=30.0,
                   help="--soak: simulated (= wall) minutes to fly, at most 30 (default 30)")
    p.add_argument("--soak-keep", default=None, metavar="DIR",
                   help="--soak: keep the bag, the node logs and soak.json in DIR (must not "
                        "exist)")


def run(args: argparse.Namespace) -> int:
    """``quad bench --soak``: fly, print the report; 0 when the run ended cleanly."""
    minutes = float(getattr(args, "minutes", 30.0))
    if not 0 < minutes <= 30.0:
        print(f"quad bench --soak: --minutes {minutes:g}, allowed (0, 30]", file=sys.stderr)
        return 2
    keep = getattr(args, "soak_keep", None)
    if keep is not None and Path(keep).exists():
        print(f"quad bench --soak: --soak-keep {keep} exists", file=sys.stderr)
        return 2
    print(f"[quad bench] soak, {minutes:g} min realtime (bag recorder on) ...", flush=True)
    r = run_soak(minutes, keep=Path(keep) if keep else None)
    print_soak(r)
    ok = r["error"] is None and r["drained"] and all(c == 0 for c in r["exit_codes"].values())
    return 0 if ok else 1


if __name__ == "__main__":  # python -m quad_control.bench.soak [--minutes N] [--soak-keep DIR]
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_arguments(ap)
    raise SystemExit(run(ap.parse_args()))

