"""The one table of the package's topics and the node lists of its graphs (pure data).

Every name, message type and QoS kind of a topic is written here once; the nodes, the
experiment runner, the launch file, the recorder and the analysis read them from this table.
The QoS kinds are names: the ROS layer maps them to ``rclpy`` profiles
(:func:`quad_control.nodes.common.qos_of`), so this module (and the core that reads topic
names) never imports rclpy. ``setup.py`` loads this one file on its own (it needs no import of
the package).

A *graph* is the set of node processes of one experiment: the simulator, the sensor emulator,
the controller nodes of the variant's controller stack and the mixer. :func:`graph_nodes` lists
them in start order (consumers first, the simulator, which starts the clock, last).

QoS kinds: ``control`` (reliable, keep-last 1000, transient-local: every message counts),
``clock`` (reliable, volatile, keep-last 1000), ``schedule`` (reliable, keep-all,
transient-local: setpoints and disturbances), ``status`` (the ``/quad/status`` reports).
"""

from __future__ import annotations

from dataclasses import dataclass

#: The controller nodes of each controller stack, in start order (consumers first).
STACK_NODES: dict[str, tuple[str, ...]] = {
    "cascade_rate": ("rate_controller", "cascade_controller"),
    "attitude_altitude": ("attitude_altitude_controller",),
}
#: Nodes every graph has: the mixer (started first), then the sensors and the simulator (last).
ALLOCATION_NODES = ("mixer",)
PLANT_NODES = ("sensor_emulator", "dynamics_sim")
#: The bag nodes (not part of a graph's chain).
BAG_NODES = ("bag_recorder", "bag_player")
#: The stack a graph runs when none is named.
DEFAULT_STACK = "cascade_rate"


def graph_nodes(stack: str = DEFAULT_STACK) -> tuple[str, ...]:
    """The node processes of a graph flying ``stack``, in start order."""
    return (*ALLOCATION_NODES, *STACK_NODES[stack], *PLANT_NODES)


#: Every node executable of the package (``setup.py``, ``ros2 run quad_control <node>``).
ALL_NODES = tuple(dict.fromkeys(
    [*ALLOCATION_NODES, *(n for ns in STACK_NODES.values() for n in ns), *PLANT_NODES,
     *BAG_NODES]))


#: The topic names (every module names a topic by these).
CLOCK = "/clock"
SIM_ODOM = "/sim/odom"
SIM_IMU = "/sim/imu"
SIM_MOTORS = "/sim/motors"
MOCAP_POSE = "/mocap/pose"
IMU_DATA = "/imu/data"
VEHICLE_RATES_SETPOINT = "/control/vehicle_rates_setpoint"
THRUST_SETPOINT = "/control/thrust_setpoint"
RATE_SETPOINT = "/control/rate_setpoint"
ATTITUDE_SETPOINT = "/control/attitude_setpoint"
POSITION_SETPOINT = "/control/position_setpoint"
ESTIMATE_ODOM = "/estimate/odom"
ATTALT_REFERENCE = "/control/attitude_altitude_reference"
WRENCH_DEMAND = "/control/wrench_demand"
MIXER_SATURATION = "/mixer/saturation"
MOTORS_COMMAND = "/motors/command"
IDENT_EXCITATION = "/ident/excitation"
SETPOINT_POSE = "/setpoint/pose"
SETPOINT_ATTITUDE = "/setpoint/attitude"
SIM_DISTURBANCE = "/sim/disturbance"
STATUS = "/quad/status"
LAND_DETECTED = "/quad/land_detected"
SIM_CONTACT = "/sim/contact"


@dataclass(frozen=True)
class Topic:
    """One topic: ``name``, message ``type`` (``pkg/msg/Type``), ``qos`` kind, the nodes that
    may publish it (``publishers``; empty: anyone, a schedule) and those that always read it
    in a graph (``subscribers``; nodes that read it only with an option, e.g. the AW filter's
    ``/mixer/saturation``, are not listed), whether an experiment's bag records it, and
    ``alternatives``: topics a listed subscriber may read instead (the rate controller's
    ``setpoint_input: split``)."""

    name: str
    type: str
    qos: str
    publishers: tuple[str, ...]
    subscribers: tuple[str, ...] = ()
    recorded: bool = True
    description: str = ""
    alternatives: tuple[str, ...] = ()


_CTRL = ("cascade_controller",)
_RATE_OUT = ("rate_controller", "attitude_altitude_controller")
_TICK_READERS_IMU = ("cascade_controller", "rate_controller", "attitude_altitude_controller")

#: Every topic, in the order of the chain.
TOPICS: tuple[Topic, ...] = (
    Topic(CLOCK, "rosgraph_msgs/msg/Clock", "clock", ("dynamics_sim",),
          description="simulated time, at the truth rate"),
    Topic(SIM_ODOM, "nav_msgs/msg/Odometry", "control", ("dynamics_sim",),
          ("sensor_emulator",), description="true state (REP-105: twist in body axes)"),
    Topic(SIM_IMU, "sensor_msgs/msg/Imu", "control", ("dynamics_sim",), ("sensor_emulator",),
          description="true body rate and specific force, every control tick"),
    Topic(SIM_MOTORS, "sensor_msgs/msg/JointState", "control", ("dynamics_sim",),
          description="actuator outputs after the motor and servo dynamics"),
    Topic(MOCAP_POSE, "geometry_msgs/msg/PoseStamped", "control", ("sensor_emulator",),
          ("cascade_controller", "attitude_altitude_controller"),
          description="motion-capture pose (noise, latency, dropouts held)"),
    Topic(IMU_DATA, "sensor_msgs/msg/Imu", "control", ("sensor_emulator",),
          _TICK_READERS_IMU, description="gyro and accelerometer, one per control tick"),
    Topic(VEHICLE_RATES_SETPOINT, "geometry_msgs/msg/TwistStamped", "control",
          _CTRL, ("rate_controller",), recorded=False,
          description="the rate loop's input: twist.angular = omega^d [rad/s], "
                      "twist.linear.z = T_c^d [N] (PX4's vehicle_rates_setpoint)",
          alternatives=(THRUST_SETPOINT, RATE_SETPOINT)),
    Topic(THRUST_SETPOINT, "geometry_msgs/msg/WrenchStamped", "control", _CTRL,
          description="T_c^d [N] (wrench.force.z), for bags and the analysis"),
    Topic(RATE_SETPOINT, "geometry_msgs/msg/TwistStamped", "control", _CTRL,
          description="omega^d [rad/s] (twist.angular), for bags and the analysis"),
    Topic(ATTITUDE_SETPOINT, "geometry_msgs/msg/PoseStamped", "control", _CTRL,
          description="R_p, the attitude the cascade's attitude loop tracks"),
    Topic(POSITION_SETPOINT, "geometry_msgs/msg/PoseStamped", "control", _CTRL,
          description="the position setpoint in force (position + yaw)"),
    Topic(ESTIMATE_ODOM, "nav_msgs/msg/Odometry", "control", _CTRL,
          description="the estimate the cascade used"),
    Topic(ATTALT_REFERENCE, "geometry_msgs/msg/PoseStamped", "control",
          ("attitude_altitude_controller",),
          description="the attitude (orientation) and altitude (position.z) reference an "
                      "attitude/altitude controller tracks, on change"),
    Topic(WRENCH_DEMAND, "geometry_msgs/msg/WrenchStamped", "control", _RATE_OUT,
          ("mixer",), description="y_c = (T [N], tau [N m]) (force.z, torque)"),
    Topic(MIXER_SATURATION, "geometry_msgs/msg/WrenchStamped", "control", ("mixer",),
          description="q_X, the saturation excess (paper 000 (18)), every tick"),
    Topic(MOTORS_COMMAND, "sensor_msgs/msg/JointState", "control", ("mixer",),
          ("dynamics_sim",), description="rotor thrusts [N] (effort), tilt angles [rad]"),
    Topic(IDENT_EXCITATION, "geometry_msgs/msg/TwistStamped", "control",
          ("rate_controller",), description="the identification multisine added to omega^d "
                                            "(only with excitation.enabled)"),
    Topic(SETPOINT_POSE, "geometry_msgs/msg/PoseStamped", "schedule", (),
          ("cascade_controller",), recorded=False,
          description="position setpoints (schedule: effective from the stamp)"),
    Topic(SETPOINT_ATTITUDE, "geometry_msgs/msg/PoseStamped", "schedule", (),
          ("attitude_altitude_controller",), recorded=False,
          description="attitude/altitude references (schedule)"),
    Topic(SIM_DISTURBANCE, "geometry_msgs/msg/WrenchStamped", "schedule", (),
          ("dynamics_sim",), recorded=False,
          description="disturbance wrench (schedule): force world [N], torque body [N m]"),
    Topic(LAND_DETECTED, "diagnostic_msgs/msg/DiagnosticArray", "control",
          ("cascade_controller", "attitude_altitude_controller"),
          description="with a ground: the land detector's stage (status[0].message), the "
                      "flight phase and armed (values), on change (PX4's "
                      "vehicle_land_detected)"),
    Topic(SIM_CONTACT, "diagnostic_msgs/msg/DiagnosticArray", "control", ("dynamics_sim",),
          description="with a ground: each touchdown, liftoff or crash (status[0].message), "
                      "with speed_m_s, tilt_deg and the crash reason (values)"),
    Topic(STATUS, "diagnostic_msgs/msg/DiagnosticStatus", "status", (),
          recorded=False, description="every node's state and per-topic counts"),
)

BY_NAME: dict[str, Topic] = {t.name: t for t in TOPICS}
#: Topics published only with an option (a bag holds them when a node published them).
OPTIONAL_TOPICS = (IDENT_EXCITATION, LAND_DETECTED, SIM_CONTACT)


def topic(name: str) -> Topic:
    """The table's entry of ``name`` (KeyError for a topic that is not in the table)."""
    return BY_NAME[name]


def graph_topics(nodes: tuple[str, ...]) -> tuple[Topic, ...]:
    """The topics some node of ``nodes`` publishes, in table order."""
    return tuple(t for t in TOPICS if any(n in nodes for n in t.publishers))


def recorded_topics(nodes: tuple[str, ...], optional: bool = False) -> tuple[str, ...]:
    """What an experiment's bag of the graph ``nodes`` holds (``optional``: also the topics
    published only with an option)."""
    return tuple(t.name for t in graph_topics(nodes) if t.recorded
                 and (optional or t.name not in OPTIONAL_TOPICS))


def start_condition(nodes: tuple[str, ...], extra: int = 0) -> tuple:
    """The simulator's lockstep start condition for the graph ``nodes``: per topic of the
    graph ``(topic, publishers >=, subscribers >=)``, where the subscribers are the graph's
    nodes that read it plus ``extra`` on the recorded topics (a recorder, test collectors);
    a topic with ``alternatives`` gives a tuple of alternatives, one of which must be met."""
    out: list = []
    for t in graph_topics(nodes):
        if t.name in OPTIONAL_TOPICS:
            continue
        subs = sum(1 for n in t.subscribers if n in nodes)
        need = (t.name, 1, subs + (extra if t.recorded else 0))
        if t.alternatives and subs:
            alt = tuple((a, 1, 1 + (extra if topic(a).recorded else 0))
                        for a in t.alternatives)
            out.append(((need,), alt))
        else:
            out.append(need)
    return tuple(out)


#: The columns of :func:`markdown_table`.
TABLE_COLUMNS = ("topic", "type", "QoS", "publishers", "subscribers", "recorded",
                 "description")


def _names(names: tuple[str, ...], empty: str) -> str:
    return ", ".join(f"`{n}`" for n in names) if names else empty


def markdown_table() -> str:
    """The topic table of ``docs/topics.md``, generated from :data:`TOPICS` (a Markdown table,
    one row per topic in table order, ending with a newline). Publishers ``any node``: a
    schedule or the status topic; a subscriber's ``alternatives`` follow its name."""
    rows = ["| " + " | ".join(TABLE_COLUMNS) + " |",
            "| " + " | ".join("---" for _ in TABLE_COLUMNS) + " |"]
    for t in TOPICS:
        subs = _names(t.subscribers, "-")
        if t.alternatives:
            subs += f" (or {' + '.join(f'`{a}`' for a in t.alternatives)})"
        cells = (f"`{t.name}`", t.type, t.qos, _names(t.publishers, "any node"), subs,
                 "yes" if t.recorded else "no", t.description)
        rows.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return "\n".join(rows) + "\n"


if __name__ == "__main__":  # python -m quad_control.topics: print the table of docs/topics.md
    print(markdown_table(), end="")


__all__ = sorted({*(n for n in dir() if n.isupper() and not n.startswith("_")), "Topic",
                  "graph_nodes", "graph_topics", "markdown_table", "recorded_topics",
                  "start_condition", "topic"})
