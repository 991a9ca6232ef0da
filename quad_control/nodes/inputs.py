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
accepted one (or equal, for mo-cap, whose held samples repeat their stamp) and one message may
move the accepted clock ahead by at most its lead (:data:`~quad_control.limits.LEAD_S`, 0.1 s;
streams anchored to the node's clock by their check: ``max_gap_s``). A larger step ahead, a
gap of more than ``max_gap_s`` or a moved time base (a restarted simulator) is followed after
:data:`RESYNC_SAMPLES` consecutive refused samples with distinct stamps that follow each other
(held repeats neither count nor break the chain); repeated copies of one bad stamp never
move it, and a real stream re-takes its gate the same way after a stray message.
Every bound is :mod:`quad_control.limits`', shared with the producers, which saturate to it.
"""

from __future__ import annotations

import math

import numpy as np

from quad_control.limits import LEAD_S, LIMITS, MAX_GAP_S, QUAT_NORM_TOL, Limits
from quad_control.limits import wrench_bounds as wrench_bounds  # (re-exported)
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


#: Consecutive mutually consistent samples (distinct stamps) after which a stream's new time
#: base, or a step ahead larger than its gate's lead, is taken.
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


def check_quat(topic: str, name: str, q, tol: float = QUAT_NORM_TOL) -> np.ndarray:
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


def clock_lead(period_s: float) -> float:
    """The lead [s] of a node's clock stream whose samples come every ``period_s`` [s]:
    :data:`~quad_control.limits.LEAD_S`, or two periods of a slower stream."""
    return max(LEAD_S, 2.0 * float(period_s))


def check_estimator_input(stream: str, msg, imu_clock: float | None, ahead_s: float = LEAD_S):
    """The checked sample of an estimator input (``stream`` ``imu``: :func:`check_imu`, else
    :func:`check_mocap`); a mo-cap stamp may not lie more than ``ahead_s`` [s] (the node's
    :func:`clock_lead`) ahead of ``imu_clock``, the newest accepted IMU stamp [s] (the node's
    clock; None before the first)."""
    if stream == "imu":
        return check_imu(msg)
    s = check_mocap(msg)
    if imu_clock is not None and s.stamp - imu_clock > ahead_s:
        raise InputError(f"/mocap/pose.header.stamp = {s.stamp:.6f} s: more than {ahead_s:g} s "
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

    One message moves the accepted clock ahead by at most ``lead_s`` [s] (default
    :data:`~quad_control.limits.LEAD_S`; a stream whose check anchors it to the node's clock,
    such as the mo-cap, passes ``max_gap_s``). A stamp further ahead, or older than the last
    accepted one, is refused; it is taken only when :data:`RESYNC_SAMPLES` consecutive refused
    samples with distinct stamps follow each other (each at most ``lead_s`` after the
    previous; repeats of a stamp neither count nor break the chain on a non-strict gate).
    So one message cannot move the clock far ahead and lock out the real stream, a real
    stream that continues consistently re-takes the gate after a message that did get
    through, and a stream whose time base really moved (a restarted simulator, a gap
    longer than ``max_gap_s``, a stretch of skipped samples) is followed after
    :data:`RESYNC_SAMPLES` samples, held samples included.
    """

    def __init__(self, topic: str, max_gap_s: float = MAX_GAP_S, strict: bool = False,
                 lead_s: float | None = None) -> None:
        self.topic = topic
        self.max_gap_s = float(max_gap_s)
        self.lead_s = min(float(LEAD_S if lead_s is None else lead_s), self.max_gap_s)
        self.strict = strict
        self.last: float | None = None
        #: the chain of refused samples that follow each other: (first, newest stamp [s],
        #: distinct stamps), or None
        self._chain: tuple[float, float, int] | None = None
        #: set by :meth:`check` when the stream was re-synchronised (for the node to log)
        self.resynced: str | None = None

    def _follows(self, t: float, last: float) -> bool:
        newer = t > last if self.strict else t >= last
        return newer and t - last <= self.lead_s

    def check(self, t: float) -> None:
        self.resynced = None
        if self.last is None or self._follows(t, self.last):
            return
        c = self._chain
        if c is not None and self._follows(t, c[1]):
            n = c[2] + (t != c[1])
            if n >= RESYNC_SAMPLES:
                self.resynced = (f"{self.topic}: time base moved from t = {self.last:.6f} s to "
                                 f"t = {c[0]:.6f} s ({RESYNC_SAMPLES} consistent samples): "
                                 "following it")
                return
            self._chain = (c[0], t, n)
        else:
            self._chain = (t, t, 1)
        if t <= self.last:
            how = "not newer than" if self.strict and t == self.last else "older than"
        elif t - self.last > self.max_gap_s:
            how = f"more than {self.max_gap_s:g} s after"
        else:
            how = f"more than {self.lead_s:g} s (one message's lead) after"
        raise InputError(f"{self.topic}.header.stamp = {t:.6f} s: {how} the last accepted "
                         f"{self.last:.6f} s")

    def accept(self, t: float) -> None:
        self.last = t
        self._chain = None


def take(check, gate: StampGate | None = None, stamp=lambda s: s.stamp):
    """The sample ``check()`` returns (a check of one message), after ``gate`` took its stamp
    ``stamp(sample)``: what every node does with a message before its core sees it. Raises
    InputError (nothing changed) when the check or the gate refuses it; ``gate.resynced``
    then says whether the gate followed a moved stream."""
    sample = check()
    if gate is not None:
        t = stamp(sample)
        gate.check(t)
        gate.accept(t)
    return sample


def check_near(topic: str, t: float, clock: float | None, ahead_s: float = LEAD_S,
               behind_s: float = MAX_GAP_S) -> None:
    """A stamp at most ``ahead_s`` [s] ahead of the node's clock and at most ``behind_s``
    behind it (the clock: the newest accepted stamp of the stream that drives the node; no
    check before the first)."""
    if clock is None:
        return
    if t - clock > ahead_s:
        raise InputError(f"{topic}.header.stamp = {t:.6f} s: more than {ahead_s:g} s ahead of "
                         f"the node's clock t = {clock:.6f} s")
    if clock - t > behind_s:
        raise InputError(f"{topic}.header.stamp = {t:.6f} s: more than {behind_s:g} s behind "
                         f"the node's clock t = {clock:.6f} s")
