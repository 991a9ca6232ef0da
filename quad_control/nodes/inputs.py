"""Checks of every message field a node uses, before any state is touched.

Pure Python (message types only, no rclpy): each ``check_*`` function takes a message and
returns the core sample it carries, or raises :class:`~quad_sim.validation.InputError` naming
``<topic>.<field>``, the value and the bound. A node calls it first and only then hands the
sample to its core, so a refused message changes nothing.

What is checked (the README's reliability table lists the same):

- ``header.frame_id``: the frame the topic table fixes (``world`` for poses and odometry,
  ``base_link`` for body quantities); an empty frame is refused too;
- ``header.stamp``: finite and >= 0 here; monotonic and close to the node's clock by a
  :class:`StampGate` per stream;
- every number used: finite and within the plausible range of :data:`LIMITS`;
- array lengths (joint commands) against the airframe.

:class:`StampGate` keeps a stream's stamps in order: a stamp must be newer than the last
accepted one (or equal, for mo-cap, whose held samples repeat their stamp) and at most
``max_gap_s`` after it. A stream whose time base really moved (a restarted simulator) is
re-synchronised after :data:`RESYNC_SAMPLES` consecutive refused samples that advance from
each other (strictly, at most ``max_gap_s`` apart); repeated copies of one bad stamp never do.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quad_control.loop.stages import CascadeCommand, ImuSample, MocapSample, from_ns
from quad_control.nodes.convert import motor_controls  # the one place for the joint layout
from quad_control.topics import (
    IMU_DATA,
    MOCAP_POSE,
    MOTORS_COMMAND,
    RATE_SETPOINT,
    SIM_ODOM,
    THRUST_SETPOINT,
    VEHICLE_RATES_SETPOINT,
)
from quad_sim.validation import InputError

WORLD = "world"
BODY = "base_link"


@dataclass(frozen=True)
class Limits:
    """Plausible ranges of the measured quantities (SI units). A value outside is refused as
    a sensor or transport fault, not clipped."""

    #: body rate [rad/s]: 2000 deg/s, the full scale of a flight-controller gyro
    gyro_max: float = 35.0
    #: specific force [m/s^2]: 16 g, the full scale of a flight-controller accelerometer
    accel_max: float = 16 * 9.81
    #: position [m] in ``world`` (the bounds of ``dynamics_sim.initial_position``)
    position_max: float = 1000.0
    #: | |q| - 1 | of a unit quaternion
    quat_norm_tol: float = 1e-2
    #: body-rate setpoint [rad/s]
    rate_sp_max: float = 35.0
    #: a wrench (demand, q_X) bound as a multiple of the airframe's total thrust / torque
    wrench_factor: float = 10.0
    #: ground truth: body rate [rad/s], specific force [m/s^2], position [m] (a rigid body
    #: can leave the sensor ranges; only absurd values are refused)
    truth_gyro_max: float = 1000.0
    truth_accel_max: float = 1e4
    truth_position_max: float = 1e6


LIMITS = Limits()
#: Consecutive mutually consistent samples after which a stream's new time base is taken.
RESYNC_SAMPLES = 3


def _field(topic: str, name: str, value: float, bound: str) -> InputError:
    return InputError(f"{topic}.{name} = {value:g}: {bound}")


def check_frame(topic: str, frame_id: str, expected: str) -> None:
    if frame_id != expected:
        raise InputError(f"{topic}.header.frame_id = {frame_id!r}: must be {expected!r}")


def check_stamp(topic: str, st) -> float:
    """The stamp [s]; refuses a negative or out-of-range nanosecond field."""
    if st.sec < 0 or not 0 <= st.nanosec < 1_000_000_000:
        raise InputError(f"{topic}.header.stamp = {st.sec} s {st.nanosec} ns: must be >= 0 "
                         "with nanosec < 1e9")
    return from_ns(st.sec * 1_000_000_000 + st.nanosec)


def check_vec3(topic: str, name: str, v, bound: float) -> np.ndarray:
    """(v.x, v.y, v.z), each finite and within +-bound."""
    out = np.array([v.x, v.y, v.z], dtype=float)
    for axis, x in zip("xyz", out.tolist(), strict=True):
        if not math.isfinite(x):
            raise _field(topic, f"{name}.{axis}", x, "not finite")
        if abs(x) > bound:
            raise _field(topic, f"{name}.{axis}", x, f"outside [-{bound:g}, {bound:g}]")
    return out


def check_quat(topic: str, name: str, q, tol: float = LIMITS.quat_norm_tol) -> np.ndarray:
    """(x, y, z, w), finite with a norm within ``tol`` of 1."""
    out = np.array([q.x, q.y, q.z, q.w], dtype=float)
    if not np.all(np.isfinite(out)):
        raise InputError(f"{topic}.{name} = {out.tolist()}: not finite")
    n = float(np.linalg.norm(out))
    if abs(n - 1.0) > tol:
        raise InputError(f"{topic}.{name}: norm {n:g}, must be within {tol:g} of 1")
    return out


# ----------------------------------------------------------------------------- sensors
def check_imu(m, topic: str = IMU_DATA, lim: Limits = LIMITS, truth: bool = False
              ) -> ImuSample:
    """An IMU message (frame ``base_link``): stamp, body rate, specific force. ``truth``:
    the simulator's /sim/imu (only absurd values refused)."""
    check_frame(topic, m.header.frame_id, BODY)
    t = check_stamp(topic, m.header.stamp)
    g = check_vec3(topic, "angular_velocity", m.angular_velocity,
                   lim.truth_gyro_max if truth else lim.gyro_max)
    a = check_vec3(topic, "linear_acceleration", m.linear_acceleration,
                   lim.truth_accel_max if truth else lim.accel_max)
    return ImuSample(t, g, a)


def check_mocap(m, topic: str = MOCAP_POSE, lim: Limits = LIMITS) -> MocapSample:
    """A mo-cap pose (frame ``world``): stamp, position, unit quaternion."""
    check_frame(topic, m.header.frame_id, WORLD)
    t = check_stamp(topic, m.header.stamp)
    p = check_vec3(topic, "pose.position", m.pose.position, lim.position_max)
    q = check_quat(topic, "pose.orientation", m.pose.orientation)
    return MocapSample(t, p, q)


def check_schedule_header(name: str, header, why: str) -> None:
    """The header of a schedule entry (``/setpoint/pose``, ``/sim/disturbance``): frame
    ``world`` (``why`` says what is in it) and a stamp with nanosec < 1e9; InputError naming
    ``<name>.header.<field>`` otherwise."""
    if header.frame_id != WORLD:
        raise InputError(f"{name}.header.frame_id: {header.frame_id!r}, expected {WORLD!r} "
                         f"({why})")
    if header.stamp.nanosec >= 1_000_000_000:
        raise InputError(f"{name}.header.stamp.nanosec: {header.stamp.nanosec}, allowed < 1e9")


def check_estimator_input(stream: str, msg, imu_clock: float | None):
    """The checked sample of an estimator input (``stream`` ``imu``: :func:`check_imu`, else
    :func:`check_mocap`); a mo-cap stamp may not lie more than 1 s ahead of ``imu_clock``, the
    newest accepted IMU stamp [s] (the node's clock; None before the first)."""
    if stream == "imu":
        return check_imu(msg)
    s = check_mocap(msg)
    if imu_clock is not None and s.stamp - imu_clock > 1.0:
        raise InputError(f"/mocap/pose.header.stamp = {s.stamp:.6f} s: more than 1 s "
                         f"ahead of the node's clock t = {imu_clock:.6f} s (newest /imu/data)")
    return s


def check_odometry(m, topic: str = SIM_ODOM, lim: Limits = LIMITS) -> float:
    """Ground truth odometry (pose in ``world``, twist in ``base_link``): returns the stamp."""
    check_frame(topic, m.header.frame_id, WORLD)
    if m.child_frame_id != BODY:
        raise InputError(f"{topic}.child_frame_id = {m.child_frame_id!r}: must be {BODY!r}")
    t = check_stamp(topic, m.header.stamp)
    check_vec3(topic, "pose.pose.position", m.pose.pose.position, lim.truth_position_max)
    check_quat(topic, "pose.pose.orientation", m.pose.pose.orientation)
    check_vec3(topic, "twist.twist.linear", m.twist.twist.linear, lim.truth_position_max)
    check_vec3(topic, "twist.twist.angular", m.twist.twist.angular, lim.truth_gyro_max)
    return t


# ----------------------------------------------------------------------------- control path
def check_thrust_setpoint(m, thrust_max: float, topic: str = THRUST_SETPOINT
                          ) -> tuple[float, float]:
    """(stamp, T_c^d [N]): ``wrench.force.z`` finite in [0, thrust_max]."""
    check_frame(topic, m.header.frame_id, BODY)
    t = check_stamp(topic, m.header.stamp)
    f = float(m.wrench.force.z)
    if not math.isfinite(f):
        raise _field(topic, "wrench.force.z", f, "not finite")
    if not 0.0 <= f <= thrust_max:
        raise _field(topic, "wrench.force.z", f, f"outside [0, {thrust_max:g}] N")
    return t, f


def check_rate_setpoint(m, topic: str = RATE_SETPOINT, lim: Limits = LIMITS
                        ) -> tuple[float, np.ndarray]:
    """(stamp, omega^d [rad/s]) from ``twist.angular``."""
    check_frame(topic, m.header.frame_id, BODY)
    t = check_stamp(topic, m.header.stamp)
    return t, check_vec3(topic, "twist.angular", m.twist.angular, lim.rate_sp_max)


def check_rates_setpoint(m, thrust_max: float, topic: str = VEHICLE_RATES_SETPOINT,
                         lim: Limits = LIMITS) -> tuple[float, float, np.ndarray]:
    """(stamp, T_c^d [N], omega^d [rad/s]) of the fused setpoint (frame ``base_link``):
    ``twist.linear.z`` finite in [0, thrust_max], ``twist.angular`` finite within the rate
    limit (``twist.linear.x``, ``.y`` are not used)."""
    check_frame(topic, m.header.frame_id, BODY)
    t = check_stamp(topic, m.header.stamp)
    f = float(m.twist.linear.z)
    if not math.isfinite(f):
        raise _field(topic, "twist.linear.z", f, "not finite")
    if not 0.0 <= f <= thrust_max:
        raise _field(topic, "twist.linear.z", f, f"outside [0, {thrust_max:g}] N")
    return t, f, check_vec3(topic, "twist.angular", m.twist.angular, lim.rate_sp_max)


def command(thrust: tuple[float, float], rate: tuple[float, np.ndarray]) -> CascadeCommand:
    """The rate loop's input from two checked setpoints."""
    return CascadeCommand(thrust[0], thrust[1], rate[1], np.array([0.0, 0.0, 0.0, 1.0]))


def check_wrench(m, topic: str, force_max: float, torque_max: float) -> tuple[float, np.ndarray]:
    """(stamp, (f_x, f_y, f_z, tau_x, tau_y, tau_z)) of a body wrench (frame ``base_link``)."""
    check_frame(topic, m.header.frame_id, BODY)
    t = check_stamp(topic, m.header.stamp)
    f = check_vec3(topic, "wrench.force", m.wrench.force, force_max)
    tau = check_vec3(topic, "wrench.torque", m.wrench.torque, torque_max)
    return t, np.concatenate([f, tau])


def wrench_bounds(airframe, lim: Limits = LIMITS) -> tuple[float, float]:
    """(force [N], torque [N m]) bounds of a demand or q_X: ``wrench_factor`` x the total
    thrust and x the total thrust at the longest arm."""
    total = float(np.sum(airframe.thrust_max))
    arm = max(float(np.linalg.norm(np.asarray(r.position)[:2])) for r in airframe.rotors)
    return lim.wrench_factor * total, lim.wrench_factor * total * max(arm, 0.1)


def check_controls(m, airframe, topic: str = MOTORS_COMMAND) -> tuple[float, np.ndarray]:
    """(stamp, u) of an actuator command: rotor thrusts [N] (``effort``), then servo angles
    [rad] (``position``), lengths from the airframe, every entry finite and within
    ``wrench_factor`` x its bound (a gross fault); clipping to the bounds is the caller's."""
    check_frame(topic, m.header.frame_id, BODY)
    t = check_stamp(topic, m.header.stamp)
    u = motor_controls(m, airframe.n_rotors, len(airframe.servos))
    lo, hi = airframe.control_lower, airframe.control_upper
    span = np.maximum(np.abs(lo), np.abs(hi))
    for i, x in enumerate(u.tolist()):
        name = (f"effort[{i}]" if i < airframe.n_rotors else f"position[{i}]")
        if not math.isfinite(x):
            raise _field(topic, name, x, "not finite")
        if abs(x) > LIMITS.wrench_factor * span[i]:
            raise _field(topic, name, x, f"beyond {LIMITS.wrench_factor:g} x its bound "
                         f"[{lo[i]:g}, {hi[i]:g}]")
    return t, u


# ----------------------------------------------------------------------------- stamps
class StampGate:
    """Order and continuity of one stream's stamps (see the module docstring).

    :meth:`check` raises (and changes nothing); :meth:`accept` records a stamp that passed
    together with the rest of its message. A stamp may repeat the last one (the default: held
    samples of a latency or a dropout repeat their stamp, and every control-path message
    carries the stamp of its sensor sample); ``strict``: it must be newer.
    """

    def __init__(self, topic: str, max_gap_s: float = 1.0, strict: bool = False) -> None:
        self.topic = topic
        self.max_gap_s = float(max_gap_s)
        self.strict = strict
        self.last: float | None = None
        self._candidates: list[float] = []
        #: set by :meth:`check` when the stream was re-synchronised (for the node to log)
        self.resynced: str | None = None

    def _fits(self, t: float, last: float, strict: bool | None = None) -> bool:
        strict = self.strict if strict is None else strict
        newer = t > last if strict else t >= last
        return newer and t - last <= self.max_gap_s

    def check(self, t: float) -> None:
        self.resynced = None
        if self.last is None or self._fits(t, self.last):
            return
        c = self._candidates  # a new time base: samples that advance (strictly) from each other
        if c and self._fits(t, c[-1], True) and len(c) + 1 >= RESYNC_SAMPLES:
            self.resynced = (f"{self.topic}: time base moved from t = {self.last:.6f} s to "
                             f"t = {c[0]:.6f} s ({RESYNC_SAMPLES} consistent samples): "
                             "following it")
            return
        if not (c and self._fits(t, c[-1], True)):
            c.clear()
        c.append(t)
        how = (("not newer than" if self.strict else "older than") if t <= self.last
               else f"more than {self.max_gap_s:g} s after")
        raise InputError(f"{self.topic}.header.stamp = {t:.6f} s: {how} the last accepted "
                         f"{self.last:.6f} s")

    def accept(self, t: float) -> None:
        self.last = t
        self._candidates.clear()


def check_near(topic: str, t: float, clock: float | None, tol: float) -> None:
    """A stamp within ``tol`` [s] of the node's clock (the newest accepted stamp of the stream
    that drives it; no check before the first)."""
    if clock is not None and abs(t - clock) > tol:
        raise InputError(f"{topic}.header.stamp = {t:.6f} s: more than {tol:g} s from the "
                         f"node's clock t = {clock:.6f} s")
