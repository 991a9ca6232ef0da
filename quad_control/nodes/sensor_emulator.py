"""``sensor_emulator`` node: ground truth (/sim/odom + /sim/imu) -> /mocap/pose, /imu/data.

Two independent streams: each /sim/imu sample at a control tick (the IMU grid) gives that
tick's /imu/data at once; each /sim/odom sample gives the /mocap/pose message of every tick
whose content it fixes, one per tick (held samples repeat their stamp). In lockstep a mo-cap
latency of L lets the message of a tick leave L before it, so the cascade never waits for it
(see :class:`quad_control.loop.stages.SensorStage`). ``sync: latest`` (realtime) reads both
topics with depth-1 QoS: truth samples the node had no time for are skipped (a skipped mo-cap
instant is then a dropout), and no mo-cap message leaves before its tick.

Core: :class:`quad_control.loop.stages.SensorStage`.
"""

from __future__ import annotations

from nav_msgs.msg import Odometry
from sensor_msgs.msg import Imu

from quad_control.loop import node_rules
from quad_control.loop.stages import SensorStage
from quad_control.nodes import convert, inputs
from quad_control.nodes.common import QuadNode, main_for
from quad_control.topics import IMU_DATA, MOCAP_POSE, SIM_IMU, SIM_ODOM
from quad_sim.validation import InputError


class SensorEmulatorNode(QuadNode):
    NODE_NAME = "sensor_emulator"  # parameters: quad_control.schema.SENSOR_EMULATOR

    def __init__(self) -> None:
        super().__init__()
        self.stage = self.validate(self.params)
        qos = self.tick_qos()
        self.pub_mocap = self.publisher_for(MOCAP_POSE)
        self.pub_imu = self.publisher_for(IMU_DATA)
        self._imu_msg = Imu()  # refilled per sample (publish serializes at once)
        self.create_subscription(Imu, SIM_IMU, self._on_imu, qos)
        self.create_subscription(Odometry, SIM_ODOM, self._on_odom, qos)
        self._seen = {SIM_IMU: False, SIM_ODOM: False}
        # (the truth rate, at least the mo-cap's, is not a parameter here)
        leads = {SIM_IMU: inputs.clock_lead(1.0 / float(self.params["imu.rate_hz"])),
                 SIM_ODOM: inputs.clock_lead(1.0 / float(self.params["mocap.rate_hz"]))}
        self.gates = {t: inputs.StampGate(t, lead_s=leads[t]) for t in self._seen}
        self.waiting_log(lambda: [self.topic_state(t) for t, seen in self._seen.items()
                                  if not seen])

    def validate(self, params: dict) -> SensorStage:
        """The sensor models (whole physics steps per period and latency: across fields; one
        rule set with the experiment runner: :mod:`quad_control.loop.node_rules`)."""

        # lockstep: mo-cap messages leave as soon as their content is fixed (see SensorStage)
        return node_rules.sensor_emulator(params, mocap_ahead=not self.latest)

    def apply(self, params: dict, validated: SensorStage) -> None:
        # noise levels and dropout change at run time; the generators and queues carry on
        self.stage.suite.mocap.params = validated.suite.mocap.params
        self.stage.suite.imu.params = validated.suite.imu.params

    def _on_imu(self, msg: Imu) -> None:
        """/sim/imu -> /imu/data at a control tick (the rate loop's input: nothing else first)."""
        self.progressed()
        self._seen[SIM_IMU] = True
        truth = self.checked(SIM_IMU, lambda: inputs.check_imu(msg, SIM_IMU, truth=True),
                             self.gates[SIM_IMU])
        if truth is None:
            return
        try:
            s = self.stage.imu_step(truth.stamp, truth.gyro, truth.accel)
        except InputError as exc:
            self.refuse(SIM_IMU, exc)
            return
        if s is not None:
            p = self.stage.suite.imu.params
            self.pub_imu.publish(convert.imu_msg(s, p.gyro_noise_std ** 2,
                                                 p.accel_noise_std ** 2, out=self._imu_msg))

    def _on_odom(self, msg: Odometry) -> None:
        """/sim/odom -> /mocap/pose of every tick now fixed."""
        self.progressed()
        self._seen[SIM_ODOM] = True
        t = self.checked(SIM_ODOM, lambda: inputs.check_odometry(msg), self.gates[SIM_ODOM],
                         stamp=lambda t: t)
        if t is None:
            return
        try:
            out = self.stage.mocap_step(t, convert.state_from_odometry(msg))
        except InputError as exc:
            self.refuse(SIM_ODOM, exc)
            return
        for s in out:
            self.pub_mocap.publish(convert.mocap_msg(s))


main = main_for(SensorEmulatorNode)

if __name__ == "__main__":
    main()
