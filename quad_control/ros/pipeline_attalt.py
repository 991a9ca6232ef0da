"""Paper 003's ROS graph for one experiment and controller: dynamics_sim, sensor_emulator,
attitude_altitude_controller and mixer as processes on an isolated localhost domain, in
lockstep. :func:`run_attalt_pipeline` returns the messages of the recorded topics; in lockstep
they equal the in-process loop (:func:`quad_control.attitude_altitude.experiment.run_experiment`)
bit for bit.

The consumers are started first and the runner waits until each has matched its input topic
before it starts the simulator, which itself starts only when it sees the four-node graph and
the recorder (``start_graph: attitude_altitude``, ``extra_subscribers``): a recorder the
simulator had not matched yet would only get the last 1000 messages of a topic's
transient-local history.
"""

from __future__ import annotations

import math
import signal
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from quad_control.attitude_altitude.experiment import Experiment, schedules, sensor_settings
from quad_control.config import default_params
from quad_control.loop.stages_attalt import REFERENCE_TOPIC
from quad_control.nodes.status import STATUS_QOS, STATUS_TOPIC
from quad_control.ros.graph import RosGraph
from quad_control.ros.pipeline import (
    DRAIN_TIMEOUT_S,
    STALL_S,
    STARTUP_S,
    Progress,
    RunWatch,
    node_failure,
)

#: what ``bag=`` records (the report reads the true attitude and altitude from /sim/odom and
#: the reference the controller tracked from REFERENCE_TOPIC)
BAG_TOPICS = ("/sim/odom", "/control/wrench_demand", "/motors/command", REFERENCE_TOPIC)

NODES = ("mixer", "attitude_altitude_controller", "sensor_emulator", "dynamics_sim")


def attalt_node_parameters(exp: Experiment, controller: str) -> dict[str, dict]:
    """The flat parameters of the four nodes for ``exp`` flown by ``controller``."""
    refs_flat: list[float] = []
    for t, e, z in exp.references:
        refs_flat += [float(t), *(math.degrees(float(a)) for a in e), float(z)]
    _, wrench = schedules(exp)
    dist_flat: list[float] = []
    for t, (f, tq) in zip(wrench.times, wrench.entries, strict=True):
        dist_flat += [float(t), *(float(x) for x in f), *(float(x) for x in tq)]
    se = sensor_settings(exp)
    se["physics_rate_hz"] = 1000.0
    se["sync"] = "lockstep"
    ds = default_params("dynamics_sim")
    ds.update(airframe=exp.airframe, physics_rate_hz=1000.0,
              control_rate_hz=float(se["imu.rate_hz"]), duration_s=exp.duration,
              initial_position=[0.0, 0.0, float(exp.initial_altitude)],
              initial_yaw_deg=math.degrees(exp.initial_yaw), disturbances=dist_flat,
              mode="lockstep", wait_for_graph=True, start_graph="attitude_altitude",
              extra_subscribers=0)
    cp = default_params("cascade_controller")
    aa = default_params("attitude_altitude_controller")
    aa.update(airframe=exp.airframe, controller=controller, gains=exp.gains,
              rate_hz=float(se["imu.rate_hz"]), references=refs_flat, sync="lockstep")
    for k in aa:
        if k.startswith("estimator."):
            aa[k] = cp[k]
    mx = default_params("mixer")
    mx.update(airframe=exp.airframe, sync="lockstep")
    return {"dynamics_sim": ds, "sensor_emulator": se, "attitude_altitude_controller": aa,
            "mixer": mx}


def run_attalt_pipeline(exp: Experiment, controller: str, timeout_s: float = 300.0,
                        log_dir: Path | None = None, bag: Path | None = None,
                        nodes: tuple[str, ...] = NODES, stall_s: float = STALL_S,
                        startup_s: float = STARTUP_S,
                        drain_timeout_s: float = DRAIN_TIMEOUT_S,
                        collect: bool = True) -> dict[str, list]:
    """Fly ``exp`` with ``controller`` through the four node processes (see
    :func:`run_attalt_graph`)."""
    return run_attalt_graph(attalt_node_parameters(exp, controller), timeout_s, log_dir, bag,
                            nodes, stall_s, startup_s, drain_timeout_s, collect)


def run_attalt_graph(params: dict[str, dict], timeout_s: float = 300.0,
                     log_dir: Path | None = None, bag: Path | None = None,
                     nodes: tuple[str, ...] = NODES, stall_s: float = STALL_S,
                     startup_s: float = STARTUP_S,
                     drain_timeout_s: float = DRAIN_TIMEOUT_S,
                     collect: bool = True) -> dict[str, list]:
    """Fly the four node processes with ``params`` (:func:`attalt_node_parameters`, or
    :func:`quad_control.attitude_altitude.compare.position_node_parameters` for a scenario
    under the position loop); returns
    ``{"/control/wrench_demand": [...], "/motors/command": [...], "/sim/odom": [...]}`` (every
    message of the run: one demand and one command per control tick); ``collect=False``:
    ``{}`` (nothing collected in this process: for long runs recorded to a bag, where this
    process's Python readers could fall more than their 1000-message history behind the
    chain). ``bag`` (a folder that must not exist): a ``bag_recorder`` records
    :data:`BAG_TOPICS` there (MCAP).

    The run is followed on ``/quad/status`` as :func:`quad_control.ros.pipeline.run_pipeline`
    follows paper 000's chain (the same watcher): until the simulator is done, then until the
    recorder holds every published message and this process every collected one; then the
    nodes get SIGINT, the recorder last. ``nodes``: the nodes to start (a test leaves one out).

    Raises:
        PipelineError: A node died, sent no status, or the chain stalled (the simulated time
            stood still for ``stall_s`` s: the node where it stopped and what each waits
            for), the recorder did not get every message, or ``timeout_s`` passed.
    """
    params = {k: dict(v) for k, v in params.items()}
    # the simulator waits for this runner's collectors (/sim/odom, the demand, the commands;
    # with ``collect``) and the recorder: a reader it had not matched would get only the
    # transient-local history
    params["dynamics_sim"]["extra_subscribers"] = int(collect) + (1 if bag is not None else 0)
    t0 = time.monotonic()
    with RosGraph(log_dir=log_dir) as g:
        status = g.subscribe(STATUS_TOPIC, DiagnosticStatus, STATUS_QOS)
        types = {"/control/wrench_demand": WrenchStamped, "/motors/command": JointState,
                 "/sim/odom": Odometry}
        subs = {t: g.subscribe(t, ty) for t, ty in types.items()} if collect else {}
        procs: dict = {}
        watch = RunWatch(status, procs, chain=tuple(nodes), deadline=t0 + timeout_s,
                       stall_s=stall_s, startup_s=startup_s)
        recorder = None
        try:
            if bag is not None:
                recorder = watch.start(g, "bag_recorder", {
                    "output": str(bag), "storage": "mcap", "topics": list(BAG_TOPICS)})
                # the recorder takes a topic's type from the graph: announce /sim/odom (this
                # publisher never publishes) so that it subscribes before the simulator starts
                g.publisher("/sim/odom", Odometry)
            for name in nodes:
                if name == "dynamics_sim" and recorder is not None and \
                        "attitude_altitude_controller" in nodes:
                    # the reference is published twice or so: not in the simulator's start
                    # condition, so wait here for the recorder to subscribe to it
                    g.wait_for_subscriber(REFERENCE_TOPIC, 1, timeout=startup_s)
                watch.start(g, name, params[name])
            watch.wait_done(Progress(float(params["dynamics_sim"]["duration_s"]), False))
            watch.wait_drained(BAG_TOPICS if recorder is not None else (), subs,
                               drain_timeout_s)
            for n in reversed(nodes):
                procs[n].stop(signal.SIGINT)
            if recorder is not None:
                code = recorder.stop(signal.SIGINT)
                if code != 0:
                    raise node_failure(procs, "bag_recorder",
                                       f"exited with code {code} on SIGINT")
        finally:
            if recorder is not None and recorder.alive():
                recorder.stop(signal.SIGINT)  # finalize the bag so far
        return {t: list(sub.messages) for t, sub in subs.items()}
