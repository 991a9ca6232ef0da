"""``quad experiment SCENARIO`` without ``--inprocess``: the ROS pipeline, variant by variant."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from quad_control.analysis.topics import trajectory_from_topics
from quad_control.loop.closed_loop import build_config
from quad_control.loop.scenario import Scenario
from quad_control.tools.pipeline import run_pipeline


def run(args: argparse.Namespace, scenario: Scenario, variants: list[str], out: Path) -> int:
    from quad_control.tools.experiment import print_table, write_report

    runs = []
    extra: dict = {"mode": "pipeline", "runs": {}}
    for v in variants:
        cfg = build_config(scenario, v)
        print(f"[quad experiment] {scenario.name}: variant {v} (ROS pipeline, lockstep, five "
              "node processes) ...", flush=True)
        t0 = time.perf_counter()
        r = run_pipeline(scenario, v, log_dir=out / "logs" / v)
        tr = trajectory_from_topics(r.topics, cfg.airframe.thrust_max, v, scenario.step_time)
        runs.append(tr)
        extra["runs"][v] = {"wall_time_s": r.wall_time_s, "sim_time_s": r.sim_time_s,
                            "exit_codes": r.exit_codes,
                            "messages": {t: len(m) for t, m in r.topics.items()}}
        print(f"[quad experiment]   done in {time.perf_counter() - t0:.1f} s, exit codes "
              f"{r.exit_codes}", flush=True)
    metrics = write_report(out, scenario, runs, extra)
    print_table(metrics)
    print(f"[quad experiment] report: {out / 'metrics.json'} and {', '.join(metrics['figures'])}")
    return 0
