"""``quad experiment SCENARIO [--variant NAME ...] [--inprocess] [--out DIR] [--format F]``.

Runs each variant of a scenario and writes ``DIR/metrics.json`` plus figures (``--format``
png, pdf or svg): ``position_yaw``, ``thrusts_<variant>``, ``rotor_thrusts`` and
``attitude_error``, in both modes; the tables (:func:`quad_control.analysis.report.
print_tables`) follow the scenario's own setpoint changes, and the run table gives each
variant's real-time factor, share of ticks with a fresh motor command and command ages
(``runs.<variant>.realtime``: realtime from the ``dynamics_sim`` log, lockstep and in-process
by construction 100 % and 0 ms). ``--inprocess`` records the cascade's attitude setpoint
(:func:`run_inprocess_recorded`), so its tables, figures and ``metrics.json`` keys are those
of the pipeline.

Without ``--inprocess``, per variant: the five nodes as processes on an isolated domain plus a
``bag_recorder`` (MCAP, metadata version 9) writing ``DIR/bags/<variant>/``; node logs in
``DIR/logs/<variant>/``. After all variants ran, the report is written from the bags alone
(:mod:`quad_control.analysis.bag`, :func:`quad_control.analysis.report.write_bag_report`): one
``metrics.json`` comparing the variants, ``position_yaw.png`` (overlaid),
``thrusts_<variant>.png``, ``attitude_error.png``. The bag's per-topic counts are compared with
what the publishing nodes report on ``/quad/status`` (``expected`` = published) and reported in
``metrics.json`` under ``runs.<variant>.messages`` (``expected``, ``recorded``, ``lost``); any
loss fails the command (exit 1) after the report is written. A node that dies or a stalled run
stops the command with exit 1 and an error naming the node (and the topic); the bag so far is
finalized.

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

import numpy as np

from quad_control.analysis.bag import analyse_bag
from quad_control.analysis.report import (
    FORMATS,
    inprocess_run,
    print_tables,
    write_bag_report,
    write_report,
)
from quad_control.analysis.trajectory import Trajectory
from quad_control.bag import open_bag
from quad_control.loop.closed_loop import ClosedLoop
from quad_control.loop.configuration import build_config, check_node_parameters, node_parameters
from quad_control.loop.scenario import Scenario, is_attitude_altitude_file, load_scenario
from quad_control.loop.variants import available_variants
from quad_control.nodes.realtime import parse_line as parse_quality
from quad_control.ros.graph import user_domain_id
from quad_control.ros.pipeline import BAG_TOPICS, PipelineError, check_counts, run_pipeline
from quad_sim.rotation import euler_from_quat, quat_conjugate, quat_multiply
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


def run(args: argparse.Namespace) -> int:
    if is_attitude_altitude_file(args.scenario):  # paper 003: references, not setpoints
        if args.variant:
            raise InputError("--variant: a paper-003 experiment flies the controllers of its "
                             "`controllers` list, it has no variants")
        from quad_control.attitude_altitude.cli import cmd_experiment

        out = args.out or str(Path("out") / Path(args.scenario).stem)
        return cmd_experiment(argparse.Namespace(file=args.scenario, out=out,
                                                 format=getattr(args, "fmt", "png"),
                                                 pipeline=not args.inprocess))
    scenario = load_scenario(args.scenario)
    variants = args.variant or list(scenario.variants)
    for v in variants:  # built in (config/variants.yaml) or defined by the scenario
        if v not in available_variants(scenario):
            raise InputError(f"--variant: {v!r} unknown, allowed: "
                             f"{available_variants(scenario)}")
    out = Path(args.out) if args.out else Path("out") / scenario.name
    for v in variants:  # every node's whole parameter set, by the nodes' own rules
        check_node_parameters(node_parameters(scenario, v),
                              f"scenario {scenario.source or scenario.name}, variant {v}")
    fmt = getattr(args, "fmt", "png")
    if not args.inprocess:
        return run_pipeline_variants(scenario, variants, out, fmt)
    runs, runs_info = [], {}
    no_latency = {"median": 0.0, "p99": 0.0, "max": 0.0}
    for v in variants:
        t0 = time.perf_counter()
        print(f"[quad experiment] {scenario.name}: variant {v} (in-process) ...", flush=True)
        tr, att_t, att = run_inprocess_recorded(scenario, v)
        wall = time.perf_counter() - t0
        runs.append(inprocess_run(tr, att_t, att, scenario.source))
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
    metrics = write_report(out, scenario, runs, extra, fmt=fmt)
    print_tables(metrics)
    print(f"[quad experiment] report: {out / 'metrics.json'} and {', '.join(metrics['figures'])}")
    return 0


def run_inprocess_recorded(scenario: Scenario, variant: str = "baseline",
                           overrides: dict | None = None, plant_airframe=None
                           ) -> tuple[Trajectory, np.ndarray, np.ndarray]:
    """:func:`quad_control.loop.closed_loop.run_inprocess` that also records the attitude
    setpoint R_p of every cascade tick (what the pipeline publishes on
    ``/control/attitude_setpoint``) and returns ``(trajectory, att_t [s], att_error (n, 3)
    [rad])``: ``q_e = q_sp^-1 (x) q`` against the true attitude of the same tick, as ZYX
    angles (:func:`quad_control.analysis.bag.attitude_errors` of a bag). ``plant_airframe``:
    the simulated vehicle when it differs from the one the controllers were made for
    (:attr:`quad_control.loop.configuration.LoopConfig.plant_airframe`)."""
    setpoints: list[tuple[float, np.ndarray]] = []

    class _Recording(ClosedLoop):
        def build_stages(self, sc: Scenario):
            stages = super().build_stages(sc)
            cascade = stages[1]
            on_tick = cascade.on_tick

            def recorded(imu, mocap):
                cmd = on_tick(imu, mocap)
                if cascade.updated:
                    setpoints.append((cmd.stamp, np.array(cmd.attitude_sp, float)))
                return cmd

            cascade.on_tick = recorded
            return stages

    cfg = build_config(scenario, variant, overrides)
    if plant_airframe is not None:
        cfg.plant_airframe = plant_airframe
    tr = _Recording(cfg).run(scenario)
    ts, errs = [], []
    for stamp, q_sp in setpoints:  # the tick of the stamp (the IMU sample's time)
        i = int(np.argmin(np.abs(tr.t - stamp)))
        if abs(tr.t[i] - stamp) > 1e-9:
            continue
        qe = quat_multiply(quat_conjugate(q_sp), tr.quaternion[i])
        if qe[3] < 0:
            qe = -qe
        ts.append(float(stamp))
        errs.append(euler_from_quat(qe))
    return tr, np.array(ts), np.array(errs, float).reshape(-1, 3)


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


def run_pipeline_variants(scenario: Scenario, variants: list[str], out: Path,
                          fmt: str = "png") -> int:
    """Run every variant through the pipeline, then write the report from the bags."""
    if out.exists() and not out.is_dir():
        print(f"quad experiment: error: --out {out} exists and is not a folder", file=sys.stderr)
        return 2
    user_domain_id()  # a bad ROS_DOMAIN_ID: InputError (exit 2) before anything is written
    cfgs = {v: build_config(scenario, v) for v in variants}  # validate before running
    bags: dict[str, Path] = {}
    runs_info: dict[str, dict] = {}
    lost: list[str] = []
    for v in variants:
        bag = out / "bags" / v
        if bag.exists():
            print(f"[quad experiment] replacing the previous bag {bag}", flush=True)
            shutil.rmtree(bag)
        bag.parent.mkdir(parents=True, exist_ok=True)
        params = node_parameters(scenario, v)
        sim = params["dynamics_sim"]
        lockstep = sim.get("mode", "lockstep") == "lockstep"
        mode = "lockstep" if lockstep else f"realtime x{float(sim['real_time_factor']):g}"
        print(f"[quad experiment] {scenario.name}: variant {v} (ROS pipeline, {mode}, five node "
              f"processes + bag_recorder -> {bag}) ...", flush=True)
        t0 = time.perf_counter()
        try:
            r = run_pipeline(scenario, v, log_dir=out / "logs" / v, bag=bag)
        except PipelineError as exc:
            print(f"\nquad experiment: error: variant {v}: {exc}", file=sys.stderr)
            if bag.exists():
                print(f"quad experiment: the bag so far: {bag}", file=sys.stderr)
            return 1
        counts = _bag_counts(bag)
        # expected = what the publishing nodes report (/quad/status), in either mode (in
        # realtime the chain skips samples, but the recorder's subscriptions are reliable)
        expected = {t: r.published.get(t, 0) for t in BAG_TOPICS}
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
                                                   counts.get("/sim/imu"))}
        print(f"[quad experiment]   done in {time.perf_counter() - t0:.1f} s, exit codes "
              f"{r.exit_codes}, {sum(counts.values())} messages recorded, "
              f"{runs_info[v]['messages_lost']} lost", flush=True)
    runs = [analyse_bag(b, cfgs[v].airframe.thrust_max, v, scenario.step_time)
            for v, b in bags.items()]
    extra = {"scenario": scenario.name, "scenario_file": scenario.source, "mode": "pipeline",
             "runs": runs_info}
    metrics = write_bag_report(out, runs, scenario.name, extra, fmt=fmt, scenario=scenario)
    print_tables(metrics)
    print(f"[quad experiment] report: {out / 'metrics.json'} and {', '.join(metrics['figures'])}")
    if lost:
        print("quad experiment: error: messages lost:\n" + "\n".join(lost), file=sys.stderr)
        return 1
    return 0
