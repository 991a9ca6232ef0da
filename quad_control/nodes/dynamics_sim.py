"""``dynamics_sim`` node: the plant. Publishes /sim/imu (noiseless specific force and body rate)
at every control tick, /sim/odom (ground truth) and /clock at ``truth_rate_hz``, and
/sim/motors (the thrusts applied over each tick); takes /motors/command
(rotor thrusts [N]) and /sim/disturbance (wrench schedule: force world [N], torque body [N m],
each effective from its stamp on).

Lockstep: after each control tick's truth it waits for that tick's motor command (the n-th
command for the n-th tick), so a run is deterministic and as fast as the chain allows.
Realtime: a wall-clock timer advances one tick per period with the latest command.

Core: :class:`quad_control.loop.stages.PlantStage` (the stepping schedule the in-process loop
runs too) around :class:`quad_sim.dynamics.QuadrotorDynamics`.
"""

from __future__ import annotations

import math
import time
from collections import deque

import numpy as np
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState

from quad_control.config import load_airframe
from quad_control.loop.stages import PlantStage, TruthSample, WrenchSchedule
from quad_control.nodes import convert
from quad_control.nodes.common import (
    CLOCK_QOS,
    CONTROL_QOS,
    LATEST_QOS,
    SCHEDULE_QOS,
    QuadNode,
    main_for,
)
from quad_sim.dynamics import State
from quad_sim.validation import InputError, check_divides, check_range, check_vector

#: realtime: command ages kept for the end-of-run report (the last ones; 400 s at 250 Hz)
AGES_KEPT = 100_000
#: Wall time [s] between two ``progress: t = ... s`` log lines (for a human; the experiment
#: runner follows ``sim_time_s`` and ``state`` on ``/quad/status`` instead).
PROGRESS_PERIOD_S = 1.0


class DynamicsSimNode(QuadNode):
    NODE_NAME = "dynamics_sim"  # parameters: quad_control.schema.DYNAMICS_SIM

    #: lockstep start condition: (topic, publishers >=, subscribers >=), the whole chain
    GRAPH = (("/sim/odom", 1, 1), ("/sim/imu", 1, 1), ("/mocap/pose", 1, 1),
             ("/imu/data", 1, 2), ("/control/thrust_setpoint", 1, 1),
             ("/control/rate_setpoint", 1, 1), ("/control/wrench_demand", 1, 1),
             ("/motors/command", 1, 1), ("/mixer/saturation", 1, 0))

    def __init__(self) -> None:
        super().__init__()
        p = self.params
        self.validate(p)
        self.airframe = load_airframe(p["airframe"])
        self.dt = 1.0 / float(p["physics_rate_hz"])
        self.n_tick = round(float(p["physics_rate_hz"]) / float(p["control_rate_hz"]))
        self.n_truth = round(float(p["physics_rate_hz"]) / float(p["truth_rate_hz"]))
        pos = check_vector("initial_position", p["initial_position"], 3, -1000, 1000)
        self.wrench = WrenchSchedule.from_flat(p["disturbances"])
        self.plant = PlantStage(self.airframe, self.dt, self.n_tick, self.n_truth,
                                State.hover(pos, math.radians(float(p["initial_yaw_deg"]))),
                                self.wrench)
        self.dyn = self.plant.dyn
        self.lockstep = p["mode"] == "lockstep"
        self.duration = float(p["duration_s"])
        self.commands: deque = deque()
        self._ages: deque = deque(maxlen=AGES_KEPT)  # realtime: command ages [s]
        self._n_commands = 0
        self.started = False
        self.finished = False
        self._graph_seen = None
        self.pub_clock = self.create_publisher(Clock, "/clock", CLOCK_QOS)
        self.pub_odom = self.create_publisher(Odometry, "/sim/odom", CONTROL_QOS)
        self.pub_imu = self.create_publisher(Imu, "/sim/imu", CONTROL_QOS)
        self.pub_motors = self.create_publisher(JointState, "/sim/motors", CONTROL_QOS)
        # realtime: only the newest command matters (the chain runs with sync: latest)
        self.create_subscription(JointState, "/motors/command", self._on_command,
                                 CONTROL_QOS if self.lockstep else LATEST_QOS)
        self.create_subscription(WrenchStamped, "/sim/disturbance", self._on_disturbance,
                                 SCHEDULE_QOS)
        self.create_timer(0.05, self._try_start)
        self._wall0: float | None = None
        self.rtf = float(p["real_time_factor"])
        if not self.lockstep:
            period = 1.0 / float(p["control_rate_hz"]) / float(p["real_time_factor"])
            self.create_timer(period, self._realtime_tick)
        self.waiting_log(self._waiting)

    def validate(self, params: dict):
        """Rules across fields (the schema has checked each one): the control tick and the
        truth rate divide the physics rate; the airframe loads; the schedule is whole."""
        phys = float(params["physics_rate_hz"])
        ctrl = check_range("control_rate_hz", params["control_rate_hz"], 1.0, phys)
        check_divides("control_rate_hz", ctrl, phys, "physics_rate_hz")
        truth = check_range("truth_rate_hz", params["truth_rate_hz"], 1.0, phys)
        check_divides("truth_rate_hz", truth, phys, "physics_rate_hz")
        load_airframe(params["airframe"])
        WrenchSchedule.from_flat(params["disturbances"])
        return params

    def apply(self, params: dict, validated) -> None:
        self.duration = float(params["duration_s"])

    # ------------------------------------------------------------------ start-up
    def _waiting(self) -> list[str]:
        if not self.started:
            return self._missing_peers()
        if self.finished:
            return []
        if self.lockstep and not self.commands:
            return [f"/motors/command for t = {self.dyn.time:.3f} s"]
        return []

    def _missing_peers(self) -> list[str]:
        """What the chain still lacks: sensor_emulator, cascade_controller, rate_controller and
        mixer connect these topics; messages published before a peer exists would wait for
        DDS's late-joiner repair (seconds), so lockstep starts only on a complete graph."""
        if not self.params["wait_for_graph"]:
            return []
        out = []
        extra = int(self.params["extra_subscribers"])
        for topic, npub, nsub in self.GRAPH:
            if self.count_publishers(topic) < npub:
                out.append(self.topic_state(topic, publisher=True))
            elif self.count_subscribers(topic) < nsub + extra:
                out.append(self.topic_state(topic, publisher=False))
        return out

    def _try_start(self) -> None:
        if self.started:
            return
        # both modes wait for the chain: in realtime a consumer that joined late would first
        # work through the transient-local backlog and command the vehicle seconds late
        if self._missing_peers():
            return
        if self._graph_seen is None:  # let endpoint matching settle
            self._graph_seen = self.get_clock().now()
            return
        if (self.get_clock().now() - self._graph_seen).nanoseconds < 2e8:
            return
        self.started = True
        self.get_logger().info(f"starting ({'lockstep' if self.lockstep else 'realtime'}, "
                               f"{1 / self.dt:.0f} Hz physics, tick every {self.n_tick} steps)")
        self._wall_start = self._wall_progress = time.monotonic()
        self.status.update(state="running", sim_time_s=self.dyn.time, waiting_for="")
        self._publish_truth(self.plant.sample())

    # ------------------------------------------------------------------ inputs
    def _on_command(self, msg: JointState) -> None:
        try:
            af = self.airframe
            cmd = check_vector("/motors/command", convert.motor_controls(
                msg, af.n_rotors, len(af.servos)), af.n_controls)
        except InputError as exc:
            self.get_logger().error(f"{exc}; keeping the previous command")
            cmd = None
        if self.lockstep:
            self.commands.append(cmd)
            self._advance()
        elif cmd is not None:
            self.plant.apply(cmd)
            # age of the command on arrival: simulated time since the sensor sample it was
            # computed from (at real_time_factor 1, the chain's wall-clock latency)
            self._ages.append(self.dyn.time - convert.seconds(msg.header.stamp))
            self._n_commands += 1

    def _on_disturbance(self, msg: WrenchStamped) -> None:
        w = msg.wrench
        try:
            self.wrench.add(convert.seconds(msg.header.stamp), [w.force.x, w.force.y, w.force.z],
                            [w.torque.x, w.torque.y, w.torque.z])
        except InputError as exc:
            self.get_logger().error(f"/sim/disturbance refused: {exc}")

    # ------------------------------------------------------------------ stepping
    def _advance(self) -> None:
        while self.started and self.commands and not self.finished:
            self.progressed()
            cmd = self.commands.popleft()
            if cmd is not None:
                self.plant.apply(cmd)
            self._step_tick()

    def _realtime_tick(self) -> None:
        """Step as many ticks as the wall clock asks for (at most 5 at once): the simulated
        time follows real_time_factor x wall time on average, whatever the timer's jitter."""
        if not self.started or self.finished:
            return
        now = time.monotonic()
        if self._wall0 is None:
            self._wall0 = now - self.dyn.time / self.rtf
        due = (now - self._wall0) * self.rtf
        n = 0
        while self.dyn.time + 0.5 * self.dt * self.n_tick <= due and n < 5 and not self.finished:
            self.progressed()
            self._step_tick()
            n += 1
        if n == 5:  # fell behind by more than 5 ticks: do not try to catch up
            self._wall0 = now - self.dyn.time / self.rtf

    def _step_tick(self) -> None:
        applied = convert.motor_msg(self.dyn.time, self.dyn.actuator_state,
                                    self.airframe.n_rotors)
        self.plant.advance_tick(self._publish_truth)
        self.pub_motors.publish(applied)  # a record: after the truth the chain waits for
        now = time.monotonic()
        self.status.values["sim_time_s"] = self.dyn.time  # /quad/status (read on its timer)
        if self.duration > 0 and self.dyn.time >= self.duration - 1e-9:
            self.finished = True
            wall = now - self._wall_start
            self.get_logger().info(
                f"duration reached at t = {self.dyn.time:.3f} s; holding ({wall:.3f} s wall "
                f"since t = 0: real-time factor {self.dyn.time / wall:.3f})")
            self.status.update(state="done", real_time_factor=self.dyn.time / wall)
            self._report_realtime()
        elif now - self._wall_progress >= PROGRESS_PERIOD_S:
            self._wall_progress = now
            self.get_logger().info(f"progress: t = {self.dyn.time:.3f} s")

    def _report_realtime(self) -> None:
        """Realtime: how many ticks got a fresh command, and how old commands were."""
        if self.lockstep or not self.started or getattr(self, "_reported", False):
            return
        self._reported = True
        ticks = round(self.dyn.steps / self.n_tick)
        if not self._ages:
            self.get_logger().warning(f"realtime: no motor command in {ticks} ticks")
            return
        a = np.asarray(self._ages) * 1e3
        self.get_logger().info(
            f"realtime: {self._n_commands} motor commands for {ticks} ticks "
            f"({100 * self._n_commands / ticks:.0f} %), command age (last {len(a)}) median "
            f"{np.median(a):.1f} ms, p99 {np.percentile(a, 99):.1f} ms, max {a.max():.1f} ms "
            "(simulated time)")

    def destroy_node(self) -> None:
        self._report_realtime()
        super().destroy_node()

    def _publish_truth(self, sample: TruthSample) -> None:
        """A tick's or truth instant's truth: /sim/imu at a control tick (first: it is all the
        rate loop's next tick waits for), then /sim/odom and /clock at a truth instant."""
        t, s = sample.t, sample.state
        if sample.tick:
            self.pub_imu.publish(convert.truth_imu(t, s, sample.specific_force))
        if sample.truth:
            self.pub_odom.publish(convert.odometry(t, s))
            if self.params["publish_clock"]:
                self.pub_clock.publish(Clock(clock=convert.stamp(t)))


main = main_for(DynamicsSimNode)

if __name__ == "__main__":
    main()
