"""Message <-> core conversions, the only place where message layouts are known.

Topic conventions: SI units, world ENU (frame ``world``), body FLU (frame ``base_link``),
quaternions (x, y, z, w), stamps = simulated time of the sensor sample a message was computed
from, as integer nanoseconds (:func:`quad_control.loop.stages.to_ns`).
"""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Imu, JointState

from quad_control.loop.stages import CascadeCommand, Demand, ImuSample, MocapSample, from_ns, to_ns
from quad_control.topics import VEHICLE_RATES_SETPOINT
from quad_sim.dynamics import State
from quad_sim.rotation import quat_to_rot
from quad_sim.validation import InputError

WORLD = "world"
BODY = "base_link"


def stamp(t: float) -> Time:
    ns = to_ns(t)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def set_stamp(dst: Time, t: float) -> None:
    """Write the stamp of ``t`` [s] into an existing ``Time`` (no new object)."""
    ns = to_ns(t)
    dst.sec, dst.nanosec = divmod(ns, 1_000_000_000)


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


def truth_imu(t: float, s: State, specific_force: np.ndarray, out: Imu | None = None) -> Imu:
    """Noiseless IMU truth: orientation, body rate and specific force (for the emulator).
    ``out``: a message to refill (reused: ``publish`` serializes it at once)."""
    m = Imu() if out is None else out
    set_stamp(m.header.stamp, t)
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
def imu_msg(s: ImuSample, gyro_var: float = 0.0, accel_var: float = 0.0,
            out: Imu | None = None) -> Imu:
    """A sensor IMU sample (no orientation; ``out``: a message to refill)."""
    m = Imu() if out is None else out
    set_stamp(m.header.stamp, s.stamp)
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


#: The rate loop's input on the critical path, one message per cascade tick (like PX4's
#: ``vehicle_rates_setpoint``): ``geometry_msgs/TwistStamped`` in ``base_link`` with
#: ``twist.angular`` = omega^d [rad/s] and ``twist.linear.z`` = T_c^d [N] (collective thrust
#: along body z; ``twist.linear.x``, ``.y`` = 0). The same values as the record topics
#: ``/control/thrust_setpoint`` and ``/control/rate_setpoint``, published before them.
RATES_SETPOINT = VEHICLE_RATES_SETPOINT


def rates_setpoint_msg(c: CascadeCommand, out: TwistStamped | None = None) -> TwistStamped:
    """The fused setpoint of :data:`RATES_SETPOINT` (``out``: a message to refill, reused)."""
    m = TwistStamped() if out is None else out
    set_stamp(m.header.stamp, c.stamp)
    m.header.frame_id = BODY
    tw = m.twist
    tw.linear.x = 0.0
    tw.linear.y = 0.0
    tw.linear.z = float(c.thrust)
    _set_v3(tw.angular, c.rate_sp)
    return m


def command_from(thrust: WrenchStamped, rate: TwistStamped) -> CascadeCommand:
    return CascadeCommand(seconds(thrust.header.stamp), thrust.wrench.force.z,
                          _v3(rate.twist.angular), np.array([0.0, 0.0, 0.0, 1.0]))


def wrench_msg(t: float, w: np.ndarray, out: WrenchStamped | None = None) -> WrenchStamped:
    """A 6-axis body wrench w = (f_x, f_y, f_z [N], tau_x, tau_y, tau_z [N m]) (``out``: a
    message to refill)."""
    m = WrenchStamped() if out is None else out
    set_stamp(m.header.stamp, t)
    m.header.frame_id = BODY
    _set_v3(m.wrench.force, w[0:3])
    _set_v3(m.wrench.torque, w[3:6])
    return m


def wrench_vector(m: WrenchStamped) -> np.ndarray:
    """(f_x, f_y, f_z, tau_x, tau_y, tau_z) of a wrench message [N, N m]."""
    w = m.wrench
    return np.array([w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z])


def demand_from(m: WrenchStamped) -> Demand:
    return Demand(seconds(m.header.stamp), wrench_vector(m))


_JOINT_NAMES: dict[tuple[int, int], list[str]] = {}


def _joint_names(n: int, total: int) -> list[str]:
    names = _JOINT_NAMES.get((n, total))
    if names is None:
        names = _JOINT_NAMES[n, total] = ([f"rotor_{i}" for i in range(n)]
                                          + [f"tilt_{j}" for j in range(total - n)])
    return names


def motor_msg(t: float, controls: np.ndarray, n_rotors: int | None = None,
              out: JointState | None = None) -> JointState:
    """Actuator commands or states: joints ``rotor_i`` with effort = thrust [N] for the first
    ``n_rotors`` entries (default: all), then joints ``tilt_j`` (servo j) with position =
    angle [rad]; with servos the unused field of each joint is NaN (JointState's rule: every
    filled array has one entry per name). ``out``: a message to refill."""
    u = [float(x) for x in controls]
    n = len(u) if n_rotors is None else n_rotors
    m = JointState() if out is None else out
    set_stamp(m.header.stamp, t)
    m.header.frame_id = BODY
    m.name = list(_joint_names(n, len(u)))
    if n == len(u):
        m.effort = u
    else:
        nan = float("nan")
        m.effort = u[:n] + [nan] * (len(u) - n)
        m.position = [nan] * n + u[n:]
    return m


def motor_controls(m: JointState, n_rotors: int, n_servos: int = 0) -> np.ndarray:
    """The control vector (rotor thrusts [N], then servo angles [rad]) of a command; refuses a
    message whose sizes do not fit the airframe, naming the field."""
    if len(m.effort) < n_rotors:
        raise InputError(f"/motors/command.effort: {len(m.effort)} entries, the airframe has "
                         f"{n_rotors} rotors")
    u = list(m.effort[:n_rotors])
    if n_servos:
        if len(m.position) != n_rotors + n_servos:
            raise InputError(f"/motors/command.position: {len(m.position)} entries, expected "
                             f"{n_rotors + n_servos} (rotors then {n_servos} tilt servos)")
        u += list(m.position[n_rotors:])
    elif len(m.effort) != n_rotors:
        raise InputError(f"/motors/command.effort: {len(m.effort)} entries, the airframe has "
                         f"{n_rotors} rotors")
    return np.array(u, dtype=float)


def land_detected_msg(t: float, stage: str, phase: str, armed: bool) -> DiagnosticArray:
    """``/quad/land_detected``: stamp t [s]; status[0] name ``land_detector``, message the
    stage, values ``flight_phase`` and ``armed`` (``true`` / ``false``)."""
    m = DiagnosticArray()
    m.header.stamp = stamp(t)
    m.status = [DiagnosticStatus(level=DiagnosticStatus.OK, name="land_detector",
                                 message=stage,
                                 values=[KeyValue(key="flight_phase", value=phase),
                                         KeyValue(key="armed", value=str(armed).lower())])]
    return m


def contact_msg(ev) -> DiagnosticArray:
    """``/sim/contact`` of a :class:`quad_sim.ground.ContactEvent`: stamp ev.t [s];
    status[0] name ``contact``, message the kind (level ERROR for a crash), values
    ``speed_m_s`` (down), ``tilt_deg`` and ``reason``."""
    m = DiagnosticArray()
    m.header.stamp = stamp(ev.t)
    level = DiagnosticStatus.ERROR if ev.kind == "crash" else DiagnosticStatus.OK
    m.status = [DiagnosticStatus(level=level, name="contact", message=ev.kind, values=[
        KeyValue(key="speed_m_s", value=repr(float(ev.speed))),
        KeyValue(key="tilt_deg", value=repr(float(ev.tilt_deg))),
        KeyValue(key="reason", value=ev.reason)])]
    return m
