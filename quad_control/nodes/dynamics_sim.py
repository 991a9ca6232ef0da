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

import time
from collections import deque

import numpy as np
from geometry_msgs.msg import WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState

from quad_control import topics
from quad_control.config import load_airframe
from quad_control.failsafe import COMMAND_LOST
from quad_control.loop import node_rules
from quad_control.loop.stages import TruthSample, WrenchSchedule, to_ns
from quad_control.nodes import convert, inputs
from quad_control.nodes.common import (
    LATEST_QOS,
    TICK_QOS,
    QuadNode,
    main_for,
    schedule_subscription,
)
from quad_control.nodes.realtime import RealtimeQuality, window_line
from quad_control.topics import (
    CLOCK,
    MOTORS_COMMAND,
    SIM_DISTURBANCE,
    SIM_IMU,
    SIM_MOTORS,
    SIM_ODOM,
    graph_nodes,
)
from quad_sim.validation import InputError

#: realtime: command ages kept for the end-of-run report (the last ones; 400 s at 250 Hz)
AGES_KEPT = 100_000
#: Wall time [s] between two ``progress: t = ... s`` log lines (for a human; the experiment
#: runner follows ``sim_time_s`` and ``state`` on ``/quad/status`` instead).
PROGRESS_PERIOD_S = 1.0


class DynamicsSimNode(QuadNode):
    NODE_NAME = "dynamics_sim"  # parameters: quad_control.schema.DYNAMICS_SIM

    def __init__(self) -> None:
        super().__init__()
        p = self.params
        self.validate(p)
        self.airframe = load_airframe(p["airframe"])
        self.dt = 1.0 / float(p["physics_rate_hz"])
        self.n_tick = round(float(p["physics_rate_hz"]) / float(p["control_rate_hz"]))
        self.n_truth = round(float(p["physics_rate_hz"]) / float(p["truth_rate_hz"]))
        self.wrench = WrenchSchedule.from_flat(p["disturbances"])
        # (the ground and the resting start: node_rules.plant_stage, as the in-process loop)
        self.plant = node_rules.plant_stage(p, self.airframe, self.wrench)
        self.dyn = self.plant.dyn
        self.pub_contact = None
        if self.dyn.ground is not None:
            self.status.update(contact="", crash="")
            self.pub_contact = self.publisher_for(topics.SIM_CONTACT)
        self.lockstep = p["mode"] == "lockstep"
        #: (topic, publishers >=, subscribers >=) of the graph of the stack ``start_graph``
        #: (the recorded topics with ``extra_subscribers`` more: a recorder, test collectors;
        #: a tuple of alternatives where a node may read other topics instead)
        self.start_condition = topics.start_condition(graph_nodes(str(p["start_graph"])),
                                                      int(p["extra_subscribers"]))
        self.duration = float(p["duration_s"])
        self.commands: deque = deque()
        self._ages: deque = deque(maxlen=AGES_KEPT)  # realtime: command ages [s]
        self._n_commands = 0
        #: fresh ticks and sensor-to-actuator latency (both modes; logged at the end and, with
        #: quality_window_s > 0, for every window of that much simulated time)
        self.window_s = float(p["quality_window_s"])
        self.quality = RealtimeQuality(window=self.window_s > 0)
        self._window_t0 = 0.0  # [s] simulated time at which the open window began
        #: messages refilled on every tick (publish serializes at once: reuse is safe)
        self._imu_msg, self._motors_msg = Imu(), JointState()
        # (anchored: a command's stamp must lie in [t - 1 s, t] of the simulated time)
        self.gate = inputs.StampGate(MOTORS_COMMAND, lead_s=inputs.MAX_GAP_S)
        self._cmd_time = 0.0  # simulated time of the newest valid command (or the start)
        self.command_lost = False
        self.started = False
        self.finished = False
        self._graph_seen = None
        self.pub_clock = self.publisher_for(CLOCK)
        self.pub_odom = self.publisher_for(SIM_ODOM)
        self.pub_imu = self.publisher_for(SIM_IMU)
        self.pub_motors = self.publisher_for(SIM_MOTORS)
        # realtime: only the newest command matters (the chain runs with sync: latest)
        self.create_subscription(JointState, MOTORS_COMMAND, self._on_command,
                                 TICK_QOS if self.lockstep else LATEST_QOS)
        schedule_subscription(self, WrenchStamped, SIM_DISTURBANCE, self._on_disturbance)
        self.create_timer(0.05, self._try_start)
        self._wall0: float | None = None
        self.rtf = float(p["real_time_factor"])
        if not self.lockstep:
            period = 1.0 / float(p["control_rate_hz"]) / float(p["real_time_factor"])
            self.create_timer(period, self._realtime_tick)
        self.waiting_log(self._waiting)

    def validate(self, params: dict):
        """Rules across fields (the schema has checked each one): the control tick and the
        truth rate divide the physics rate; the airframe loads; the schedule is whole (one
        rule set with the experiment runner: :mod:`quad_control.loop.node_rules`)."""

        return node_rules.dynamics_sim(params)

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
        """What the graph still lacks (:attr:`start_condition`): messages published before a
        peer exists would wait for DDS's late-joiner repair (seconds), so lockstep starts only
        on a complete graph."""
        if not self.params["wait_for_graph"]:
            return []

        def missing(entries) -> list[str]:
            out = []
            for topic, npub, nsub in entries:
                if self.count_publishers(topic) < npub:
                    out.append(self.topic_state(topic, publisher=True))
                elif self.count_subscribers(topic) < nsub:
                    out.append(self.topic_state(topic, publisher=False))
            return out

        out = []
        for entry in self.start_condition:
            if isinstance(entry[0], str):
                out += missing([entry])
            else:  # alternatives: the first one met, else what the first one lacks
                lacks = [missing(alt) for alt in entry]
                out += [] if not all(lacks) else lacks[0]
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
    def _check_command(self, msg: JointState) -> tuple[float, np.ndarray]:
        """Lengths, finite entries, frame, and a stamp not after the simulated time (a command
        comes from a sensor sample the simulator already published) nor more than 1 s before."""
        return inputs.check_command(msg, self.airframe, self.dyn.time)

    def _on_command(self, msg: JointState) -> None:
        c = self.checked(MOTORS_COMMAND, lambda: self._check_command(msg), self.gate,
                         stamp=lambda c: c[0], consequence="keeping the previous command")
        if c is None:  # lockstep: a refused command does not advance the simulation
            return
        t, cmd = c
        self.quality.command(to_ns(t), time.monotonic())
        af = self.airframe
        clipped = np.clip(cmd, af.control_lower, af.control_upper)
        if np.abs(clipped - cmd).max() > 1e-9:
            out = ", ".join(f"entry {i} = {cmd[i]:g} clipped to [{af.control_lower[i]:g}, "
                            f"{af.control_upper[i]:g}]"
                            for i in np.flatnonzero(np.abs(clipped - cmd) > 1e-9))
            self.warn_throttled("clip", f"/motors/command at t = {t:.6f} s: {out}")
        if self.command_lost:
            self.command_lost = False
            self.status.update(failsafe="")
            self.warn_throttled("command back",
                                f"/motors/command back at t = {self.dyn.time:.3f} s")
        self._cmd_time = self.dyn.time
        if self.lockstep:
            self.commands.append(clipped)
            self._advance()
        else:
            self.plant.apply(clipped)
            # age of the command on arrival: simulated time since the sensor sample it was
            # computed from (at real_time_factor 1, the chain's wall-clock latency)
            self._ages.append(self.dyn.time - t)
            self._n_commands += 1

    def _check_command_age(self) -> None:
        """Realtime: a command older than command_timeout_s (simulated time) -> rotors to 0."""
        limit = float(self.params["command_timeout_s"])
        if self.lockstep or limit <= 0 or self.command_lost:
            return
        age = self.dyn.time - self._cmd_time
        if age <= limit:
            return
        self.command_lost = True
        af = self.airframe
        hold = np.array(self.dyn.actuator_state, dtype=float)
        hold[:af.n_rotors] = 0.0
        self.plant.apply(hold)
        self.error_throttled("command lost",
            f"/motors/command lost: the newest valid command is {age:.3f} s old at t = "
            f"{self.dyn.time:.3f} s (limit command_timeout_s = {limit:g} s): failsafe "
            f"{COMMAND_LOST}, rotors commanded to 0")
        self.status.update(failsafe=COMMAND_LOST)

    def _on_disturbance(self, msg: WrenchStamped) -> None:
        """A schedule entry (force world [N], torque body [N m]), effective from its stamp.
        frame_id must be "world" (the frame of the force; the torque is body by definition of
        the topic). Refused (nothing changed, ERROR naming the field and the bound,
        ``refused:/sim/disturbance`` counted): another frame, a stamp with nanosec >= 1e9, and
        what :class:`WrenchSchedule` refuses (non-finite, force beyond +-1e4 N, torque beyond
        +-1e3 N m, stamp < 0)."""
        w = msg.wrench
        t = convert.seconds(msg.header.stamp)
        try:
            inputs.check_schedule_header("disturbance", msg.header,
                                         "the force is in world ENU, the torque in base_link")
            stored = self.wrench.add(t, [w.force.x, w.force.y, w.force.z],
                                     [w.torque.x, w.torque.y, w.torque.z])
        except InputError as exc:
            self.refuse(SIM_DISTURBANCE, exc, "keeping the current disturbance")
            return
        if not stored:
            self.warn_throttled("/sim/disturbance superseded", (
                f"/sim/disturbance: change point stamped t={t:.3f} s arrived after a newer one "
                f"took effect (t={self.wrench.now:.3f} s): superseded, not applied"))
            return
        self.log_throttled("info", "disturbance", f"disturbance from t={t:.3f} s: force "
                           f"{[w.force.x, w.force.y, w.force.z]} N, torque "
                           f"{[w.torque.x, w.torque.y, w.torque.z]} N m")

    # ------------------------------------------------------------------ stepping
    def _advance(self) -> None:
        while self.started and self.commands and not self.finished:
            self.progressed()
            self.plant.apply(self.commands.popleft())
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
            self._check_command_age()
            self._step_tick()
            n += 1
        if n == 5:  # fell behind by more than 5 ticks: do not try to catch up
            self._wall0 = now - self.dyn.time / self.rtf

    def _step_tick(self) -> None:
        applied = convert.motor_msg(self.dyn.time, self.dyn.actuator_state,
                                    self.airframe.n_rotors, out=self._motors_msg)
        self.plant.advance_tick(self._publish_truth)
        self.pub_motors.publish(applied)  # a record: after the truth the chain waits for
        now = time.monotonic()
        self.status.values["sim_time_s"] = self.dyn.time  # /quad/status (read on its timer)
        for ev in self.plant.new_events():
            self._report_contact(ev)
        if self.plant.crashed and not self.finished:  # ground.stop_at_crash
            self.finished = True
            self.get_logger().error(f"stopping at the crash (ground.stop_at_crash), t = "
                                    f"{self.dyn.time:.3f} s")
            self.status.update(state="done", real_time_factor=self.dyn.time / max(
                now - self._wall_start, 1e-9))
            self._report_realtime()
        elif self.duration > 0 and self.dyn.time >= self.duration - 1e-9:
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

    def _report_contact(self, ev) -> None:
        """A ground event (:class:`quad_sim.ground.ContactEvent`): logged (a crash at ERROR)
        and on ``/quad/status`` (``contact``, ``touchdown_speed_m_s``, ``crash``), and a
        ``/sim/contact`` record."""
        self.pub_contact.publish(convert.contact_msg(ev))
        if ev.kind == "crash":
            self.get_logger().error(f"ground: {ev.text()}")
            self.status.update(crash=ev.text(), contact=ev.kind)
            return
        self.get_logger().info(f"ground: {ev.text()}")
        if ev.kind == "touchdown":
            self.status.values.update(touchdown_speed_m_s=ev.speed, touchdown_t_s=ev.t)
        self.status.update(contact=ev.kind)

    def _report_realtime(self) -> None:
        """The share of ticks whose command was computed from that tick's sample and the
        sensor-to-actuator latency (:mod:`quad_control.nodes.realtime`; both modes), on the log
        and on ``/quad/status``; realtime: also how many commands came and how old they were."""
        if not self.started or getattr(self, "_reported", False):
            return
        self._reported = True
        if self.window_s > 0 and self.dyn.time > self._window_t0 + 1e-9:
            # the run ends inside a window: its ticks so far (the last sample opened none)
            self.get_logger().info(window_line(self.quality.close_window(), self._window_t0,
                                               self.dyn.time))
            self._window_t0 = self.dyn.time
        q = self.quality.summary()
        self.get_logger().info(self.quality.line())
        self.status.update(fresh_share=q["fresh_share"],
                           latency_median_ms=q["latency_ms"]["median"],
                           latency_p99_ms=q["latency_ms"]["p99"],
                           latency_max_ms=q["latency_ms"]["max"])
        if self.lockstep:
            return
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
        rate loop's next tick waits for), then /sim/odom and /clock at a truth instant, within
        what the sensor emulator accepts (:meth:`TruthSample.bounded`, as in process)."""
        sample = sample.bounded()
        t, s = sample.t, sample.state
        if sample.tick:
            msg = convert.truth_imu(t, s, sample.specific_force, out=self._imu_msg)
            self.quality.sample(to_ns(t), time.monotonic())
            self.pub_imu.publish(msg)
            if self.window_s > 0 and t >= self._window_t0 + self.window_s - 1e-9:
                # this tick's sample opens the next window: the one before it is closed now
                self.get_logger().info(window_line(self.quality.close_window(),
                                                   self._window_t0, t))
                self._window_t0 = t
        if sample.truth:
            self.pub_odom.publish(convert.odometry(t, s))
            if self.params["publish_clock"]:
                self.pub_clock.publish(Clock(clock=convert.stamp(t)))


main = main_for(DynamicsSimNode)

if __name__ == "__main__":
    main()
