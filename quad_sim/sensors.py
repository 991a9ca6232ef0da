"""Deterministic, seeded sensor models sampled on simulated time (pure Python, no ROS).

Models. Two sensors, each sampled on the physics time grid ``t_k = k * physics_dt``:

- **Motion capture** (:class:`MocapModel`, default 200 Hz): world ENU position ``p + sigma_p n_p``
  [m], attitude ``q (x) exp(sigma_a n_a)`` (a small rotation vector [rad] applied on the body
  side of the true quaternion, result renormalised to ``w >= 0``) and world velocity
  ``v + sigma_v n_v`` [m/s] (what mo-cap drivers that publish a twist provide; ignore it if
  unused). Each sample is independently dropped with probability ``dropout_probability``.
- **IMU** (:class:`ImuModel`, default 500 Hz): gyro ``omega + b_g + sigma_g n_g`` [rad/s]
  (body FLU) and accelerometer ``f + b_a + sigma_f n_f`` [m/s^2], ``f`` the specific force in
  body axes (:meth:`QuadrotorDynamics.linear_acceleration_body`). The biases start at the
  configured constants and, optionally, random-walk after every sample:
  ``b <- b + sigma_w sqrt(T_s) n_w`` with ``T_s`` the sample period and ``sigma_w`` in
  [rad/s/sqrt(s)] or [m/s^2/sqrt(s)].

All ``n`` are independent standard normal 3-vectors. Every sensor has a fixed latency, an
integer number of physics steps: the measurement carries the stamp of the true sample time it
measures and is *delivered* ``latency`` later.

Usage. The caller ticks each model when it is due (:meth:`is_due`) with
``model.sample(t, ...)``, which returns the measurement just taken (``None`` if dropped) and
queues it; ``model.deliver(t)`` pops every queued measurement whose delivery time is ``<= t``
(oldest first). Consumers must read measurements from :meth:`deliver` only (the value
returned by :meth:`sample` is for logging). :class:`SensorSuite` does both for a
:class:`QuadrotorDynamics` in one :meth:`SensorSuite.step` call.

Determinism rule. One ``numpy.random.Generator(PCG64(seed))`` per sensor. Every mocap sample
draws exactly 9 standard normals (position xyz, attitude xyz, velocity xyz) and then 1 uniform
(dropout); every IMU sample draws exactly 12 standard normals (gyro xyz, accel xyz, gyro bias
walk xyz, accel bias walk xyz), whatever the parameters (zero noise included). Times are snapped
to the physics grid (``k = round(t / physics_dt)``, stamp ``k * physics_dt``, the same formula as
:attr:`QuadrotorDynamics.time`) and delivery is decided on integer step counts, so the same seed
and the same sequence of calls give bit-identical measurements in an in-process loop and in a
ROS node. With zero noise, zero bias and zero dropout the measurement equals the truth bitwise
(noise terms with zero standard deviation are not added at all). Use different seeds for
different sensors: equal seeds give equal normal sequences.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from quad_sim.dynamics import QuadrotorDynamics, State
from quad_sim.rotation import quat_exp, quat_multiply
from quad_sim.validation import InputError, check_range, check_vector

#: Relative tolerance when checking that a period or latency is a whole number of steps.
_GRID_TOL = 1e-6


def _check_seed(field: str, value: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InputError(f"{field}: {value!r} is not an integer (allowed: integer >= 0)")
    if value < 0:
        raise InputError(f"{field}: {value} is outside the allowed range [0, inf)")
    return int(value)


def _check_vec3(field: str, value, lo: float, hi: float) -> tuple[float, float, float]:
    a = check_vector(field, value, 3, lo, hi)
    return (float(a[0]), float(a[1]), float(a[2]))


def _whole_steps(field: str, seconds: float, physics_dt: float) -> int:
    """Number of physics steps in ``seconds``; refuse a value that is not a whole number."""
    n = seconds / physics_dt
    k = round(n)
    if abs(n - k) > _GRID_TOL * max(1.0, abs(n)):
        raise InputError(
            f"{field}: {seconds} s is not a whole number of physics steps of {physics_dt} s "
            f"(allowed: an integer multiple of {physics_dt})"
        )
    return int(k)


def _normalise_hemisphere(q: np.ndarray) -> np.ndarray:
    n = math.sqrt(q.dot(q))  # np.linalg.norm(q), bit for bit
    if q[3] < 0.0:
        n = -n
    return q / n


# --------------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class MocapParams:
    """Motion-capture model parameters (validated on construction).

    rate_hz : sample rate [Hz]; the period must be a whole number of physics steps.
    position_noise_std : white position noise, std per axis [m].
    attitude_noise_std : white attitude noise, std per rotation-vector axis [rad].
    velocity_noise_std : white velocity noise, std per axis [m/s].
    latency : delivery delay [s]; a whole number of physics steps.
    dropout_probability : probability that a sample is not delivered, in [0, 1].
    seed : seed of this sensor's PCG64 generator (integer >= 0).
    """

    rate_hz: float = 200.0
    position_noise_std: float = 0.0
    attitude_noise_std: float = 0.0
    velocity_noise_std: float = 0.0
    latency: float = 0.0
    dropout_probability: float = 0.0
    seed: int = 1

    def __post_init__(self) -> None:
        s = object.__setattr__
        s(self, "rate_hz", check_range("mocap.rate_hz", self.rate_hz, 0.0, 1e5, lo_open=True))
        s(self, "position_noise_std",
          check_range("mocap.position_noise_std", self.position_noise_std, 0.0, 10.0))
        s(self, "attitude_noise_std",
          check_range("mocap.attitude_noise_std", self.attitude_noise_std, 0.0, 1.0))
        s(self, "velocity_noise_std",
          check_range("mocap.velocity_noise_std", self.velocity_noise_std, 0.0, 100.0))
        s(self, "latency", check_range("mocap.latency", self.latency, 0.0, 10.0))
        s(self, "dropout_probability",
          check_range("mocap.dropout_probability", self.dropout_probability, 0.0, 1.0))
        s(self, "seed", _check_seed("mocap.seed", self.seed))


#: a typical full scale for ``ImuParams.gyro_full_scale`` / ``accel_full_scale``: +-2000 deg/s
#: [rad/s] and +-16 g [m/s^2] (the ranges PX4 sets on the ICM-42688-P / BMI088 of Pixhawk
#: boards); a reading beyond saturates (e.g. the impact of a hard touchdown on the ground)
GYRO_FULL_SCALE = math.radians(2000.0)
ACCEL_FULL_SCALE = 16.0 * 9.80665


@dataclass(frozen=True)
class ImuParams:
    """IMU model parameters (validated on construction).

    rate_hz : sample rate [Hz]; the period must be a whole number of physics steps.
    gyro_noise_std : white gyro noise, std per axis [rad/s].
    accel_noise_std : white accelerometer noise, std per axis [m/s^2].
    gyro_bias : initial (constant) gyro bias, body FLU [rad/s].
    accel_bias : initial (constant) accelerometer bias, body FLU [m/s^2].
    gyro_bias_walk_std : gyro bias random walk [rad/s/sqrt(s)] (0: constant bias).
    accel_bias_walk_std : accelerometer bias random walk [m/s^2/sqrt(s)] (0: constant bias).
    latency : delivery delay [s]; a whole number of physics steps.
    seed : seed of this sensor's PCG64 generator (integer >= 0).
    gyro_full_scale : saturation of each gyro reading [rad/s] (0: none).
    accel_full_scale : saturation of each accelerometer reading [m/s^2] (0: none).
    """

    rate_hz: float = 500.0
    gyro_noise_std: float = 0.0
    accel_noise_std: float = 0.0
    gyro_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    accel_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gyro_bias_walk_std: float = 0.0
    accel_bias_walk_std: float = 0.0
    latency: float = 0.0
    seed: int = 2
    gyro_full_scale: float = 0.0
    accel_full_scale: float = 0.0

    def __post_init__(self) -> None:
        s = object.__setattr__
        s(self, "gyro_full_scale",
          check_range("imu.gyro_full_scale", self.gyro_full_scale, 0.0, 100.0))
        s(self, "accel_full_scale",
          check_range("imu.accel_full_scale", self.accel_full_scale, 0.0, 1000.0))
        s(self, "rate_hz", check_range("imu.rate_hz", self.rate_hz, 0.0, 1e5, lo_open=True))
        s(self, "gyro_noise_std", check_range("imu.gyro_noise_std", self.gyro_noise_std, 0.0, 10.0))
        s(self, "accel_noise_std",
          check_range("imu.accel_noise_std", self.accel_noise_std, 0.0, 100.0))
        s(self, "gyro_bias", _check_vec3("imu.gyro_bias", self.gyro_bias, -10.0, 10.0))
        s(self, "accel_bias", _check_vec3("imu.accel_bias", self.accel_bias, -100.0, 100.0))
        s(self, "gyro_bias_walk_std",
          check_range("imu.gyro_bias_walk_std", self.gyro_bias_walk_std, 0.0, 1.0))
        s(self, "accel_bias_walk_std",
          check_range("imu.accel_bias_walk_std", self.accel_bias_walk_std, 0.0, 10.0))
        s(self, "latency", check_range("imu.latency", self.latency, 0.0, 10.0))
        s(self, "seed", _check_seed("imu.seed", self.seed))


# --------------------------------------------------------------------------- measurements
@dataclass(frozen=True)
class MocapMeasurement:
    """One mo-cap sample. ``stamp`` [s] is the true time measured (``step * physics_dt``),
    ``delivery_time`` [s] when it becomes available; position [m] and velocity [m/s] world ENU,
    quaternion (x, y, z, w) body -> world; ``seq`` counts samples taken (dropped ones included).
    """

    stamp: float
    delivery_time: float
    step: int
    seq: int
    position: np.ndarray
    quaternion: np.ndarray
    velocity: np.ndarray


@dataclass(frozen=True)
class ImuMeasurement:
    """One IMU sample: ``angular_velocity`` [rad/s] and ``linear_acceleration`` (specific force)
    [m/s^2], both body FLU. Stamps as in :class:`MocapMeasurement`."""

    stamp: float
    delivery_time: float
    step: int
    seq: int
    angular_velocity: np.ndarray
    linear_acceleration: np.ndarray


# --------------------------------------------------------------------------- models
class _SampledSensor:
    """Shared timing logic: rate on the physics grid, seeded generator, latency queue."""

    _name = "sensor"

    def __init__(self, rate_hz: float, latency: float, seed: int, physics_dt: float) -> None:
        self.physics_dt = check_range(f"{self._name}.physics_dt", physics_dt, 0.0, 0.05,
                                      lo_open=True)
        if rate_hz * self.physics_dt > 1.0 + _GRID_TOL:
            raise InputError(
                f"{self._name}.rate_hz: {rate_hz} is outside the allowed range "
                f"(0, {1.0 / self.physics_dt}] (the physics rate)"
            )
        self.period_steps = _whole_steps(f"{self._name}.rate_hz (period 1/rate)", 1.0 / rate_hz,
                                         self.physics_dt)
        self.latency_steps = _whole_steps(f"{self._name}.latency", latency, self.physics_dt)
        self.seed = seed
        self.reset()

    def reset(self) -> None:
        """Restart the generator from the seed and empty the delivery queue."""
        self._rng = np.random.Generator(np.random.PCG64(self.seed))
        self._queue: deque = deque()
        self._seq = 0
        self._last_step = -1

    @property
    def period(self) -> float:
        """Sample period [s]."""
        return self.period_steps * self.physics_dt

    @property
    def latency(self) -> float:
        """Delivery delay [s]."""
        return self.latency_steps * self.physics_dt

    def to_step(self, t: float) -> int:
        """Index of the physics step nearest to time ``t`` [s]."""
        return round(t / self.physics_dt)

    def is_due(self, t: float) -> bool:
        """True when ``t`` [s] is a sample instant (``step % period_steps == 0``)."""
        return self.to_step(t) % self.period_steps == 0

    def _begin_sample(self, t: float) -> int:
        k = self.to_step(t)
        if k < self._last_step:
            raise InputError(
                f"{self._name}.sample: time {t} s is before the previous sample "
                f"({self._last_step * self.physics_dt} s); time must not go backwards"
            )
        self._last_step = k
        return k

    def deliver(self, t: float) -> list:
        """Pop and return, oldest first, every queued measurement due at or before ``t`` [s]."""
        k = self.to_step(t)
        out = []
        q = self._queue
        while q and q[0][0] <= k:
            out.append(q.popleft()[1])
        return out

    @property
    def pending(self) -> int:
        """Number of measurements taken but not yet delivered."""
        return len(self._queue)


class MocapModel(_SampledSensor):
    """Motion-capture pose (and velocity) sensor; see the module docstring for the model."""

    _name = "mocap"

    def __init__(self, params: MocapParams | None = None, physics_dt: float = 1e-3) -> None:
        self.params = params if params is not None else MocapParams()
        p = self.params
        super().__init__(p.rate_hz, p.latency, p.seed, physics_dt)

    def sample(self, t: float, state: State) -> MocapMeasurement | None:
        """Measure the true ``state`` at time ``t`` [s]; queue and return it (None if dropped).

        Draws 9 normals then 1 uniform from the generator, whatever the parameters.
        """
        k = self._begin_sample(t)
        p = self.params
        n = self._rng.standard_normal(9)
        u = self._rng.random()
        seq = self._seq
        self._seq += 1
        pos = np.array(state.position, dtype=float)
        quat = np.array(state.quaternion, dtype=float)
        vel = np.array(state.velocity, dtype=float)
        if p.position_noise_std > 0.0:
            pos = pos + p.position_noise_std * n[0:3]
        if p.attitude_noise_std > 0.0:
            quat = _normalise_hemisphere(
                quat_multiply(quat, quat_exp(p.attitude_noise_std * n[3:6])))
        if p.velocity_noise_std > 0.0:
            vel = vel + p.velocity_noise_std * n[6:9]
        if u < p.dropout_probability:
            return None
        kd = k + self.latency_steps
        m = MocapMeasurement(stamp=k * self.physics_dt, delivery_time=kd * self.physics_dt,
                             step=k, seq=seq, position=pos, quaternion=quat, velocity=vel)
        self._queue.append((kd, m))
        return m


class ImuModel(_SampledSensor):
    """Gyro + accelerometer with white noise and (random-walk) bias; see the module docstring."""

    _name = "imu"

    def __init__(self, params: ImuParams | None = None, physics_dt: float = 1e-3) -> None:
        self.params = params if params is not None else ImuParams()
        super().__init__(self.params.rate_hz, self.params.latency, self.params.seed, physics_dt)

    def reset(self) -> None:
        """Restart the generator, empty the queue and restore the configured biases."""
        super().reset()
        self._bg = np.array(self.params.gyro_bias, dtype=float)
        self._ba = np.array(self.params.accel_bias, dtype=float)

    @property
    def gyro_bias(self) -> np.ndarray:
        """Current true gyro bias [rad/s] (body)."""
        return self._bg.copy()

    @property
    def accel_bias(self) -> np.ndarray:
        """Current true accelerometer bias [m/s^2] (body)."""
        return self._ba.copy()

    def sample(self, t: float, angular_velocity: np.ndarray,
               specific_force: np.ndarray) -> ImuMeasurement:
        """Measure the true body rate [rad/s] and specific force [m/s^2] (body) at ``t`` [s].

        Queues and returns the measurement. Draws 12 normals, whatever the parameters; the bias
        walk is applied after the measurement is formed.
        """
        k = self._begin_sample(t)
        p = self.params
        n = self._rng.standard_normal(12)
        seq = self._seq
        self._seq += 1
        # on floats: the operations of the array expressions, in their order (bit for bit)
        gyro = np.array(angular_velocity, dtype=float).tolist()
        acc = np.array(specific_force, dtype=float).tolist()
        nl = n.tolist()
        if p.gyro_bias_walk_std > 0.0 or any(b != 0.0 for b in p.gyro_bias):
            gyro = [a + b for a, b in zip(gyro, self._bg.tolist(), strict=True)]
        if p.accel_bias_walk_std > 0.0 or any(b != 0.0 for b in p.accel_bias):
            acc = [a + b for a, b in zip(acc, self._ba.tolist(), strict=True)]
        if p.gyro_noise_std > 0.0:
            sd = p.gyro_noise_std
            gyro = [a + sd * b for a, b in zip(gyro, nl[0:3], strict=True)]
        if p.accel_noise_std > 0.0:
            sd = p.accel_noise_std
            acc = [a + sd * b for a, b in zip(acc, nl[3:6], strict=True)]
        # full scale (when set): a reading saturates as a MEMS IMU's does
        if p.gyro_full_scale > 0.0:
            fs = p.gyro_full_scale
            gyro = [min(max(a, -fs), fs) for a in gyro]
        if p.accel_full_scale > 0.0:
            fs = p.accel_full_scale
            acc = [min(max(a, -fs), fs) for a in acc]
        gyro, acc = np.array(gyro), np.array(acc)
        sq = math.sqrt(self.period)
        if p.gyro_bias_walk_std > 0.0:
            self._bg = self._bg + (p.gyro_bias_walk_std * sq) * n[6:9]
        if p.accel_bias_walk_std > 0.0:
            self._ba = self._ba + (p.accel_bias_walk_std * sq) * n[9:12]
        kd = k + self.latency_steps
        m = ImuMeasurement(stamp=k * self.physics_dt, delivery_time=kd * self.physics_dt,
                           step=k, seq=seq, angular_velocity=gyro, linear_acceleration=acc)
        self._queue.append((kd, m))
        return m


# --------------------------------------------------------------------------- suite
class SensorOutput(NamedTuple):
    """Measurements delivered at one physics step (each list oldest first)."""

    imu: list[ImuMeasurement]
    mocap: list[MocapMeasurement]


class SensorSuite:
    """A mo-cap and an IMU model sampled from one :class:`QuadrotorDynamics`.

    Call :meth:`step` once per physics step, after ``dynamics.step()``, with ``dynamics.time``.
    """

    def __init__(self, mocap: MocapParams | None = None, imu: ImuParams | None = None,
                 physics_dt: float = 1e-3) -> None:
        self.mocap = MocapModel(mocap, physics_dt)
        self.imu = ImuModel(imu, physics_dt)
        self.physics_dt = self.mocap.physics_dt

    def reset(self) -> None:
        """Reset both models (generators, queues, biases)."""
        self.mocap.reset()
        self.imu.reset()

    def sample(self, t: float, state: State, specific_force: np.ndarray) -> None:
        """Sample whichever sensors are due at ``t`` [s] from the given truth."""
        if self.imu.is_due(t):
            self.imu.sample(t, state.angular_velocity, specific_force)
        if self.mocap.is_due(t):
            self.mocap.sample(t, state)

    def deliver(self, t: float) -> SensorOutput:
        """Measurements delivered at or before ``t`` [s]."""
        return SensorOutput(imu=self.imu.deliver(t), mocap=self.mocap.deliver(t))

    def step(self, t: float, dynamics: QuadrotorDynamics) -> SensorOutput:
        """Sample the due sensors from ``dynamics`` at ``t`` [s] and return what is delivered."""
        if dynamics.dt != self.physics_dt:
            raise InputError(
                f"sensors.physics_dt: {self.physics_dt} differs from dynamics.dt={dynamics.dt}"
            )
        if self.imu.is_due(t) or self.mocap.is_due(t):
            self.sample(t, dynamics.state, dynamics.linear_acceleration_body())
        return self.deliver(t)


__all__ = [
    "ImuMeasurement",
    "ImuModel",
    "ImuParams",
    "MocapMeasurement",
    "MocapModel",
    "MocapParams",
    "SensorOutput",
    "SensorSuite",
]
