"""``sensor_emulator`` node: ground truth (/sim/odom + /sim/imu) -> /mocap/pose, /imu/data.

At every control tick (the IMU grid) it publishes the latest delivered mo-cap sample and then
the latest IMU sample (held samples repeat their stamp; see :mod:`quad_control.loop.stages`).

``sync: lockstep`` pairs the n-th /sim/odom with the n-th /sim/imu; ``sync: latest`` (realtime)
reads both with depth-1 QoS and uses the newest pair with equal stamps, so truth samples the
node had no time for are skipped (a skipped mo-cap instant is then a dropout).

Core: :class:`quad_control.loop.stages.SensorStage`.
"""

from __future__ import annotations

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Imu

from quad_control.loop.closed_loop import sensor_params
from quad_control.loop.stages import SensorStage
from quad_control.nodes import convert
from quad_control.nodes.common import CONTROL_QOS, SYNC_DESCRIPTION, QuadNode, main_for
from quad_control.nodes.sync import StampPair, TickSync
from quad_control.validation import InputError, check_range


class SensorEmulatorNode(QuadNode):
    NODE_NAME = "sensor_emulator"
    DESCRIPTIONS = {
        "physics_rate_hz": "rate of the truth stream [Hz]; read-only",
        "mocap.rate_hz": "mo-cap sample rate [Hz] (<= imu.rate_hz)",
        "mocap.position_noise_std": "mo-cap position noise std [m]",
        "mocap.attitude_noise_std": "mo-cap attitude noise std [rad]",
        "mocap.latency": "mo-cap latency [s] (whole physics steps)",
        "mocap.dropout_probability": "probability that a mo-cap sample is lost",
        "imu.rate_hz": "IMU rate [Hz] = control tick; read-only",
        "imu.gyro_noise_std": "gyro noise std [rad/s]",
        "imu.accel_noise_std": "accelerometer noise std [m/s^2]",
        "imu.latency": "IMU latency [s] (whole physics steps)",
        "sync": SYNC_DESCRIPTION,
    }
    RANGES = {"physics_rate_hz": (10.0, 100000.0)}
    READ_ONLY = frozenset({"physics_rate_hz", "imu.rate_hz", "mocap.rate_hz", "mocap.seed",
                           "imu.seed", "mocap.latency", "imu.latency", "sync"})

    def __init__(self) -> None:
        super().__init__()
        self.stage = self.validate(self.params)
        self.sync = TickSync(["odom", "imu"])
        self.pair = StampPair(("odom", "imu"))  # sync latest
        qos = self.tick_qos()
        self.pub_mocap = self.create_publisher(PoseStamped, "/mocap/pose", CONTROL_QOS)
        self.pub_imu = self.create_publisher(Imu, "/imu/data", CONTROL_QOS)
        self.create_subscription(Odometry, "/sim/odom", lambda m: self._push("odom", m), qos)
        self.create_subscription(Imu, "/sim/imu", lambda m: self._push("imu", m), qos)
        topics = {"odom": "/sim/odom", "imu": "/sim/imu"}
        self.waiting_log(lambda: [self.topic_state(topics[s]) for s in self.sync.waiting_for()])

    def validate(self, params: dict) -> SensorStage:
        rate = check_range("physics_rate_hz", params["physics_rate_hz"], 10.0, 100000.0)
        mocap, imu = sensor_params(params)
        return SensorStage(mocap, imu, 1.0 / rate)

    def apply(self, params: dict, validated: SensorStage) -> None:
        # noise levels and dropout change at run time; the generators and queues carry on
        self.stage.suite.mocap.params = validated.suite.mocap.params
        self.stage.suite.imu.params = validated.suite.imu.params

    def _push(self, stream: str, msg) -> None:
        if self.latest:
            st = msg.header.stamp
            if (item := self.pair.push(stream, st.sec * 1_000_000_000 + st.nanosec, msg)):
                self._tick(item["odom"], item["imu"])
            return
        self.sync.push(stream, msg)
        while (item := self.sync.pop()) is not None:
            self._tick(item["odom"], item["imu"])

    def _tick(self, odom: Odometry, imu: Imu) -> None:
        self.progressed()
        t = convert.seconds(odom.header.stamp)
        if convert.seconds(imu.header.stamp) != t:
            self.get_logger().error("/sim/odom and /sim/imu out of step: "
                                    f"{t} vs {convert.seconds(imu.header.stamp)}")
            return
        try:
            tick = self.stage.step(t, lambda o=odom, i=imu: convert.state_from_truth(o, i))
        except InputError as exc:
            self.get_logger().error(f"truth refused: {exc}")
            return
        if tick:
            imu_s, mocap_s = self.stage.latest()
            p = self.stage.suite.imu.params
            self.pub_mocap.publish(convert.mocap_msg(mocap_s))
            self.pub_imu.publish(convert.imu_msg(imu_s, p.gyro_noise_std ** 2,
                                                 p.accel_noise_std ** 2))

main = main_for(SensorEmulatorNode)

if __name__ == "__main__":
    main()
