"""Paper 003's ROS graph for one experiment and controller: dynamics_sim, sensor_emulator,
attitude_altitude_controller and mixer as processes on an isolated localhost domain, in
lockstep. :func:`run_attalt_pipeline` returns the messages of the recorded topics; in lockstep
they equal the in-process loop (:func:`quad_control.attitude_altitude.experiment.run_experiment`)
bit for bit.

The simulator runs with ``wait_for_graph: false`` (its start condition names the five-node
chain of paper 000), so the consumers are started first and the runner waits until each has
matched its input topic before it starts the simulator.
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
from quad_control.nodes.status import STATUS_QOS, STATUS_TOPIC, StatusBoard
from quad_control.ros.graph import RosGraph
from quad_sim.validation import InputError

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
              mode="lockstep", wait_for_graph=False, extra_subscribers=0)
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
                        log_dir: Path | None = None, bag: Path | None = None) -> dict[str, list]:
    """Fly ``exp`` with ``controller`` through the four node processes; returns
    ``{"/control/wrench_demand": [...], "/motors/command": [...], "/sim/odom": [...]}`` (every
    message of the run: one demand and one command per control tick). ``bag`` (a folder that
    must not exist): a ``bag_recorder`` records :data:`BAG_TOPICS` there (MCAP); the run ends
    when it has recorded every message published."""
    params = attalt_node_parameters(exp, controller)
    ticks = round(exp.duration * float(params["sensor_emulator"]["imu.rate_hz"])) + 1
    extra = 1 if bag is not None else 0
    with RosGraph(log_dir=log_dir) as g:
        status = g.subscribe(STATUS_TOPIC, DiagnosticStatus, STATUS_QOS)
        demand = g.subscribe("/control/wrench_demand", WrenchStamped)
        motors = g.subscribe("/motors/command", JointState)
        odom = g.subscribe("/sim/odom", Odometry)
        rec = None
        if bag is not None:
            rec = g.start("bag_recorder", params={"output": str(bag), "storage": "mcap",
                                                  "topics": list(BAG_TOPICS)})
        for name in NODES[:-1]:
            g.start(name, params=params[name])
        if rec is not None:
            # the recorder takes a topic's type from the graph: announce /sim/odom (this
            # publisher never publishes) so that it subscribes before the simulator starts
            g.publisher("/sim/odom", Odometry)
        g.wait_for_subscriber("/control/wrench_demand", 2 + extra, timeout=60.0)
        g.wait_for_subscriber("/motors/command", 1 + extra, timeout=60.0)
        g.wait_for_subscriber("/imu/data", 1, timeout=60.0)
        g.wait_for_subscriber("/mocap/pose", 1, timeout=60.0)
        g.wait_for_subscriber("/sim/imu", 1, timeout=60.0)
        g.wait_for_subscriber("/sim/odom", 2 + extra, timeout=60.0)
        if rec is not None:
            g.wait_for_subscriber(REFERENCE_TOPIC, 1, timeout=60.0)
        g.start("dynamics_sim", params=params["dynamics_sim"])
        demand.wait_for(ticks, timeout=timeout_s)
        motors.wait_for(ticks, timeout=timeout_s)
        if rec is not None:  # until the recorder has written everything that was published
            board = StatusBoard()
            seen = 0
            limit = time.monotonic() + 60.0
            while True:
                for m in status.messages[seen:]:
                    board.add(m)
                seen = len(status.messages)
                pub = {t: board.published(t) for t in BAG_TOPICS}
                # (the controller publishes its last reference in the callback of its last
                # demand, so a status that counts every demand counts every reference)
                if (pub["/motors/command"] >= ticks and pub["/control/wrench_demand"] >= ticks
                        and pub["/sim/odom"] > 0
                        and all(board.recorded(t) >= n for t, n in pub.items())
                        and len(odom.messages) >= pub["/sim/odom"]):
                    break
                if time.monotonic() > limit:
                    raise InputError(f"bag_recorder: recorded {[board.recorded(t) for t in pub]}"
                                     f" of {list(pub.values())} messages of {BAG_TOPICS}")
                time.sleep(0.05)
            if rec.stop(signal.SIGINT) != 0:
                raise InputError(f"bag_recorder exited with an error: {rec.log_tail(10)}")
        return {"/control/wrench_demand": list(demand.messages),
                "/motors/command": list(motors.messages), "/sim/odom": list(odom.messages)}
