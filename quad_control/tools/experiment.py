"""``quad experiment SCENARIO [--variant NAME ...] [--inprocess] [--out DIR]``.

Runs each variant of a scenario and writes ``DIR/metrics.json`` plus figures:
``position_yaw.png`` (all variants overlaid, paper 000 Figs. 3-5, 7) and
``thrusts_<variant>.png`` (normalised rotor thrusts, Fig. 6).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from quad_control.analysis.figures import plot_runs
from quad_control.analysis.metrics import trajectory_metrics
from quad_control.loop.closed_loop import Trajectory, run_inprocess
from quad_control.loop.scenario import load_scenario
from quad_control.loop.variants import available_variants
from quad_control.validation import InputError


def add_subcommands(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("experiment", help="run a scenario and write metrics.json and figures")
    p.add_argument("scenario", help="scenario file (config/experiments/*.yaml)")
    p.add_argument("--variant", action="append", default=None,
                   help="variant to run (repeatable); default: the scenario's list. "
                        "Known: " + ", ".join(available_variants()))
    p.add_argument("--inprocess", action="store_true",
                   help="run the core objects in one process (no ROS)")
    p.add_argument("--out", default=None, help="output folder (default out/<scenario name>)")
    p.set_defaults(func=run)


def write_report(out: Path, scenario, runs: list[Trajectory], extra: dict | None = None) -> dict:
    """metrics.json and figures for a list of runs of one scenario."""
    out.mkdir(parents=True, exist_ok=True)
    metrics = {
        "scenario": scenario.name,
        "scenario_file": scenario.source,
        "step_time_s": scenario.step_time,
        "variants": {tr.variant: trajectory_metrics(tr) for tr in runs},
    }
    if extra:
        metrics.update(extra)
    figs = plot_runs(out, [(tr.variant, tr) for tr in runs], scenario.name)
    metrics["figures"] = [f.name for f in figs]
    with (out / "metrics.json").open("w") as fh:
        json.dump(metrics, fh, indent=2)
    return metrics


def print_table(metrics: dict, file=None) -> None:
    """A terminal table of the headline metrics (to ``file``, default stdout)."""
    file = file or sys.stdout
    cols = ["x1_peak_abs_m", "x2_overshoot_pct", "x3_overshoot_pct", "yaw_overshoot_pct",
            "saturation_fraction"]
    head = f"{'variant':<18}" + "".join(f"{c:>20}" for c in cols) + f"{'settle yaw [s]':>16}"
    print(head, file=file)
    for name, m in metrics["variants"].items():
        row = f"{name:<18}"
        for c in cols:
            v = m.get(c)
            row += f"{v:>20.3f}" if isinstance(v, float) else f"{v!s:>20}"
        ty = m["settling_time_s"]["yaw"]
        row += f"{ty:>16.3f}" if ty is not None else f"{'-':>16}"
        print(row, file=file)


def run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    variants = args.variant or list(scenario.variants)
    for v in variants:
        if v not in available_variants():
            raise InputError(f"--variant: {v!r} unknown, allowed: {available_variants()}")
    out = Path(args.out) if args.out else Path("out") / scenario.name
    if not args.inprocess:
        from quad_control.tools import pipeline_experiment  # ROS pipeline runner

        return pipeline_experiment.run(args, scenario, variants, out)
    runs = []
    for v in variants:
        t0 = time.perf_counter()
        print(f"[quad experiment] {scenario.name}: variant {v} (in-process) ...", flush=True)
        runs.append(run_inprocess(scenario, v))
        print(f"[quad experiment]   done in {time.perf_counter() - t0:.2f} s", flush=True)
    metrics = write_report(out, scenario, runs, {"mode": "inprocess"})
    print_table(metrics)
    print(f"[quad experiment] report: {out / 'metrics.json'} and {', '.join(metrics['figures'])}")
    return 0
