"""Message <-> core conversions, the only place where message layouts are known.

Topic conventions: SI units, world ENU (frame ``world``), body FLU (frame ``base_link``),
quaternions (x, y, z, w), stamps = simulated time of the sensor sample a message was computed
from, as integer nanoseconds (:func:`quad_control.loop.stages.to_ns`).
"""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Imu, JointState

from quad_control.loop.stages import CascadeCommand, Demand, ImuSample, MocapSample, from_ns, to_ns
from quad_sim.dynamics import State
from quad_sim.rotation import quat_to_rot

WORLD = "world"
BODY = "base_link"


def stamp(t: float) -> Time:
    ns = to_ns(t)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def seconds(st: Time) -> float:
    return from_ns(st.sec * 1_000_000_000 + st.nanosec)


def _v3(v) -> np.ndarray:
    return np.array([v.x, v.y, v.z])


def _q(q) -> np.ndarray:
    return np.array([q.x, q.y, q.z, q.w])


def _set_v3(dst, v) -> None:
    dst.x, dst.y, dst.z = float(v[0]), float(v[1]), float(v[2])


def _set_q(dst, q) -> None:
    dst.x, dst.y, dst.z, dst.w = float(q[0]), float(q[1]), float(q[2]), float(q[3])


# ------------------------------------------------------------------ truth (simulator)
def odometry(t: float, s: State) -> Odometry:
    """Ground truth, REP-105: pose in ``world``, twist in ``base_link`` (body velocity)."""
    m = Odometry()
    m.header.stamp = stamp(t)
    m.header.frame_id = WORLD
    m.child_frame_id = BODY
    _set_v3(m.pose.pose.position, s.position)
    _set_q(m.pose.pose.orientation, s.quaternion)
    _set_v3(m.twist.twist.linear, quat_to_rot(s.quaternion).T @ s.velocity)
    _set_v3(m.twist.twist.angular, s.angular_velocity)
    return m


def truth_imu(t: float, s: State, specific_force: np.ndarray) -> Imu:
    """Noiseless IMU truth: orientation, body rate and specific force (for the emulator)."""
    m = Imu()
    m.header.stamp = stamp(t)
    m.header.frame_id = BODY
    _set_q(m.orientation, s.quaternion)
    _set_v3(m.angular_velocity, s.angular_velocity)
    _set_v3(m.linear_acceleration, specific_force)
    return m


def state_from_odometry(odom: Odometry) -> State:
    q = _q(odom.pose.pose.orientation)
    return State(_v3(odom.pose.pose.position), quat_to_rot(q) @ _v3(odom.twist.twist.linear), q,
                 _v3(odom.twist.twist.angular))


# ------------------------------------------------------------------ sensors
def imu_msg(s: ImuSample, gyro_var: float = 0.0, accel_var: float = 0.0) -> Imu:
    m = Imu()
    m.header.stamp = stamp(s.stamp)
    m.header.frame_id = BODY
    m.orientation_covariance[0] = -1.0  # no orientation (REP-145)
    _set_v3(m.angular_velocity, s.gyro)
    _set_v3(m.linear_acceleration, s.accel)
    for i in (0, 4, 8):
        m.angular_velocity_covariance[i] = gyro_var
        m.linear_acceleration_covariance[i] = accel_var
    return m


def imu_sample(m: Imu) -> ImuSample:
    return ImuSample(seconds(m.header.stamp), _v3(m.angular_velocity), _v3(m.linear_acceleration))


def pose_msg(t: float, position, quaternion, frame: str = WORLD) -> PoseStamped:
    m = PoseStamped()
    m.header.stamp = stamp(t)
    m.header.frame_id = frame
    _set_v3(m.pose.position, position)
    _set_q(m.pose.orientation, quaternion)
    return m


def mocap_msg(s: MocapSample) -> PoseStamped:
    return pose_msg(s.stamp, s.position, s.quaternion)


def mocap_sample(m: PoseStamped) -> MocapSample:
    return MocapSample(seconds(m.header.stamp), _v3(m.pose.position), _q(m.pose.orientation))


def pose_parts(m: PoseStamped) -> tuple[float, np.ndarray, np.ndarray]:
    return seconds(m.header.stamp), _v3(m.pose.position), _q(m.pose.orientation)


# ------------------------------------------------------------------ control path
def thrust_msg(c: CascadeCommand) -> WrenchStamped:
    """Collective thrust setpoint T_c^d [N] as a body force along z."""
    m = WrenchStamped()
    m.header.stamp = stamp(c.stamp)
    m.header.frame_id = BODY
    m.wrench.force.z = float(c.thrust)
    return m


def rate_msg(c: CascadeCommand) -> TwistStamped:
    """Body-rate setpoint omega^d [rad/s]."""
    m = TwistStamped()
    m.header.stamp = stamp(c.stamp)
    m.header.frame_id = BODY
    _set_v3(m.twist.angular, c.rate_sp)
    return m


def command_from(thrust: WrenchStamped, rate: TwistStamped) -> CascadeCommand:
    return CascadeCommand(seconds(thrust.header.stamp), thrust.wrench.force.z,
                          _v3(rate.twist.angular), np.array([0.0, 0.0, 0.0, 1.0]))


def wrench_msg(t: float, y: np.ndarray) -> WrenchStamped:
    """y = (T [N], tau (3) [N m]) as a body wrench: force (0, 0, T), torque tau."""
    m = WrenchStamped()
    m.header.stamp = stamp(t)
    m.header.frame_id = BODY
    m.wrench.force.z = float(y[0])
    _set_v3(m.wrench.torque, y[1:4])
    return m


def wrench_values(m: WrenchStamped) -> np.ndarray:
    w = m.wrench
    return np.array([w.force.z, w.torque.x, w.torque.y, w.torque.z])


def demand_from(m: WrenchStamped) -> Demand:
    return Demand(seconds(m.header.stamp), wrench_values(m))


def motor_msg(t: float, thrusts: np.ndarray, thrust_coefficient: list[float] | None = None
              ) -> JointState:
    """Rotor commands: name rotor_i, effort = thrust [N] (velocity = rotor speed [rad/s] when
    the thrust coefficient is known)."""
    m = JointState()
    m.header.stamp = stamp(t)
    m.header.frame_id = BODY
    m.name = [f"rotor_{i}" for i in range(len(thrusts))]
    m.effort = [float(x) for x in thrusts]
    if thrust_coefficient is not None:
        m.velocity = [float(np.sqrt(max(x, 0.0) / k)) for x, k in
                      zip(thrusts, thrust_coefficient, strict=True)]
    return m


def motor_thrusts(m: JointState) -> np.ndarray:
    return np.array(m.effort, dtype=float)
