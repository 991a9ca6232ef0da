"""What each node computes per message, as plain objects: the nodes wrap these, and the
in-process loop composes the same objects, so both paths compute the same numbers.

Timing model (lockstep and in-process alike):

- the simulator integrates at ``physics_rate_hz`` and hands the true state at every truth
  sample to the :class:`SensorStage`, which samples the mo-cap and the IMU when they are due
  (two independent streams: the IMU from ``/sim/imu``, the mo-cap from ``/sim/odom``);
- the *control tick* is the IMU sampling grid (PX4-like: the rate loop runs on each gyro
  sample). At every tick the sensor stage hands out the latest delivered IMU sample and the
  latest delivered mo-cap sample (held: a sample is new when its stamp is new; a dropout or a
  slower mo-cap simply repeats the previous stamp). At t = 0 both sensors start from a noiseless
  sample of the initial state (the vehicle has been tracked on the pad before the run), so the
  chain has inputs from the first tick whatever the latency;
- :class:`CascadeStage` (estimator every tick, position/attitude loops every n-th tick: its
  output is held in between, so the cascade node publishes it only on those ticks and the rate
  node holds it) and :class:`RateStage` (rate loop, every tick) each produce one output per
  tick; the mixer turns the demand into rotor commands and q_X, which both controller stages
  feed to their slice of the anti-windup filter before the next tick.

Stamps are carried as integer nanoseconds on topics; :func:`canonical_time` applies the same
float -> ns -> float round trip in process, so the two paths see bit-identical times.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

import numpy as np

from quad_control.attitude_altitude.base import (
    AttAltEstimate,
    AttAltReference,
    AttitudeAltitudeController,
)
from quad_control.cascade import Cascade
from quad_control.estimation import Estimator, EstimatorParams
from quad_control.failsafe import MocapFailsafe
from quad_control.interfaces import YC_AXES, AntiWindup, RateController
from quad_control.land import FlightManager
from quad_control.limits import LIMITS, QUAT_NORM_TOL, clamp, clamp_vec, clamp_wrench
from quad_sim.airframe import Airframe
from quad_sim.dynamics import QuadrotorDynamics, State
from quad_sim.ground import GroundParams
from quad_sim.rotation import euler_from_quat, quat_from_euler, quat_from_yaw, yaw_from_quat
from quad_sim.sensors import (
    ImuMeasurement,
    ImuParams,
    MocapMeasurement,
    MocapParams,
    SensorSuite,
)
from quad_sim.validation import InputError, check_vector


def _finite(x) -> bool:
    """Whether every entry of ``x`` (a float or an array) is finite (``np.isfinite(x).all()``,
    cheaper for the small float arrays of the hot loop)."""
    if type(x) is float:
        return math.isfinite(x)
    if type(x) is np.ndarray and x.dtype == np.float64:
        return all(map(math.isfinite, x.tolist())) if x.ndim == 1 else bool(np.isfinite(x).all())
    return bool(np.isfinite(x).all())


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
    """The wrench demand of one tick, stamped with its IMU sample: ``wrench`` (6,) =
    (f_x, f_y, f_z [N], tau (3) [N m]) in body axes; paper 000's y_c is ``wrench[2:6]``."""

    stamp: float
    wrench: np.ndarray

    @property
    def y_c(self) -> np.ndarray:
        """(T [N], tau_x, tau_y, tau_z [N m])."""
        return self.wrench[2:6]


# ----------------------------------------------------------------------------- schedules
#: Entries a schedule holds at most (the one in force and those still to come); more are
#: refused (a flood of future-stamped messages must not grow the node's memory for ever).
SCHEDULE_MAX_ENTRIES = 100_000


def flat_groups(name: str, flat, n: int, layout: str) -> list[np.ndarray]:
    """A schedule parameter (a flat float array, ``n`` numbers per entry, laid out as
    ``layout``) as its entries; refused (InputError naming ``name``) when not finite, beyond
    +-1e6 or not a whole number of entries."""
    v = check_vector(name, [] if flat is None else flat, None, -1e6, 1e6)
    if v.size % n:
        raise InputError(f"{name}: {v.size} numbers, need groups of {n} ({layout})")
    return [v[i:i + n] for i in range(0, v.size, n)]


@dataclass
class _Schedule:
    """Entries ordered by stamp [s]; the entry in force at ``t`` is the last one with
    stamp <= t (+ 1e-12 s). Equal stamps: the one added last wins.

    Pruning: ``now`` is the newest time :meth:`_index` was asked for (the tick time of the
    loop). An entry whose successor's stamp is <= ``now`` can never be in force again and is
    dropped (``pruned`` counts them), so the schedule holds the entry in force plus those still
    to come, at most :data:`SCHEDULE_MAX_ENTRIES`. Late arrival (stamp <= ``now``): an entry
    newer than the one in force takes effect at once; one older than it is superseded on
    arrival, not stored (:meth:`_insert` returns False). Queries are in non-decreasing time in
    both loops; a query older than ``now`` is answered from the entries kept (before the oldest
    kept stamp: the oldest kept entry, if anything was pruned)."""

    times: list[float] = field(default_factory=list)
    entries: list = field(default_factory=list)
    now: float = -math.inf
    pruned: int = 0

    def _insert(self, name: str, stamp: float, entry) -> bool:
        if not math.isfinite(stamp) or stamp < 0:
            raise InputError(f"{name}.stamp: {stamp}, allowed a finite time >= 0 s")
        i = bisect.bisect_right(self.times, stamp)
        if i < len(self.times) and self.times[i] <= self.now + 1e-12:
            return False  # a newer entry is already in force at `now`: superseded
        if len(self.times) >= SCHEDULE_MAX_ENTRIES:
            raise InputError(f"{name}: {len(self.times)} entries held (in force and to come), "
                             f"allowed at most {SCHEDULE_MAX_ENTRIES}")
        self.times.insert(i, stamp)
        self.entries.insert(i, entry)
        return True

    def _index(self, t: float) -> int:
        """Index + 1 of the entry in force at ``t`` (0: none); prunes the past (see above)."""
        i = bisect.bisect_right(self.times, t + 1e-12)
        if t >= self.now:
            self.now = t
            if i > 1:  # entries 0 .. i-2 are followed by one with stamp <= now
                del self.times[:i - 1], self.entries[:i - 1]
                self.pruned += i - 1
                i = 1
        elif i == 0 and self.pruned:
            i = 1
        return i


@dataclass
class SetpointSchedule(_Schedule):
    """Position [m] and yaw [rad] setpoints, each effective from its stamp [s] on (world ENU).

    Refused (:class:`InputError` naming the field and the bound, the schedule unchanged): a
    non-finite value, a position beyond +-1000 m, a quaternion component beyond +-1 or a norm
    not within 1 +- 1e-3, a stamp not finite or negative. Past entries are pruned (see
    :class:`_Schedule`)."""

    entries: list[tuple[np.ndarray, float]] = field(default_factory=list)

    def add(self, stamp: float, position, quaternion) -> bool:
        """Add a setpoint (as a pose: position + quaternion (x, y, z, w)); refuses non-finite or
        out-of-range values with the field and the bound, leaving the schedule unchanged.
        Returns False when it is superseded on arrival (stamp older than the setpoint in force
        at the newest tick; not stored)."""
        pmax = LIMITS.position_max
        p = check_vector("setpoint.position", position, 3, -pmax, pmax)
        q = check_vector("setpoint.orientation", quaternion, 4, -1.0, 1.0)
        n = float(np.linalg.norm(q))
        if abs(n - 1.0) > QUAT_NORM_TOL:
            raise InputError(f"setpoint.orientation: quaternion norm {n:.6g}, allowed 1 +- "
                             f"{QUAT_NORM_TOL:g}")
        return self._insert("setpoint", stamp, (p, yaw_from_quat(q)))

    def at(self, t: float) -> tuple[np.ndarray, float] | None:
        i = self._index(t)
        return self.entries[i - 1] if i else None

    @classmethod
    def from_scenario(cls, scenario) -> SetpointSchedule:
        return cls.from_flat(setpoints_to_flat(scenario))

    @classmethod
    def from_flat(cls, flat) -> SetpointSchedule:
        """From the ``setpoints`` parameter: [t [s], x, y, z [m], yaw [deg]] per entry."""
        s = cls()
        for r in flat_groups("setpoints", flat, 5, "t [s], x, y, z [m], yaw [deg]"):
            s.add(canonical_time(r[0]), r[1:4], quat_from_yaw(math.radians(r[4])))
        return s


def setpoints_to_flat(scenario) -> list[float]:
    """A scenario's setpoints as the cascade's ``setpoints`` parameter."""
    out: list[float] = []
    for sp in scenario.setpoints:
        out += [float(sp.t), *(float(x) for x in sp.position), math.degrees(sp.yaw)]
    return out


def references_to_flat(scenario) -> list[float]:
    """A scenario's attitude/altitude references as the ``attitude_altitude_controller``'s
    ``references`` parameter: [t [s], roll, pitch, yaw [deg], z [m]] per entry."""
    out: list[float] = []
    for r in scenario.references:
        out += [float(r.t), *(float(x) for x in r.attitude_deg), float(r.altitude)]
    return out


def events_to_flat(scenario) -> list[float]:
    """The ``arming.events`` parameter of a scenario's events: [t [s], code] per entry
    (codes: quad_control.land.ACTIONS; 1 arm, 0 disarm, 2 land)."""
    codes = {"disarm": 0.0, "arm": 1.0, "land": 2.0}
    return [x for t, a in getattr(scenario, "events", ()) for x in (float(t), codes[a])]


def disturbances_to_flat(scenario) -> list[float]:
    """A scenario's disturbance windows as the simulator's ``disturbances`` parameter:
    [t [s], fx, fy, fz [N] world, tx, ty, tz [N m] body] per change point."""
    out: list[float] = []
    windows = scenario.all_disturbances
    cuts = sorted({d.t_start for d in windows} | {d.t_end for d in windows})
    for c in cuts:
        f, tq = scenario.disturbance_at(c)
        out += [float(c), *(float(x) for x in f), *(float(x) for x in tq)]
    return out


@dataclass
class WrenchSchedule(_Schedule):
    """Disturbance wrench (force world [N], torque body [N m]) effective from each stamp on.

    Refused (:class:`InputError` naming the field and the bound, the schedule unchanged): a
    non-finite value, a force component beyond +-1e4 N, a torque component beyond +-1e3 N m, a
    stamp not finite or negative. Past entries are pruned (see :class:`_Schedule`)."""

    entries: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)

    def add(self, stamp: float, force, torque) -> bool:
        """Add a change point; returns False when it is superseded on arrival (not stored)."""
        f = check_vector("disturbance.force", force, 3, -1e4, 1e4)
        tq = check_vector("disturbance.torque", torque, 3, -1e3, 1e3)
        return self._insert("disturbance", stamp, (f, tq))

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        i = self._index(t)
        return self.entries[i - 1] if i else (np.zeros(3), np.zeros(3))

    @classmethod
    def from_scenario(cls, scenario) -> WrenchSchedule:
        """Windows [t_start, t_end) become (t_start, sum of active) change points."""
        return cls.from_flat(disturbances_to_flat(scenario))

    @classmethod
    def from_flat(cls, flat) -> WrenchSchedule:
        s = cls()
        for r in flat_groups("disturbances", flat, 7,
                             "t [s], force xyz [N] world, torque xyz [N m] body"):
            s.add(canonical_time(r[0]), r[1:4], r[4:7])
        return s


# ----------------------------------------------------------------------------- plant
@dataclass(frozen=True)
class TruthSample:
    """The truth of one physics step that is a control tick and/or a truth instant: time [s],
    state, and at a tick the body rate's companion, the specific force [m/s^2] (body)."""

    t: float
    state: State
    tick: bool
    truth: bool
    specific_force: np.ndarray | None

    def bounded(self) -> TruthSample:
        """The truth as the simulator publishes it to the sensors (``/sim/odom``,
        ``/sim/imu``): saturated to what the sensor emulator accepts (:data:`quad_control.
        limits.LIMITS`' ``truth_*`` bounds: position per axis, the speed, the body rate per
        axis, the specific force per axis); ``self`` when within them."""
        s, lim = self.state, LIMITS
        pos = clamp_vec(s.position, lim.truth_position_max)
        w = clamp_vec(s.angular_velocity, lim.truth_gyro_max)
        speed = math.sqrt(s.velocity.dot(s.velocity))
        vel = (s.velocity if not speed > lim.truth_position_max
               else s.velocity * (lim.truth_position_max / speed))
        sf = (self.specific_force if self.specific_force is None
              else clamp_vec(self.specific_force, lim.truth_accel_max))
        if pos is s.position and w is s.angular_velocity and vel is s.velocity \
                and sf is self.specific_force:
            return self
        return TruthSample(self.t, State(pos, vel, s.quaternion, w), self.tick, self.truth, sf)


class PlantStage:
    """The simulator's stepping schedule: what ``dynamics_sim`` runs, and the in-process loop.

    Physics at ``1 / physics_dt``; a control tick every ``n_tick`` steps (the motor command is
    applied there and held over the tick); truth instants (``/sim/odom``, ``/clock``) every
    ``n_truth`` steps. :meth:`sample` is the truth of the current step; :meth:`advance_tick`
    steps one tick (the disturbance schedule applied before every step) and hands the truth of
    every tick or truth instant it passes to ``on_truth``, in time order.
    """

    def __init__(self, airframe: Airframe, physics_dt: float, n_tick: int, n_truth: int,
                 initial: State, disturbances: WrenchSchedule | None = None,
                 ground: GroundParams | None = None, start_landed: bool = False) -> None:
        motors = None
        if ground is not None and start_landed:  # at rest on the feet, motors off
            plant = airframe.plant_model()
            rest = ground.height_m - float(plant.feet[:, 2].min()) - ground.static_deflection_m
            initial = State(np.array([initial.position[0], initial.position[1], rest]),
                            np.zeros(3), initial.quaternion, np.zeros(3))
            motors = np.zeros(airframe.n_rotors)
        self.dyn = QuadrotorDynamics(airframe, physics_dt, initial, motor_thrusts=motors,
                                     ground=ground)
        #: the ground's events already handed out by :meth:`new_events`
        self._events_seen = 0
        #: stop at a crash (``ground.stop_at_crash``): :attr:`crashed` ends the run
        self.stop_at_crash = False
        self.n_tick = n_tick
        self.n_truth = n_truth
        self.disturbances = disturbances if disturbances is not None else WrenchSchedule()

    @property
    def time(self) -> float:
        """Simulated time [s] (``steps * physics_dt``)."""
        return self.dyn.time

    @property
    def ticks(self) -> int:
        """Control ticks completed."""
        return self.dyn.steps // self.n_tick

    def sample(self) -> TruthSample | None:
        """Truth of the current step if it is a tick or a truth instant, else None."""
        k = self.dyn.steps
        tick, truth = k % self.n_tick == 0, k % self.n_truth == 0
        if not (tick or truth):
            return None
        return TruthSample(self.dyn.time, self.dyn.state, tick, truth,
                           self.dyn.linear_acceleration_body() if tick else None)

    def new_events(self) -> list:
        """The ground's :class:`~quad_sim.ground.ContactEvent` since the last call."""
        g = self.dyn.ground
        if g is None or len(g.events) == self._events_seen:
            return []
        out = g.events[self._events_seen:]
        self._events_seen = len(g.events)
        return out

    @property
    def crashed(self) -> bool:
        """A crash happened and ``stop_at_crash`` is set (the run ends)."""
        g = self.dyn.ground
        return self.stop_at_crash and g is not None and g.crashed

    def apply(self, controls: np.ndarray) -> None:
        """The command of this tick (rotor thrusts [N], then servo angles [rad]), held."""
        self.dyn.set_actuator_commands(controls)

    def advance_tick(self, on_truth) -> None:
        """One control tick of physics; ``on_truth(sample)`` at every tick / truth instant."""
        dyn, sched = self.dyn, self.disturbances
        for _ in range(self.n_tick):
            if sched.times:
                dyn.set_disturbance(*sched.at(dyn.time))
            dyn.step()
            s = self.sample()
            if s is not None:
                on_truth(s)


# ----------------------------------------------------------------------------- mixer
class MixerStage:
    """The mixer node's core: one allocation per demand (any :class:`~quad_control.
    interfaces.Mixer`), with q_X saturated to the wrench ``bounds`` (force [N], torque [N m])
    that the controllers accept (:func:`quad_control.limits.wrench_bounds`); every other
    attribute is the mixer's."""

    def __init__(self, mixer, bounds: tuple[float, float]) -> None:
        self.mixer = mixer
        self.bounds = bounds

    def allocate(self, demand: np.ndarray, actuator_state: np.ndarray | None = None):
        a = self.mixer.allocate(demand, actuator_state)
        q = clamp_wrench(a.q_x, *self.bounds)
        if q is not a.q_x:
            a.q_x = q
        return a

    def __getattr__(self, name: str):
        return getattr(self.__dict__["mixer"], name)


# ----------------------------------------------------------------------------- sensors
class SensorStage:
    """Sensor models on the truth stream, as two independent streams: the IMU from the true
    body rate and specific force (``/sim/imu``), the mo-cap from the true pose (``/sim/odom``).

    Every control tick (the IMU grid) gets exactly one IMU message and one mo-cap message, the
    latest sample delivered at that tick (held: a dropout or a slower mo-cap repeats the
    previous stamp). :meth:`imu_step` returns the tick's IMU message at the tick.
    :meth:`mocap_step` returns the mo-cap message of every tick whose content is already fixed:
    with ``mocap_ahead`` (lockstep), a mo-cap latency of L physics steps fixes the message of
    every tick up to L steps after the newest truth sample (no sample taken later can be
    delivered by then), so it leaves L steps *before* its tick and the cascade never waits for
    it; without (``sync: latest``, realtime) only ticks up to the truth sample itself. Either
    way the n-th mo-cap message is that of the n-th tick, so pairing the n-th of each stream
    gives the same numbers.

    The samples are saturated to what the controllers accept (:data:`quad_control.limits.
    LIMITS`): gyro and accelerometer at their full scale, as a real IMU saturates, the mo-cap
    position within the plausible volume.
    """

    def __init__(self, mocap: MocapParams, imu: ImuParams, physics_dt: float,
                 mocap_ahead: bool = True) -> None:
        if mocap.rate_hz > imu.rate_hz:
            raise InputError(f"mocap.rate_hz: {mocap.rate_hz} must not exceed imu.rate_hz "
                             f"{imu.rate_hz} (one mo-cap sample per control tick at most)")
        self.suite = SensorSuite(mocap, imu, physics_dt)
        self.physics_dt = physics_dt
        self.mocap_ahead = mocap_ahead
        self._imu: ImuMeasurement | None = None
        self._mocap: MocapMeasurement | None = None
        self._mocap_tick = 0  # physics step of the next tick whose mo-cap message is owed

    def imu_step(self, t: float, angular_velocity: np.ndarray,
                 specific_force: np.ndarray) -> ImuSample | None:
        """Truth sample at ``t`` [s] (body rate [rad/s], specific force [m/s^2], body FLU):
        sample the IMU if due, deliver what is due; at a control tick return the latest
        delivered IMU sample as ``/imu/data`` carries it, else None. The first call is the
        pre-roll: a noiseless sample of the initial state (the vehicle was tracked on the pad
        before the run), so the chain has an input from the first tick whatever the latency."""
        m = self.suite.imu
        if self._imu is None:
            self._imu = ImuMeasurement(0.0, 0.0, 0, -1, np.array(angular_velocity, float),
                                       np.array(specific_force, float))
        tick = m.is_due(t)
        if tick:
            m.sample(t, angular_velocity, specific_force)
        out = m.deliver(t)
        if out:
            self._imu = out[-1]
        if not tick:
            return None
        i = self._imu
        # saturated at the sensors' full scale, what the controllers accept
        return ImuSample(canonical_time(i.stamp), clamp_vec(i.angular_velocity, LIMITS.gyro_max),
                         clamp_vec(i.linear_acceleration, LIMITS.accel_max))

    def mocap_step(self, t: float, state: State) -> list[MocapSample]:
        """Truth sample at ``t`` [s] (position, attitude, velocity): sample the mo-cap if due;
        return, oldest first, the ``/mocap/pose`` message of every control tick now fixed
        (see the class docstring). The first call is the pre-roll, as in :meth:`imu_step`."""
        m = self.suite.mocap
        if self._mocap is None:
            self._mocap = MocapMeasurement(0.0, 0.0, 0, -1, state.position.copy(),
                                           state.quaternion.copy(), state.velocity.copy())
        if m.is_due(t):
            m.sample(t, state)
        horizon = m.to_step(t) + (m.latency_steps if self.mocap_ahead else 0)
        period = self.suite.imu.period_steps
        out: list[MocapSample] = []
        while self._mocap_tick <= horizon:
            got = m.deliver(self._mocap_tick * self.physics_dt)
            if got:
                self._mocap = got[-1]
            s = self._mocap
            # (within the plausible volume the controllers accept)
            out.append(MocapSample(canonical_time(s.stamp),
                                   clamp_vec(s.position, LIMITS.position_max), s.quaternion))
            self._mocap_tick += period
        return out


# ----------------------------------------------------------------------------- controllers
class CascadeStage:
    """Estimator + position/attitude cascade + the v_x,pos / v_y,T slice of an AW filter.

    ``every`` is the number of control ticks per cascade sample (imu rate / cascade rate).
    ``thrust_max`` [N]: the rate loop's bound of T_c^d (the force bound of
    :func:`quad_control.limits.wrench_bounds`); the command is saturated to T_c^d in
    [0, thrust_max] and omega^d within +-``LIMITS.rate_sp_max``, what the rate loop accepts
    (None: not saturated).
    """

    def __init__(self, cascade: Cascade, estimator: EstimatorParams, every: int = 1,
                 aw: AntiWindup | None = None,
                 setpoints: SetpointSchedule | None = None,
                 failsafe: MocapFailsafe | None = None,
                 flight: FlightManager | None = None,
                 thrust_max: float | None = None) -> None:
        self.cascade = cascade
        #: arming, take-off, landing and the land detector (None: no ground, always flying)
        self.flight = flight
        self.thrust_max = thrust_max
        #: the mo-cap-lost failsafe (None: never); :attr:`failsafe_active` while it acts
        self.failsafe = failsafe
        self.failsafe_active = False
        #: mo-cap age [s] at the last tick (IMU stamp minus the newest mo-cap stamp)
        self.mocap_age = 0.0
        #: why the states were last reset because they were not finite, and how often
        self.reset_reason = ""
        self.resets = 0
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
        #: True when the last :meth:`on_tick` ran the position/attitude loops (every n-th
        #: tick); otherwise its command is the held one of the last such tick
        self.updated = False

    def on_tick(self, imu: ImuSample, mocap: MocapSample) -> CascadeCommand:
        if mocap.stamp != self._last_mocap:
            self.estimator.correct_mocap(mocap.stamp, mocap.position, mocap.quaternion)
            self._last_mocap = mocap.stamp
        if imu.stamp != self._last_imu:
            self.estimator.predict_imu(imu.stamp, imu.gyro, imu.accel)
            self._last_imu = imu.stamp
        est = self.estimator.estimate
        self.estimate = est
        self.updated = self._ticks % self.every == 0
        self.mocap_age = imu.stamp - self._last_mocap
        fs = self.failsafe
        lost = fs is not None and fs.mocap_timeout_s > 0 and self.mocap_age > fs.mocap_timeout_s
        if lost != self.failsafe_active:
            self.failsafe_active = lost
            self._hold = None  # position control resumes where the vehicle is now
        if self.updated and self.flight is not None:
            self._flight_tick(imu, est, lost)
        elif self.updated and lost:
            assert fs is not None
            yaw = yaw_from_quat(est.quaternion)
            self.setpoint = None
            out = self.cascade.descend(est.velocity, est.quaternion, fs.descend_speed, yaw)
            self._raw = (out.thrust, out.rate_sp, out.attitude_sp)
        elif self.updated:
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
        if not (_finite(self._raw[0]) and _finite(self._raw[1])
                and _finite(self.cascade.state)):
            self._reset(f"cascade output {self._raw[0]}, {np.asarray(self._raw[1]).tolist()} "
                        "or state not finite")
            self._raw = (self.cascade.position.mass * self.cascade.position.gravity,
                         np.zeros(3), self._raw[2] if np.isfinite(self._raw[2]).all()
                         else np.array([0.0, 0.0, 0.0, 1.0]))
        thrust = self._raw[0] + (float(self.aw.output()[0]) if self.aw is not None else 0.0)
        if self.flight is not None and self._motors_off:
            thrust = 0.0  # motors off: exactly 0, whatever the AW correction
        rate_sp = self._raw[1]
        if self.thrust_max is not None:  # what the rate loop accepts (one bound, shared)
            thrust = clamp(thrust, 0.0, self.thrust_max)
            rate_sp = clamp_vec(rate_sp, LIMITS.rate_sp_max)
        self._cmd = CascadeCommand(imu.stamp, thrust, rate_sp, self._raw[2])
        return self._cmd

    _motors_off = False

    def _flight_tick(self, imu: ImuSample, est, lost: bool) -> None:
        """A cascade sample under the :class:`~quad_control.land.FlightManager`: motors off
        (disarmed, idle, maybe landed: thrust 0, the loops not updated, so their integrators
        hold), the setpoint, a landing descent, or the mo-cap-lost descent, with the ground
        contact's thrust ramp."""
        fm = self.flight
        assert fm is not None
        yaw = yaw_from_quat(est.quaternion)
        sp = self.setpoints.at(imu.stamp)
        if sp is None:  # no setpoint yet: hold where we are
            if self._hold is None:
                self._hold = (est.position.copy(), yaw)
            sp = self._hold
        d = fm.update(imu.stamp, est.position, est.velocity, yaw, imu.gyro, sp, lost)
        if d.reset:
            self.cascade.reset()
        self._motors_off = d.motors_off
        if d.motors_off:
            self.setpoint = None if lost else sp
            self._raw = (0.0, np.zeros(3), quat_from_yaw(yaw))
            fm.commanded(0.0)
            return
        if lost:
            self.setpoint = None
            out = self.cascade.descend(est.velocity, est.quaternion,
                                       self.failsafe.descend_speed, yaw)
        else:
            self.setpoint = d.setpoint
            out = self.cascade.update(est.position, est.velocity, est.quaternion,
                                      d.setpoint[0], d.setpoint[1])
        thrust = out.thrust if d.thrust_cap is None else min(out.thrust, d.thrust_cap)
        self._raw = (thrust, out.rate_sp, out.attitude_sp)
        fm.commanded(thrust)

    def _reset(self, why: str) -> None:
        self.cascade.reset()
        if self.aw is not None:
            self.aw.reset()
        self.resets += 1
        self.reset_reason = why

    def on_saturation(self, q_x: np.ndarray) -> None:
        """q_X (6,) of the tick just computed: advance the AW filter, inject v_x,pos."""
        if self.aw is not None:
            vx_pos, _ = self.aw.update(np.asarray(q_x)[list(YC_AXES)])
            if not (np.isfinite(vx_pos).all() and np.isfinite(self.aw.output()).all()):
                self._reset(f"anti-windup correction v_x,pos {np.asarray(vx_pos).tolist()} "
                            "not finite")
                return
            rotate = getattr(self.aw, "heading_to_world", None)
            if rotate is not None and self.estimate is not None:  # heading frame -> world
                vx_pos = rotate(vx_pos, yaw_from_quat(self.estimate.quaternion))
            self.cascade.inject(vx_pos)


def elapsed_periods(stamp: float, last: float | None, ts: float) -> float:
    """The time [s] the controller should integrate over: a whole number (>= 1) of its
    sample time ``ts`` since the sample stamped ``last`` (exactly ``ts`` without a skipped
    tick, whatever the nanosecond rounding of the stamps; ``ts`` for the first sample)."""
    if last is None:
        return ts
    return ts * max(1, round((stamp - last) / ts))


class RateStage:
    """Rate controller + the v_x,att / v_y,tau slice of an AW filter.

    ``excitation`` (:class:`quad_control.ident.multisine.Excitation`, None: off): its value
    at the IMU stamp is added to omega^d (paper 001's r2); :attr:`excitation_value` holds the
    value of the last tick (what the node publishes on ``/ident/excitation``). ``bounds``
    (force [N], torque [N m]): the mixer's bounds of a demand
    (:func:`quad_control.limits.wrench_bounds`), to which the demand is saturated (None:
    not saturated)."""

    def __init__(self, controller: RateController, aw: AntiWindup | None = None,
                 excitation=None, idle_at_zero_thrust: bool = False,
                 bounds: tuple[float, float] | None = None) -> None:
        self.controller = controller
        #: with a ground (``ground.enabled``): a thrust setpoint of exactly 0 means motors off
        #: (disarmed or landed): a zero demand, the controller not updated (integrators held)
        self.idle_at_zero_thrust = idle_at_zero_thrust
        self.bounds = bounds
        self.aw = aw
        self.excitation = excitation
        self.excitation_value: np.ndarray | None = None
        self._last: float | None = None
        #: why the states were last reset because they were not finite ('' never), and how
        #: often (the node logs it; inputs are checked first, so this is a numerical fault)
        self.reset_reason = ""
        self.resets = 0

    def on_tick(self, imu: ImuSample, cmd: CascadeCommand) -> Demand:
        dt = elapsed_periods(imu.stamp, self._last, self.controller.ts)
        self._last = imu.stamp
        if self.idle_at_zero_thrust and cmd.thrust == 0.0:
            return Demand(imu.stamp, np.zeros(6))
        tau = self._torque(cmd, imu, dt)
        if not (_finite(tau) and _finite(self.controller.state)):
            self._reset(f"torque {np.asarray(tau).tolist()} or controller state not finite")
            tau = self._torque(cmd, imu, dt)
            if not np.isfinite(tau).all():
                raise InputError(f"rate controller: torque {np.asarray(tau).tolist()} not "
                                 "finite after a reset")
        w = np.array([0.0, 0.0, cmd.thrust, tau[0], tau[1], tau[2]])
        return Demand(imu.stamp, w if self.bounds is None else clamp_wrench(w, *self.bounds))

    def _torque(self, cmd: CascadeCommand, imu: ImuSample, dt: float) -> np.ndarray:
        rate_sp = cmd.rate_sp
        if self.excitation is not None:  # a pure function of the IMU stamp
            self.excitation_value = self.excitation.at(imu.stamp)
            rate_sp = np.asarray(rate_sp, float) + self.excitation_value
        tau = self.controller.update(rate_sp, imu.gyro, dt)
        if self.aw is not None:
            tau = tau + self.aw.output()[1:4]
        return tau

    def _reset(self, why: str) -> None:
        self.controller.reset()
        if self.aw is not None:
            self.aw.reset()
        self.resets += 1
        self.reset_reason = why

    def on_saturation(self, q_x: np.ndarray) -> None:
        """q_X (6,) of the tick just computed: advance the AW filter, inject v_x,att."""
        if self.aw is not None:
            _, vx_att = self.aw.update(np.asarray(q_x)[list(YC_AXES)])
            if not (np.isfinite(vx_att).all() and np.isfinite(self.aw.output()).all()):
                self._reset(f"anti-windup correction v_x,att {np.asarray(vx_att).tolist()} "
                            "not finite")
                return
            self.controller.inject(vx_att)


# ----------------------------------------------------------------------------- paper 003
@dataclass
class AttitudeSchedule(_Schedule):
    """Attitude (ZYX Euler angles [rad]) and altitude [m] references, each effective from its
    stamp [s] on. Refused (InputError naming the field and the bound): roll or pitch beyond
    +-60 deg, yaw beyond +-180 deg, altitude beyond +-1000 m, a non-finite value or stamp."""

    entries: list[tuple[np.ndarray, float]] = field(default_factory=list)

    def add(self, stamp: float, euler, z: float) -> bool:
        lim = math.radians(60.0)
        e = check_vector("reference.euler", euler, 3, -math.pi, math.pi)
        check_vector("reference.roll_pitch", e[:2], 2, -lim, lim)
        zz = float(check_vector("reference.altitude", [z], 1, -1000.0, 1000.0)[0])
        return self._insert("reference", stamp, (e, zz))

    def at(self, t: float) -> AttAltReference | None:
        i = self._index(t)
        if not i:
            return None
        e, z = self.entries[i - 1]
        return AttAltReference(e, z)

    @classmethod
    def from_flat(cls, flat) -> AttitudeSchedule:
        """From the ``references`` parameter: [t [s], roll, pitch, yaw [deg], z [m]] per entry."""
        s = cls()
        for r in flat_groups("references", flat, 5, "t [s], roll, pitch, yaw [deg], z [m]"):
            s.add(canonical_time(r[0]), np.radians(r[1:4]), r[4])
        return s


def reference_pose(euler: np.ndarray, z: float) -> tuple[np.ndarray, np.ndarray]:
    """The ``/setpoint/attitude`` PoseStamped content of a reference: position (0, 0, z) [m],
    orientation = quaternion (x, y, z, w) of the ZYX Euler angles [rad]."""
    return np.array([0.0, 0.0, float(z)]), quat_from_euler(*(float(a) for a in euler))


def estimate_from(est, gyro: np.ndarray) -> AttAltEstimate:
    """The controller's estimate from the filter's state and the tick's gyro sample."""
    return AttAltEstimate(np.array(euler_from_quat(est.quaternion)), np.asarray(gyro, float),
                          float(est.position[2]), float(est.velocity[2]))


class AttitudeAltitudeStage:
    """Estimator + attitude/altitude controller: ``on_tick(imu, mocap) -> Demand``.

    Before the first reference takes effect the vehicle holds level attitude, its current
    heading and altitude (the reference of the first tick). A controller built with
    ``anti_windup`` (:attr:`needs_saturation`) gets the mixer's q_X of every tick through
    :meth:`on_saturation`, before the next tick (the node then waits for it in lockstep).
    ``bounds`` (force [N], torque [N m]): the mixer's bounds of a demand, to which the demand
    is saturated (None: not saturated)."""

    def __init__(self, controller: AttitudeAltitudeController, estimator: EstimatorParams,
                 references: AttitudeSchedule | None = None, outer=None,
                 flight: FlightManager | None = None,
                 bounds: tuple[float, float] | None = None) -> None:
        self.bounds = bounds
        #: arming, take-off, landing (None: no ground); needs the position loop ``outer``
        self.flight = flight
        #: optional position loop above the controller (an object with
        #: ``reference(t, position, velocity) -> AttAltReference | None``, e.g.
        #: :class:`quad_control.attitude_altitude.position_outer.PositionOuterLoop`); it
        #: replaces ``references``
        self.outer = outer
        self.controller = controller
        self.estimator = Estimator(estimator)
        self.references = references if references is not None else AttitudeSchedule()
        self._last_imu = -1.0
        self._last_mocap = -1.0
        self._last: float | None = None
        self._hold: AttAltReference | None = None
        self.estimate: AttAltEstimate | None = None
        self.reference: AttAltReference | None = None
        self.resets = 0
        self.reset_reason = ""

    def on_tick(self, imu: ImuSample, mocap: MocapSample) -> Demand:
        if mocap.stamp != self._last_mocap:
            self.estimator.correct_mocap(mocap.stamp, mocap.position, mocap.quaternion)
            self._last_mocap = mocap.stamp
        if imu.stamp != self._last_imu:
            self.estimator.predict_imu(imu.stamp, imu.gyro, imu.accel)
            self._last_imu = imu.stamp
        est = estimate_from(self.estimator.estimate, imu.gyro)
        self.estimate = est
        if self.flight is not None and self.outer is not None:
            return self._flight_tick(imu, est)
        if self.outer is not None:
            e = self.estimator.estimate
            ref = self.outer.reference(imu.stamp, e.position, e.velocity)
        else:
            ref = self.references.at(imu.stamp)
        if ref is None:
            if self._hold is None:
                self._hold = AttAltReference(np.array([0.0, 0.0, est.euler[2]]), est.z)
            ref = self._hold
        self.reference = ref
        dt = elapsed_periods(imu.stamp, self._last, self.controller.ts)
        self._last = imu.stamp
        u = self.controller.update(ref, est, dt)
        if not (np.all(np.isfinite(u)) and np.all(np.isfinite(self.controller.state))):
            self.controller.reset()
            self.resets += 1
            self.reset_reason = f"U {np.asarray(u).tolist()} or controller state not finite"
            u = self.controller.update(ref, est, dt)
            if not np.all(np.isfinite(u)):
                raise InputError(f"attitude/altitude controller: U {u.tolist()} not finite "
                                 "after a reset")
        w = np.array([0.0, 0.0, u[0], u[1], u[2], u[3]])
        return Demand(imu.stamp, w if self.bounds is None else clamp_wrench(w, *self.bounds))

    def _flight_tick(self, imu: ImuSample, est: AttAltEstimate) -> Demand:
        """A tick under the :class:`~quad_control.land.FlightManager` (as
        :meth:`CascadeStage._flight_tick`): motors off (a zero demand, the controller and the
        position loop not updated: their integrators hold), the setpoint, or a landing
        descent, U1 capped by the ground contact's ramp."""
        fm = self.flight
        e = self.estimator.estimate
        yaw = float(est.euler[2])
        sp = self.outer.setpoints.at(imu.stamp)
        if sp is None:
            if self._hold_sp is None:
                self._hold_sp = (e.position.copy(), yaw)
            sp = self._hold_sp
        d = fm.update(imu.stamp, e.position, e.velocity, yaw, imu.gyro, sp)
        dt = elapsed_periods(imu.stamp, self._last, self.controller.ts)
        self._last = imu.stamp
        if d.reset:
            self.controller.reset()
            self.outer.position.reset()
        if d.motors_off:
            self.reference = AttAltReference(np.array([0.0, 0.0, yaw]), est.z)
            fm.commanded(0.0)
            return Demand(imu.stamp, np.zeros(6))
        ref = self.outer.reference(imu.stamp, e.position, e.velocity, d.setpoint)
        self.reference = ref
        u = np.array(self.controller.update(ref, est, dt), float)
        if not (np.all(np.isfinite(u)) and np.all(np.isfinite(self.controller.state))):
            self.controller.reset()
            self.resets += 1
            self.reset_reason = f"U {u.tolist()} or controller state not finite"
            u = np.array(self.controller.update(ref, est, dt), float)
        if d.thrust_cap is not None:
            u[0] = min(u[0], d.thrust_cap)
        fm.commanded(float(u[0]))
        w = np.array([0.0, 0.0, u[0], u[1], u[2], u[3]])
        return Demand(imu.stamp, w if self.bounds is None else clamp_wrench(w, *self.bounds))

    _hold_sp: tuple | None = None

    @property
    def needs_saturation(self) -> bool:
        """Whether the controller reads q_X (its ``anti_windup`` is on)."""
        return bool(getattr(self.controller, "anti_windup", False))

    def on_saturation(self, q_x: np.ndarray) -> None:
        """q_X (6,) of the tick just computed: (U1, U2, U3, U4) = q_X[2:6] to the controller
        when it reads it (else nothing)."""
        if self.needs_saturation:
            self.controller.saturation(np.asarray(q_x, float)[2:6])
