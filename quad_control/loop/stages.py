"""What each node computes per message, as plain objects: the nodes wrap these, and the
in-process loop composes the same objects, so both paths compute the same numbers.

Timing model (lockstep and in-process alike):

- the simulator integrates at ``physics_rate_hz`` and hands the true state at every step to the
  :class:`SensorStage`, which samples the mo-cap and the IMU when they are due;
- the *control tick* is the IMU sampling grid (PX4-like: the rate loop runs on each gyro
  sample). At every tick the sensor stage hands out the latest delivered IMU sample and the
  latest delivered mo-cap sample (held: a sample is new when its stamp is new; a dropout or a
  slower mo-cap simply repeats the previous stamp). At t = 0 both sensors start from a noiseless
  sample of the initial state (the vehicle has been tracked on the pad before the run), so the
  chain has inputs from the first tick whatever the latency;
- :class:`CascadeStage` (estimator + position/attitude loops, every n-th tick) and
  :class:`RateStage` (rate loop, every tick) each produce one output per tick; the mixer turns
  the demand into rotor commands and q_X, which both controller stages feed to their slice of the
  anti-windup filter before the next tick.

Stamps are carried as integer nanoseconds on topics; :func:`canonical_time` applies the same
float -> ns -> float round trip in process, so the two paths see bit-identical times.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from quad_control.cascade import Cascade
from quad_control.estimation import Estimator, EstimatorParams
from quad_control.loop.closed_loop import AntiWindup
from quad_control.rate import RateController
from quad_control.validation import InputError, check_vector
from quad_sim.dynamics import State
from quad_sim.rotation import quat_from_yaw, yaw_from_quat
from quad_sim.sensors import (
    ImuMeasurement,
    ImuParams,
    MocapMeasurement,
    MocapParams,
    SensorSuite,
)


def to_ns(t: float) -> int:
    """Seconds -> integer nanoseconds (the stamp on topics)."""
    return round(t * 1e9)


def from_ns(ns: int) -> float:
    """Integer nanoseconds -> seconds."""
    return ns / 1e9


def canonical_time(t: float) -> float:
    """The time a stamp carries after a trip through a ROS message."""
    return from_ns(to_ns(t))


# ----------------------------------------------------------------------------- messages
@dataclass(frozen=True)
class ImuSample:
    """What /imu/data carries: stamp [s], gyro [rad/s] and specific force [m/s^2], body FLU."""

    stamp: float
    gyro: np.ndarray
    accel: np.ndarray


@dataclass(frozen=True)
class MocapSample:
    """What /mocap/pose carries: stamp [s], position [m] world ENU, quaternion (x, y, z, w)."""

    stamp: float
    position: np.ndarray
    quaternion: np.ndarray


@dataclass(frozen=True)
class CascadeCommand:
    """Cascade output of one tick: T_c^d [N] (with the AW v_y,T), omega^d [rad/s] body,
    R_p as quaternion, and the stamp of the IMU sample it was computed from."""

    stamp: float
    thrust: float
    rate_sp: np.ndarray
    attitude_sp: np.ndarray


@dataclass(frozen=True)
class Demand:
    """y_c = (T [N], tau [N m] (3)) of one tick, stamped with its IMU sample."""

    stamp: float
    values: np.ndarray


# ----------------------------------------------------------------------------- schedules
@dataclass
class SetpointSchedule:
    """Position [m] and yaw [rad] setpoints, each effective from its stamp [s] on."""

    times: list[float] = field(default_factory=list)
    entries: list[tuple[np.ndarray, float]] = field(default_factory=list)

    def add(self, stamp: float, position, quaternion) -> None:
        """Add a setpoint (as a pose: position + quaternion (x, y, z, w)); refuses non-finite or
        out-of-range values with the field and the bound, leaving the schedule unchanged."""
        p = check_vector("setpoint.position", position, 3, -1000.0, 1000.0)
        q = check_vector("setpoint.orientation", quaternion, 4, -1.0, 1.0)
        n = float(np.linalg.norm(q))
        if abs(n - 1.0) > 1e-3:
            raise InputError(f"setpoint.orientation: quaternion norm {n:.6g}, allowed 1 +- 1e-3")
        if not math.isfinite(stamp) or stamp < 0:
            raise InputError(f"setpoint.stamp: {stamp}, allowed >= 0")
        i = bisect.bisect_right(self.times, stamp)
        self.times.insert(i, stamp)
        self.entries.insert(i, (p, yaw_from_quat(q)))

    def at(self, t: float) -> tuple[np.ndarray, float] | None:
        i = bisect.bisect_right(self.times, t + 1e-12)
        return self.entries[i - 1] if i else None

    @classmethod
    def from_scenario(cls, scenario) -> SetpointSchedule:
        return cls.from_flat(setpoints_to_flat(scenario))

    @classmethod
    def from_flat(cls, flat) -> SetpointSchedule:
        """From the ``setpoints`` parameter: [t [s], x, y, z [m], yaw [deg]] per entry."""
        v = check_vector("setpoints", [] if flat is None else flat, None, -1e6, 1e6)
        if v.size % 5:
            raise InputError(f"setpoints: {v.size} numbers, need groups of 5 "
                             "(t [s], x, y, z [m], yaw [deg])")
        s = cls()
        for i in range(0, v.size, 5):
            s.add(canonical_time(v[i]), v[i + 1:i + 4], quat_from_yaw(math.radians(v[i + 4])))
        return s


def setpoints_to_flat(scenario) -> list[float]:
    """A scenario's setpoints as the cascade's ``setpoints`` parameter."""
    out: list[float] = []
    for sp in scenario.setpoints:
        out += [float(sp.t), *(float(x) for x in sp.position), math.degrees(sp.yaw)]
    return out


def disturbances_to_flat(scenario) -> list[float]:
    """A scenario's disturbance windows as the simulator's ``disturbances`` parameter:
    [t [s], fx, fy, fz [N] world, tx, ty, tz [N m] body] per change point."""
    out: list[float] = []
    cuts = sorted({d.t_start for d in scenario.disturbances}
                  | {d.t_end for d in scenario.disturbances})
    for c in cuts:
        f, tq = scenario.disturbance_at(c)
        out += [float(c), *(float(x) for x in f), *(float(x) for x in tq)]
    return out


@dataclass
class WrenchSchedule:
    """Disturbance wrench (force world [N], torque body [N m]) effective from each stamp on."""

    times: list[float] = field(default_factory=list)
    entries: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)

    def add(self, stamp: float, force, torque) -> None:
        f = check_vector("disturbance.force", force, 3, -1e4, 1e4)
        tq = check_vector("disturbance.torque", torque, 3, -1e3, 1e3)
        i = bisect.bisect_right(self.times, stamp)
        self.times.insert(i, stamp)
        self.entries.insert(i, (f, tq))

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        i = bisect.bisect_right(self.times, t + 1e-12)
        return self.entries[i - 1] if i else (np.zeros(3), np.zeros(3))

    @classmethod
    def from_scenario(cls, scenario) -> WrenchSchedule:
        """Windows [t_start, t_end) become (t_start, sum of active) change points."""
        return cls.from_flat(disturbances_to_flat(scenario))

    @classmethod
    def from_flat(cls, flat) -> WrenchSchedule:
        v = check_vector("disturbances", [] if flat is None else flat, None, -1e6, 1e6)
        if v.size % 7:
            raise InputError(f"disturbances: {v.size} numbers, need groups of 7 "
                             "(t [s], force xyz [N] world, torque xyz [N m] body)")
        s = cls()
        for i in range(0, v.size, 7):
            s.add(canonical_time(v[i]), v[i + 1:i + 4], v[i + 4:i + 7])
        return s


# ----------------------------------------------------------------------------- sensors
class SensorStage:
    """Sensor models on the truth stream; hands out the latest samples at each control tick."""

    def __init__(self, mocap: MocapParams, imu: ImuParams, physics_dt: float) -> None:
        if mocap.rate_hz > imu.rate_hz:
            raise InputError(f"mocap.rate_hz: {mocap.rate_hz} must not exceed imu.rate_hz "
                             f"{imu.rate_hz} (one mo-cap sample per control tick at most)")
        self.suite = SensorSuite(mocap, imu, physics_dt)
        self.physics_dt = physics_dt
        self._imu: ImuMeasurement | None = None
        self._mocap: MocapMeasurement | None = None

    def step(self, t: float, truth: Callable[[], tuple[State, np.ndarray]]) -> bool:
        """Physics step at ``t`` [s]: sample what is due (``truth()`` returns the true state and
        the specific force [m/s^2] body, and is only called then), deliver what is due; return
        True if ``t`` is a control tick."""
        tick = self.suite.imu.is_due(t)
        if self._imu is None or tick or self.suite.mocap.is_due(t):
            self._sample(t, *truth())
        out = self.suite.deliver(t)
        if out.imu:
            self._imu = out.imu[-1]
        if out.mocap:
            self._mocap = out.mocap[-1]
        return tick

    def _sample(self, t: float, state: State, specific_force: np.ndarray) -> None:
        if self._imu is None:  # pre-roll: noiseless sample of the initial state
            self._imu = ImuMeasurement(0.0, 0.0, 0, -1, state.angular_velocity.copy(),
                                       np.asarray(specific_force, float).copy())
            self._mocap = MocapMeasurement(0.0, 0.0, 0, -1, state.position.copy(),
                                           state.quaternion.copy(), state.velocity.copy())
        self.suite.sample(t, state, specific_force)

    def latest(self) -> tuple[ImuSample, MocapSample]:
        """The latest delivered IMU and mo-cap samples, as their topics carry them."""
        assert self._imu is not None and self._mocap is not None
        i, m = self._imu, self._mocap
        return (ImuSample(canonical_time(i.stamp), i.angular_velocity, i.linear_acceleration),
                MocapSample(canonical_time(m.stamp), m.position, m.quaternion))


# ----------------------------------------------------------------------------- controllers
class CascadeStage:
    """Estimator + position/attitude cascade + the v_x,pos / v_y,T slice of an AW filter.

    ``every`` is the number of control ticks per cascade sample (imu rate / cascade rate).
    """

    def __init__(self, cascade: Cascade, estimator: EstimatorParams, every: int = 1,
                 aw: AntiWindup | None = None,
                 setpoints: SetpointSchedule | None = None) -> None:
        self.cascade = cascade
        self.estimator = Estimator(estimator)
        self.every = every
        self.aw = aw
        self.setpoints = setpoints if setpoints is not None else SetpointSchedule()
        self._ticks = 0
        self._last_imu = -1.0
        self._last_mocap = -1.0
        self._hold: tuple[np.ndarray, float] | None = None
        self._cmd: CascadeCommand | None = None
        self._raw: tuple[float, np.ndarray, np.ndarray] | None = None
        self.estimate = None
        self.setpoint: tuple[np.ndarray, float] | None = None  # (position [m], yaw [rad]) in use

    def on_tick(self, imu: ImuSample, mocap: MocapSample) -> CascadeCommand:
        if mocap.stamp != self._last_mocap:
            self.estimator.correct_mocap(mocap.stamp, mocap.position, mocap.quaternion)
            self._last_mocap = mocap.stamp
        if imu.stamp != self._last_imu:
            self.estimator.predict_imu(imu.stamp, imu.gyro, imu.accel)
            self._last_imu = imu.stamp
        est = self.estimator.estimate
        self.estimate = est
        if self._ticks % self.every == 0:
            sp = self.setpoints.at(imu.stamp)
            if sp is None:  # no setpoint yet: hold where we are
                if self._hold is None:
                    self._hold = (est.position.copy(), yaw_from_quat(est.quaternion))
                sp = self._hold
            self.setpoint = sp
            out = self.cascade.update(est.position, est.velocity, est.quaternion, sp[0], sp[1])
            self._raw = (out.thrust, out.rate_sp, out.attitude_sp)
        self._ticks += 1
        assert self._raw is not None
        thrust = self._raw[0] + (float(self.aw.output()[0]) if self.aw is not None else 0.0)
        self._cmd = CascadeCommand(imu.stamp, thrust, self._raw[1], self._raw[2])
        return self._cmd

    def on_saturation(self, q_x: np.ndarray) -> None:
        """q_X of the tick just computed: advance the AW filter, inject v_x,pos."""
        if self.aw is not None:
            vx_pos, _ = self.aw.update(q_x)
            rotate = getattr(self.aw, "heading_to_world", None)
            if rotate is not None and self.estimate is not None:  # heading frame -> world
                vx_pos = rotate(vx_pos, yaw_from_quat(self.estimate.quaternion))
            self.cascade.inject(vx_pos)


class RateStage:
    """Rate controller + the v_x,att / v_y,tau slice of an AW filter."""

    def __init__(self, controller: RateController, aw: AntiWindup | None = None) -> None:
        self.controller = controller
        self.aw = aw

    def on_tick(self, imu: ImuSample, cmd: CascadeCommand) -> Demand:
        tau = self.controller.update(cmd.rate_sp, imu.gyro)
        if self.aw is not None:
            tau = tau + self.aw.output()[1:4]
        return Demand(imu.stamp, np.array([cmd.thrust, tau[0], tau[1], tau[2]]))

    def on_saturation(self, q_x: np.ndarray) -> None:
        if self.aw is not None:
            _, vx_att = self.aw.update(q_x)
            self.controller.inject(vx_att)
