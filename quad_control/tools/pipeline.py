"""Run a scenario through the ROS pipeline: every node its own process on an isolated domain.

The node parameters come from :func:`quad_control.loop.closed_loop.node_parameters`, the same
mapping the in-process loop is built from (setpoint and disturbance schedules included, as
parameters of the cascade and the simulator). The runner starts the simulator last,
shows progress, stops everything with SIGINT when the simulated time reaches the duration, and
returns what it observed on the topics.
"""

from __future__ import annotations

import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from quad_control.loop.closed_loop import node_parameters
from quad_control.loop.scenario import Scenario
from quad_control.testing.graph import RosGraph

#: Start order: consumers first, the simulator (which starts the clock) last.
START_ORDER = ("mixer", "rate_controller", "cascade_controller", "sensor_emulator",
               "dynamics_sim")

RECORDED = {
    "/sim/odom": ("nav_msgs.msg", "Odometry"),
    "/motors/command": ("sensor_msgs.msg", "JointState"),
    "/mixer/saturation": ("geometry_msgs.msg", "WrenchStamped"),
    "/control/wrench_demand": ("geometry_msgs.msg", "WrenchStamped"),
    "/control/position_setpoint": ("geometry_msgs.msg", "PoseStamped"),
}


class PipelineError(RuntimeError):
    """A node died or the run stalled; the message names the node and its last log lines."""


@dataclass
class PipelineRun:
    topics: dict[str, list]
    exit_codes: dict[str, int]
    wall_time_s: float
    sim_time_s: float
    node_logs: dict[str, str] = field(default_factory=dict)


def _msg_type(module: str, name: str):
    import importlib

    return getattr(importlib.import_module(module), name)


def run_pipeline(scenario: Scenario, variant: str = "baseline", overrides: dict | None = None,
                 record: dict | None = None, timeout_s: float = 600.0, progress: bool = True,
                 log_dir: Path | None = None, extra_nodes=None) -> PipelineRun:
    """Run one variant of a scenario through the five node processes.

    ``record`` maps topic -> (module, type) to collect in this process (default
    :data:`RECORDED`); ``extra_nodes(graph)`` may start more processes (e.g. a recorder)
    before the simulator.
    """
    params = node_parameters(scenario, variant, overrides)
    record = RECORDED if record is None else record
    # the simulator waits until this process's collector has subscribed too (else the first
    # messages reach it only after DDS's late-joiner repair, seconds later)
    params["dynamics_sim"]["extra_subscribers"] = 1 if record else 0
    t0 = time.monotonic()
    with RosGraph(log_dir=log_dir) as g:
        subs = {topic: g.subscribe(topic, _msg_type(*mt)) for topic, mt in record.items()}
        procs = {}
        for name in START_ORDER:
            if name == "dynamics_sim" and extra_nodes is not None:
                extra_nodes(g)
            procs[name] = g.start(name, params=params[name])
        odom = subs.get("/sim/odom")
        deadline = time.monotonic() + timeout_s
        last_print = 0.0
        sim_t = 0.0
        while True:
            for name, p in procs.items():
                if not p.alive():
                    raise PipelineError(f"node {name} exited with code {p.returncode} at "
                                        f"t = {sim_t:.3f} s; last lines:\n{p.log_tail(15)}")
            if odom is not None and odom.messages:
                st = odom.messages[-1].header.stamp
                sim_t = st.sec + st.nanosec * 1e-9
            if sim_t >= scenario.duration - 1e-9:
                break
            if time.monotonic() > deadline:
                raise PipelineError(f"timed out at t = {sim_t:.3f} s; simulator log:\n"
                                    f"{procs['dynamics_sim'].log_tail(15)}")
            if progress and time.monotonic() - last_print > 1.0:
                last_print = time.monotonic()
                print(f"\r[quad experiment]   t = {sim_t:6.2f} / {scenario.duration:.2f} s",
                      end="", file=sys.stderr, flush=True)
            time.sleep(0.02)
        wall = time.monotonic() - t0
        if progress:
            print(f"\r[quad experiment]   t = {sim_t:6.2f} / {scenario.duration:.2f} s "
                  f"({wall:.1f} s wall)", file=sys.stderr, flush=True)
        time.sleep(0.2)  # let the last messages arrive
        codes = {n: procs[n].stop(signal.SIGINT) for n in reversed(START_ORDER)}
        logs = {n: p.log_text() for n, p in procs.items()}
        topics = {t: list(s.messages) for t, s in subs.items()}
    return PipelineRun(topics=topics, exit_codes=codes, wall_time_s=wall, sim_time_s=sim_t,
                       node_logs=logs)
