"""Run a scenario through the ROS pipeline: every node its own process on an isolated domain.

The node parameters come from :func:`quad_control.loop.closed_loop.node_parameters`, the same
mapping the in-process loop is built from (setpoint and disturbance schedules included, as
parameters of the cascade and the simulator). The runner starts the ``bag_recorder`` first
(with ``bag=``), then the consumers, the simulator last; it shows progress, and when the
simulated time reaches the duration it stops the five nodes with SIGINT, lets the recorder
drain, and stops the recorder with SIGINT (which finalizes the bag). If a node dies, the
recorder is still stopped with SIGINT (the bag so far is finalized) and
:class:`PipelineError` names the node and its last log lines.

:func:`expected_counts` gives the number of messages a lockstep run publishes per topic (from
the tick count); :func:`check_counts` compares them with the bag's.
"""

from __future__ import annotations

import importlib
import re
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from quad_control.config import default_params
from quad_control.loop.configuration import NODE_PARAM_FILES, node_parameters
from quad_control.loop.scenario import Scenario
from quad_control.nodes import CHAIN_NODES
from quad_control.ros.graph import RosGraph

#: Start order: consumers first, the simulator (which starts the clock) last.
START_ORDER = CHAIN_NODES

#: Topics the bag of an experiment holds (every topic of the pipeline, standard types).
BAG_TOPICS = ("/clock", "/sim/odom", "/sim/imu", "/sim/motors", "/mocap/pose", "/imu/data",
              "/control/thrust_setpoint", "/control/rate_setpoint", "/control/attitude_setpoint",
              "/control/position_setpoint", "/estimate/odom", "/control/wrench_demand",
              "/mixer/saturation", "/motors/command")

#: The cascade's outputs, published on cascade ticks only (held by the rate loop in between).
SETPOINT_TOPICS = ("/control/thrust_setpoint", "/control/rate_setpoint",
                   "/control/attitude_setpoint", "/control/position_setpoint", "/estimate/odom")

#: In-process subscriptions by default: none (the report comes from the bag; progress from the
#: simulator's log, see :func:`sim_progress`).
RECORDED: dict[str, tuple[str, str]] = {}

#: Wall time [s] the recorder gets after the last tick before its SIGINT.
DRAIN_S = 1.0


class PipelineError(RuntimeError):
    """A node died or the run stalled; the message names the node and its last log lines."""


@dataclass
class PipelineRun:
    """What a pipeline run produced: in-process topics, exit codes, times [s], logs, bag."""

    topics: dict[str, list]
    exit_codes: dict[str, int]
    wall_time_s: float
    sim_time_s: float
    node_logs: dict[str, str] = field(default_factory=dict)
    bag: Path | None = None


def expected_counts(duration_s: float, params: dict[str, dict] | None = None,
                    topics: tuple[str, ...] = BAG_TOPICS) -> dict[str, int]:
    """Messages per topic of a lockstep run of ``duration_s`` [s] with the node parameters
    ``params`` (:func:`quad_control.loop.closed_loop.node_parameters`; default: the shipped
    ``config/*.yaml``).

    The simulator publishes truth (``/clock``, ``/sim/odom``) at t = 0 and after every truth
    step up to the duration: ``duration * truth_hz + 1``; every control tick gives one message
    on each tick topic (``/sim/imu`` included) (the command of the last one is not applied):
    ``duration * tick_hz + 1``, and the cascade's setpoints come on every cascade tick:
    ``duration * cascade_hz + 1``; ``/mocap/pose`` also holds the messages of the ticks up to
    the mo-cap latency after the last truth sample (they leave that early, see
    :class:`quad_control.loop.stages.SensorStage`); ``/sim/motors`` is published once per
    applied command: ``duration * tick_hz``.
    """
    if params is None:
        params = {n: default_params(n) for n in NODE_PARAM_FILES}
    sim, se = params["dynamics_sim"], params["sensor_emulator"]
    tick_hz = float(sim["control_rate_hz"])
    n_tick = round(duration_s * tick_hz)
    n_truth = round(duration_s * float(sim["truth_rate_hz"]))
    n_cascade = round(duration_s * float(params["cascade_controller"]["rate_hz"]))
    physics = float(se["physics_rate_hz"])
    n_ahead = round(float(se["mocap.latency"]) * physics) // round(physics / tick_hz)
    out = {}
    for t in topics:
        if t in ("/clock", "/sim/odom"):
            out[t] = n_truth + 1
        elif t == "/sim/imu":
            out[t] = n_tick + 1
        elif t == "/sim/motors":
            out[t] = n_tick
        elif t in SETPOINT_TOPICS:
            out[t] = n_cascade + 1
        elif t == "/mocap/pose":
            out[t] = n_tick + 1 + n_ahead
        else:
            out[t] = n_tick + 1
    return out


def check_counts(recorded: dict[str, int], expected: dict[str, int]) -> dict[str, dict]:
    """Per topic ``{expected, recorded, lost}``; raises :class:`PipelineError` on any loss."""
    table = {t: {"expected": n, "recorded": recorded.get(t, 0), "lost": n - recorded.get(t, 0)}
             for t, n in expected.items()}
    bad = {t: v for t, v in table.items() if v["lost"] != 0}
    if bad:
        lines = "\n".join(f"  {t}: published {v['expected']}, recorded {v['recorded']}"
                          for t, v in bad.items())
        raise PipelineError(f"the bag does not hold every published message:\n{lines}")
    return table


def _msg_type(module: str, name: str):
    return getattr(importlib.import_module(module), name)


def _fail(procs: dict, name: str, what: str) -> PipelineError:
    p = procs[name]
    return PipelineError(f"node {name} {what}; last lines of its log:\n{p.log_tail(15)}")


def run_pipeline(scenario: Scenario, variant: str = "baseline", overrides: dict | None = None,
                 record: dict | None = None, timeout_s: float = 600.0, progress: bool = True,
                 log_dir: Path | None = None, extra_nodes=None, bag: Path | None = None,
                 storage: str = "mcap") -> PipelineRun:
    """Run one variant of a scenario through the five node processes.

    ``record`` maps topic -> (module, type) to collect in this process (default
    :data:`RECORDED`); ``bag`` (a folder that must not exist) starts a ``bag_recorder`` of
    :data:`BAG_TOPICS` before the other nodes; ``extra_nodes(graph)`` may start more processes
    before the simulator. Raises :class:`PipelineError` if a node dies or the run stalls; the
    recorder is stopped with SIGINT first, so the bag so far is finalized.
    """
    params = node_parameters(scenario, variant, overrides)
    record = RECORDED if record is None else record
    # the recorder subscribes to every chain topic: the simulator waits for it (else the first
    # messages reach it only after DDS's late-joiner repair, seconds later)
    params["dynamics_sim"]["extra_subscribers"] = 1 if bag is not None else 0
    t0 = time.monotonic()
    with RosGraph(log_dir=log_dir) as g:
        subs = {topic: g.subscribe(topic, _msg_type(*mt)) for topic, mt in record.items()}
        procs: dict = {}
        recorder = None
        try:
            if bag is not None:
                recorder = g.start("bag_recorder", params={
                    "output": str(bag), "storage": storage, "topics": list(BAG_TOPICS)})
                procs["bag_recorder"] = recorder
            for name in START_ORDER:
                if name == "dynamics_sim" and extra_nodes is not None:
                    extra_nodes(g)
                procs[name] = g.start(name, params=params[name])
            sim_t = _wait_done(scenario, procs, timeout_s, progress)
            wall = time.monotonic() - t0
            if progress:
                print(f"\r[quad experiment]   t = {sim_t:6.2f} / {scenario.duration:.2f} s "
                      f"({wall:.1f} s wall)", file=sys.stderr, flush=True)
            time.sleep(0.2)  # let the last messages arrive
            codes = {n: procs[n].stop(signal.SIGINT) for n in reversed(START_ORDER)}
            if recorder is not None:
                time.sleep(DRAIN_S)
                codes["bag_recorder"] = recorder.stop(signal.SIGINT)
                if codes["bag_recorder"] != 0:
                    raise _fail(procs, "bag_recorder",
                                f"exited with code {codes['bag_recorder']} on SIGINT")
        finally:
            if recorder is not None and recorder.alive():
                recorder.stop(signal.SIGINT)  # finalize the bag so far
        logs = {n: p.log_text() for n, p in procs.items()}
        topics = {t: list(s.messages) for t, s in subs.items()}
    return PipelineRun(topics=topics, exit_codes=codes, wall_time_s=wall, sim_time_s=sim_t,
                       node_logs=logs, bag=bag)


def sim_progress(log_text: str) -> tuple[float, float | None]:
    """(simulated time [s], real-time factor or None) from the simulator's log: its last
    ``progress: t = ... s`` line, or its ``duration reached at t = ... s`` line with the
    real-time factor since t = 0 (wall time from the first truth to the last tick)."""
    done = re.search(r"duration reached at t = ([0-9.]+) s; holding \(([0-9.]+) s wall",
                     log_text)
    if done:
        t, wall = float(done.group(1)), float(done.group(2))
        return t, (t / wall if wall > 0 else float("inf"))
    steps = re.findall(r"progress: t = ([0-9.]+) s", log_text)
    return (float(steps[-1]) if steps else 0.0), None


def _wait_done(scenario: Scenario, procs: dict, timeout_s: float, progress: bool) -> float:
    """Poll until the simulator logs that the duration is reached; returns the simulated time
    [s]. Progress comes from the simulator's log, not from a topic: a reader of a per-tick
    topic in this process would cost the chain a delivery per tick."""
    deadline = time.monotonic() + timeout_s
    last_print = 0.0
    sim_t = 0.0
    while True:
        for name, p in procs.items():
            if not p.alive():
                raise _fail(procs, name, f"exited with code {p.returncode} at t = {sim_t:.3f} s")
        sim_t, rtf = sim_progress(procs["dynamics_sim"].log_text())
        if rtf is not None or sim_t >= scenario.duration - 1e-9:
            return sim_t
        if time.monotonic() > deadline:
            raise _fail(procs, "dynamics_sim", f"stalled: timed out at t = {sim_t:.3f} s")
        if progress and time.monotonic() - last_print > 1.0:
            last_print = time.monotonic()
            print(f"\r[quad experiment]   t = {sim_t:6.2f} / {scenario.duration:.2f} s",
                  end="", file=sys.stderr, flush=True)
        time.sleep(0.05)
