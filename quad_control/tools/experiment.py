"""``quad experiment SCENARIO [--variant NAME ...] [--inprocess] [--out DIR] [--format F]``.

Runs each variant of a scenario, whatever controller stack it flies (paper 000's cascade and
rate loop, paper 003's attitude/altitude controllers: :mod:`quad_control.loop.stacks`), and
writes ``DIR/metrics.json`` plus figures (``--format`` png, pdf or svg): ``position_yaw`` (runs
that flew position setpoints), ``attitude_altitude`` (runs that tracked an attitude/altitude
reference), ``thrusts_<variant>``, ``rotor_thrusts`` and ``attitude_error``, in both modes; the
tables (:func:`quad_control.analysis.report.print_tables`) follow the scenario's own setpoint
changes (or its reference steps, paper 003's Table 2 style), and the run table gives each
variant's real-time factor, share of ticks with a fresh motor command and command ages
(``runs.<variant>.realtime``: realtime from the ``dynamics_sim`` log, lockstep and in-process
by construction 100 % and 0 ms). ``--inprocess`` records what the stack tracked (attitude
setpoint, reference) in the trajectory, so its tables, figures and ``metrics.json`` keys are
those of the pipeline.

Without ``--inprocess``, per variant: the nodes of the variant's graph as processes on an
isolated domain plus a ``bag_recorder`` (MCAP, metadata version 9) writing
``DIR/bags/<variant>/``; node logs in ``DIR/logs/<variant>/``. After all variants ran, the
report is written from the bags alone (:mod:`quad_control.analysis.bag`,
:func:`quad_control.analysis.report.write_bag_report`): one ``metrics.json`` comparing the
variants, ``position_yaw.png`` (overlaid), ``thrusts_<variant>.png``, ``attitude_error.png``.
The bag's per-topic counts are compared with what the publishing nodes report on
``/quad/status`` (``expected`` = published) and reported in ``metrics.json`` under
``runs.<variant>.messages`` (``expected``, ``recorded``, ``lost``); any loss fails the command
(exit 1) after the report is written. A node that dies or a stalled run stops the command with
exit 1 and an error naming the node (and the topic); the bag so far is finalized.

Before anything runs or is written, the scenario file (strict YAML: a binary file or a key
given twice is refused) and the whole parameter set of every node of every variant are checked
with the nodes' own rules (:func:`quad_control.loop.configuration.check_node_parameters`): a
bad value stops the command with exit code 2 and a message naming the node, the parameter, the
value and the bound, and the output folder is left as it was.

ROS domain: a ``ROS_DOMAIN_ID`` set in the environment is used for the whole run (every
variant); otherwise each variant's graph claims a domain id no other graph on this machine
holds (a lock file per id, :func:`quad_control.ros.graph.claim_domain`), so parallel runs
never share a domain. Every graph is localhost-only.
"""

from __future__ import annotations

import argparse
import re
import shutil
import sys
import time
from pathlib import Path

from quad_control.analysis.bag import analyse_bag
from quad_control.analysis.report import FORMATS, print_tables, write_bag_report, write_report
from quad_control.analysis.run import Run, inprocess_run
from quad_control.bag import open_bag
from quad_control.config import load_airframe
from quad_control.loop.closed_loop import run_inprocess
from quad_control.loop.configuration import check_node_parameters, node_parameters
from quad_control.loop.scenario import Scenario, load_scenario
from quad_control.loop.variants import available_variants, variant_description
from quad_control.nodes.realtime import parse_line as parse_quality
from quad_control.ros.graph import user_domain_id
from quad_control.ros.pipeline import (
    PipelineError,
    bag_topics,
    check_counts,
    graph_of,
    run_pipeline,
)
from quad_control.topics import SIM_IMU
from quad_sim.validation import InputError


def add_subcommands(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("experiment", help="run a scenario and write metrics.json and figures",
                       description="Run every variant of a scenario (ROS pipeline or "
                                   "--inprocess), then write metrics.json, the figures and the "
                                   "tables (per setpoint change: stepped and held axes; "
                                   "attitude error; real-time statistics).")
    p.add_argument("scenario", help="scenario file (config/experiments/*.yaml; keys in "
                                    "config/README.md)")
    p.add_argument("--variant", action="append", default=None, metavar="NAME",
                   help="variant to run (repeatable); default: the scenario's list. "
                        "Known: " + ", ".join(available_variants()))
    p.add_argument("--inprocess", action="store_true",
                   help="run the core objects in one process (no ROS, no bag); same tables, "
                        "figures and metrics.json keys as the pipeline")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="output folder (default out/<scenario name>)")
    p.add_argument("--format", default="png", choices=FORMATS, dest="fmt",
                   help="file format of the figures (default png)")
    p.set_defaults(func=run)


class RunFailedError(RuntimeError):
    """A pipeline run failed (a node died, the chain stalled, messages were lost): exit code
    1, not 2 (the report of what ran is written where it could be)."""


def run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    out = Path(args.out) if args.out else Path("out") / scenario.name
    try:
        metrics, _ = fly(scenario, args.variant or list(scenario.variants), out,
                         pipeline=not args.inprocess, fmt=getattr(args, "fmt", "png"))
    except RunFailedError as exc:
        print(f"quad experiment: error: {exc}", file=sys.stderr)
        return 1
    print(f"[quad experiment] report: {out / 'metrics.json'} and {', '.join(metrics['figures'])}")
    return 0


def check_variants(scenario: Scenario, variants: list[str]) -> None:
    """Every variant known (built in, ``config/variants.yaml``, or defined by the scenario)
    and every node's whole parameter set of every variant valid by the nodes' own rules:
    InputError (exit 2) before anything runs or is written."""
    for v in variants:
        if v not in available_variants(scenario):
            raise InputError(f"--variant: {v!r} unknown, allowed: "
                             f"{available_variants(scenario)}")
    for v in variants:
        check_node_parameters(node_parameters(scenario, v),
                              f"scenario {scenario.source or scenario.name}, variant {v}")


def fly(scenario: Scenario, variants: list[str], out: Path, *, pipeline: bool,
        fmt: str = "png", tables: bool = True) -> tuple[dict, list[Run]]:
    """Fly every variant of ``scenario`` (through the ROS pipeline, or in process) and write
    the report into ``out``: ``metrics.json``, the figures, and (``tables``) the terminal
    tables. Returns the metrics and the runs. InputError before anything runs for a bad
    scenario or variant; :class:`RunFailedError` when a pipeline run failed (the bag so far
    kept) or lost messages (after the report is written)."""
    check_variants(scenario, variants)
    lost: list[str] = []
    if pipeline:
        metrics, runs = _fly_pipeline(scenario, variants, out, fmt, lost)
    else:
        metrics, runs = _fly_inprocess(scenario, variants, out, fmt)
    if tables:
        print_tables(metrics, hover_from=scenario.hover_from)
    if lost:
        raise RunFailedError("messages lost:\n" + "\n".join(lost))
    return metrics, runs


def _fly_inprocess(scenario: Scenario, variants: list[str], out: Path,
                   fmt: str) -> tuple[dict, list[Run]]:
    runs, runs_info = [], {}
    no_latency = {"median": 0.0, "p99": 0.0, "max": 0.0}
    for v in variants:
        t0 = time.perf_counter()
        print(f"[quad experiment] {scenario.name}: variant {v} (in-process) ...", flush=True)
        tr = run_inprocess(scenario, v)
        wall = time.perf_counter() - t0
        runs.append(inprocess_run(tr, scenario.source))
        sim = float(tr.t[-1]) if tr.t.size else 0.0
        runs_info[v] = {"wall_time_s": wall, "sim_time_s": sim, "exit_codes": {}, "bag": None,
                        "messages": {}, "messages_lost": 0,
                        "realtime": {"mode": "inprocess", "real_time_factor": sim / wall,
                                     "ticks": int(tr.t.size), "commands": int(tr.t.size),
                                     "fresh_command_fraction": 1.0,
                                     "command_age_ms": {"median": 0.0, "p99": 0.0, "max": 0.0},
                                     "fresh_tick_fraction": 1.0,
                                     "sensor_to_actuator_ms": dict(no_latency),
                                     "quality": {"ticks": int(tr.t.size),
                                                 "fresh": int(tr.t.size), "fresh_share": 1.0,
                                                 "commands": int(tr.t.size), "unmatched": 0,
                                                 "latency_ms": dict(no_latency)},
                                     "source": "in-process loop: every tick computes its "
                                               "command from that tick's samples (no "
                                               "transport: latency 0)"}}
        print(f"[quad experiment]   done in {wall:.2f} s", flush=True)
    extra = {"mode": "inprocess", "runs": runs_info}
    return write_report(out, scenario, runs, extra, fmt=fmt,
                        descriptions=_descriptions(scenario, variants)), runs


def _descriptions(scenario: Scenario, variants: list[str]) -> dict[str, str]:
    """Each variant's description (the figures' legends)."""
    return {v: variant_description(v, scenario) for v in variants}


_RT_LINE = re.compile(r"realtime: (\d+) motor commands for (\d+) ticks \(\d+ %\), command age "
                      r"\(last (\d+)\) median ([\d.]+) ms, p99 ([\d.]+) ms, max ([\d.]+) ms")
_RT_NONE = re.compile(r"realtime: no motor command in (\d+) ticks")


def realtime_stats(lockstep: bool, real_time_factor: float | None, sim_log: str,
                   ticks: int | None = None) -> dict:
    """The simulator's real-time statistics of one pipeline run: its real-time factor
    (``/quad/status`` ``real_time_factor``), and the share of ticks with a fresh motor command
    and the command ages [ms, simulated time] (realtime: the ``dynamics_sim`` log line of
    ``_report_realtime``; lockstep: every tick waits for its own command, age 0)."""
    out: dict = {"mode": "lockstep" if lockstep else "realtime",
                 "real_time_factor": real_time_factor}
    # the simulator's "realtime quality:" line (both modes): ticks whose command was computed
    # from that tick's sample, sensor-to-actuator latency [ms, wall time]
    q = parse_quality(sim_log or "")
    if q is not None:
        out.update({"fresh_tick_fraction": q["fresh_share"],
                    "sensor_to_actuator_ms": q["latency_ms"], "quality": q})
    if lockstep:
        out.update({"ticks": ticks, "commands": ticks, "fresh_command_fraction": 1.0,
                    "command_age_ms": {"median": 0.0, "p99": 0.0, "max": 0.0},
                    "source": "lockstep: the simulator advances only on the tick's command"})
        return out
    m = _RT_LINE.search(sim_log or "")
    if m:
        n_cmd, n_tick = int(m.group(1)), int(m.group(2))
        out.update({"ticks": n_tick, "commands": n_cmd,
                    "fresh_command_fraction": n_cmd / n_tick if n_tick else None,
                    "command_age_ms": {"median": float(m.group(4)), "p99": float(m.group(5)),
                                       "max": float(m.group(6)), "samples": int(m.group(3))},
                    "source": "dynamics_sim log"})
    elif (m := _RT_NONE.search(sim_log or "")):
        out.update({"ticks": int(m.group(1)), "commands": 0, "fresh_command_fraction": 0.0,
                    "command_age_ms": {}, "source": "dynamics_sim log"})
    else:
        out.update({"command_age_ms": {}, "source": "no realtime report in the dynamics_sim log"})
    return out


def _bag_counts(bag: Path) -> dict[str, int]:
    with open_bag(bag) as b:
        return {t: i.count for t, i in b.topics.items()}


def _fly_pipeline(scenario: Scenario, variants: list[str], out: Path, fmt: str,
                  lost: list[str]) -> tuple[dict, list[Run]]:
    """Run every variant through the pipeline, then write the report from the bags; a run
    whose bag does not hold every published message is named in ``lost``."""
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} exists and is not a folder")
    user_domain_id()  # a bad ROS_DOMAIN_ID: InputError (exit 2) before anything is written
    params = {v: node_parameters(scenario, v) for v in variants}  # validate before running
    bags: dict[str, Path] = {}
    runs_info: dict[str, dict] = {}
    for v in variants:
        bag = out / "bags" / v
        if bag.exists():
            print(f"[quad experiment] replacing the previous bag {bag}", flush=True)
            shutil.rmtree(bag)
        bag.parent.mkdir(parents=True, exist_ok=True)
        sim = params[v]["dynamics_sim"]
        nodes = graph_of(params[v])
        lockstep = sim.get("mode", "lockstep") == "lockstep"
        mode = "lockstep" if lockstep else f"realtime x{float(sim['real_time_factor']):g}"
        print(f"[quad experiment] {scenario.name}: variant {v} (ROS pipeline, {mode}, "
              f"{len(nodes)} node processes + bag_recorder -> {bag}) ...", flush=True)
        t0 = time.perf_counter()
        try:
            r = run_pipeline(scenario, v, log_dir=out / "logs" / v, bag=bag)
        except PipelineError as exc:
            raise RunFailedError(f"variant {v}: {exc}" + (f"\nthe bag so far: {bag}"
                                                          if bag.exists() else "")) from None
        counts = _bag_counts(bag)
        # expected = what the publishing nodes report (/quad/status), in either mode (in
        # realtime the chain skips samples, but the recorder's subscriptions are reliable)
        expected = {t: r.published.get(t, 0) for t in bag_topics(nodes)}
        try:
            table = check_counts(counts, expected)
        except PipelineError as exc:
            lost.append(f"variant {v}: {exc}")
            table = {t: {"expected": n, "recorded": counts.get(t, 0),
                         "lost": n - counts.get(t, 0)} for t, n in expected.items()}
        bags[v] = bag
        runs_info[v] = {"wall_time_s": r.wall_time_s, "sim_time_s": r.sim_time_s,
                        "exit_codes": r.exit_codes, "bag": str(bag), "messages": table,
                        "messages_lost": sum(x["lost"] for x in table.values()),
                        "realtime": realtime_stats(lockstep, r.real_time_factor,
                                                   r.node_logs.get("dynamics_sim", ""),
                                                   counts.get(SIM_IMU))}
        print(f"[quad experiment]   done in {time.perf_counter() - t0:.1f} s, exit codes "
              f"{r.exit_codes}, {sum(counts.values())} messages recorded, "
              f"{runs_info[v]['messages_lost']} lost", flush=True)
    tmax = load_airframe(scenario.airframe).thrust_max
    runs = [analyse_bag(b, tmax, v, scenario.step_time) for v, b in bags.items()]
    extra = {"scenario": scenario.name, "scenario_file": scenario.source, "mode": "pipeline",
             "runs": runs_info}
    metrics = write_bag_report(out, runs, scenario.name, extra, fmt=fmt, scenario=scenario,
                               hover_from=scenario.hover_from,
                               descriptions=_descriptions(scenario, variants))
    return metrics, runs
