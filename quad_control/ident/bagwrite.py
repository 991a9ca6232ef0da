"""Write the topics ``quad identify`` reads from an in-process run, without rclpy.

The messages are built as ``rosbags`` dataclasses of the ROS 2 Jazzy type store and serialised
to CDR by ``rosbags`` (``Typestore.serialize_cdr``), then written with
:class:`quad_control.bag.BagWriter` (MCAP): the same bytes the pipeline's nodes publish
(:mod:`quad_control.nodes.convert`: header stamp = the sample's time in integer nanoseconds,
frame ``base_link``, ``orientation_covariance[0] = -1`` on the IMU, a unit quaternion as the
default orientation). Used by :mod:`quad_control.bench.ident`.

| topic | type | content (SI, body FLU) |
| --- | --- | --- |
| ``/imu/data`` | sensor_msgs/Imu | gyro [rad/s], accelerometer [m/s^2] of the tick's IMU sample |
| ``/control/rate_setpoint`` | geometry_msgs/TwistStamped | omega^d [rad/s], the cascade's stamp |
| ``/ident/excitation`` | geometry_msgs/TwistStamped | the multisine added to omega^d [rad/s] |
| ``/control/wrench_demand`` | geometry_msgs/WrenchStamped | the rate stage's wrench [N, N m] |
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rosbags.typesys import Stores, get_typestore

from quad_control.bag import BagWriter
from quad_control.loop.stages import to_ns
from quad_control.topics import IDENT_EXCITATION, IMU_DATA, RATE_SETPOINT, WRENCH_DEMAND

TOPICS = {IDENT_EXCITATION: "geometry_msgs/msg/TwistStamped",
          IMU_DATA: "sensor_msgs/msg/Imu",
          WRENCH_DEMAND: "geometry_msgs/msg/WrenchStamped",
          RATE_SETPOINT: "geometry_msgs/msg/TwistStamped"}
BODY = "base_link"


class IdentBagWriter:
    """Context manager: ``with IdentBagWriter(path) as w: w.tick(...)`` writes one control tick
    (the four topics of :data:`TOPICS`, bag time = the IMU stamp)."""

    def __init__(self, path: str | Path) -> None:
        self.store = get_typestore(Stores.ROS2_JAZZY)
        t = self.store.types
        self._Time = t["builtin_interfaces/msg/Time"]
        self._Header = t["std_msgs/msg/Header"]
        self._V3 = t["geometry_msgs/msg/Vector3"]
        self._Q = t["geometry_msgs/msg/Quaternion"]
        self._Twist = t["geometry_msgs/msg/Twist"]
        self._TwistStamped = t["geometry_msgs/msg/TwistStamped"]
        self._Wrench = t["geometry_msgs/msg/Wrench"]
        self._WrenchStamped = t["geometry_msgs/msg/WrenchStamped"]
        self._Imu = t["sensor_msgs/msg/Imu"]
        self.bag = BagWriter(Path(path), storage="mcap", typestore=self.store)
        for name, kind in TOPICS.items():
            self.bag.add_topic(name, kind, offered_qos="transient_local")

    def _header(self, t_s: float):
        ns = to_ns(t_s)
        return self._Header(stamp=self._Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000),
                            frame_id=BODY)

    def _v3(self, v):
        return self._V3(x=float(v[0]), y=float(v[1]), z=float(v[2]))

    def _twist(self, t_s: float, angular):
        z = self._V3(x=0.0, y=0.0, z=0.0)
        return self._TwistStamped(header=self._header(t_s),
                                  twist=self._Twist(linear=z, angular=self._v3(angular)))

    def _ser(self, msg, kind: str) -> bytes:
        return self.store.serialize_cdr(msg, kind)

    def tick(self, imu_stamp: float, gyro, accel, rate_stamp: float, rate_sp, excitation,
             wrench_stamp: float, wrench) -> None:
        """One tick: IMU sample (stamp [s], gyro [rad/s], accel [m/s^2]), the cascade's rate
        setpoint (its stamp [s], omega^d [rad/s]), the excitation [rad/s] (stamped with the IMU
        sample) and the wrench demand (stamp [s], (f, tau) [N, N m])."""
        ns = to_ns(imu_stamp)
        imu = self._Imu(header=self._header(imu_stamp),
                        orientation=self._Q(x=0.0, y=0.0, z=0.0, w=1.0),
                        orientation_covariance=np.array([-1.0] + [0.0] * 8),
                        angular_velocity=self._v3(gyro),
                        angular_velocity_covariance=np.zeros(9),
                        linear_acceleration=self._v3(accel),
                        linear_acceleration_covariance=np.zeros(9))
        w = np.asarray(wrench, float)
        wr = self._WrenchStamped(header=self._header(wrench_stamp),
                                 wrench=self._Wrench(force=self._v3(w[0:3]),
                                                     torque=self._v3(w[3:6])))
        self.bag.write(IMU_DATA, ns, self._ser(imu, TOPICS[IMU_DATA]))
        self.bag.write(RATE_SETPOINT, ns,
                       self._ser(self._twist(rate_stamp, rate_sp), TOPICS[IDENT_EXCITATION]))
        self.bag.write(IDENT_EXCITATION, ns,
                       self._ser(self._twist(imu_stamp, excitation), TOPICS[IDENT_EXCITATION]))
        self.bag.write(WRENCH_DEMAND, ns,
                       self._ser(wr, TOPICS[WRENCH_DEMAND]))

    def close(self) -> None:
        self.bag.close()

    def __enter__(self) -> IdentBagWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
