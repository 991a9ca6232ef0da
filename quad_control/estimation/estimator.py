"""Mo-cap + IMU state estimator (pure Python, deterministic, no ROS).

Filter (``mode="filter"``):

- **Translation**: per axis a linear Kalman filter on ``(p, v)`` (world ENU) driven by the
  accelerometer rotated to the world, ``a = R(q_mid) (f_meas - b_a) - g e3`` (``q_mid`` the
  attitude estimate at the middle of the step), with a discrete white-noise acceleration process
  model of std ``accel_noise_std`` [m/s^2]. All three axes share the same model and the same
  measurements, so they share one 2x2 covariance. Corrected by the mo-cap position (std
  ``mocap_position_std`` [m]) and, if ``mocap_velocity_std > 0``, by the mo-cap velocity.
- **Attitude**: the gyro minus the bias estimate is integrated exactly for a constant rate over
  each interval (``q <- q (x) exp(omega h)``); at each mo-cap sample a complementary correction
  ``q <- q (x) exp(k_q e)`` with ``e = log(q^-1 (x) q_meas)`` (body-frame error rotation vector
  [rad]) and, if ``gyro_bias_gain > 0``, a Mahony-style bias update ``b_g <- b_g - k_b e``.
- **Body rate**: latest gyro minus the bias estimate (initialised to ``gyro_bias``).
- The accelerometer bias ``accel_bias`` is a configured constant (not estimated).
- The IMU sample at ``t_k`` is held (zero-order hold) over ``[t_k, t_k+1)``. The first mo-cap
  sample initialises position and attitude (velocity from the mo-cap velocity if it is fused,
  else zero); before that only the body rate is meaningful.

Passthrough (``mode="passthrough"``): no filtering; position, quaternion and (if given) velocity
are the latest mo-cap values and the body rate the latest gyro, all copied verbatim. With
noise-free, zero-latency sensors sampled on the same step, the estimate equals the truth bitwise.

Latency: the estimator keeps the inputs of the last ``history_length`` seconds with a snapshot
of the filter state before each. A measurement stamped earlier than the latest processed input
(a delayed mo-cap, or a delayed IMU) is inserted at its stamp, the filter is restored to the
snapshot there and every later input is re-applied (at equal stamps, IMU before mo-cap). A
measurement older than the history (or any late one when ``history_length == 0``) is applied as
if it were current and counted in :attr:`Estimator.stale_count`.

Determinism: no randomness; the output is a pure function of the parameters and the sequence of
calls. Stamps are snapped to multiples of ``time_step`` (the physics step) so that a stamp from a
ROS message (integer nanoseconds) and ``k * dt`` from the in-process loop give bit-identical
results.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from quad_control.limits import QUAT_NORM_TOL
from quad_sim.rotation import quat_conjugate, quat_exp, quat_log, quat_multiply, quat_to_rot
from quad_sim.validation import InputError, check_finite, check_range, check_vector

_IMU = 0
_MOCAP = 1
_MODES = ("filter", "passthrough")


@dataclass(frozen=True)
class EstimatorParams:
    """Estimator parameters (validated on construction).

    mode : ``"filter"`` or ``"passthrough"``.
    gravity : gravitational acceleration [m/s^2].
    mocap_position_std : assumed mo-cap position noise, std per axis [m] (> 0).
    mocap_velocity_std : assumed mo-cap velocity noise [m/s]; 0 disables the velocity fusion.
    accel_noise_std : process noise, white acceleration std per axis [m/s^2] (> 0).
    initial_velocity_std : velocity std at initialisation [m/s] (> 0).
    attitude_gain : fraction of the attitude error removed per mo-cap correction, in [0, 1].
    gyro_bias_gain : gyro bias update per mo-cap correction [rad/s per rad], >= 0 (0: fixed).
    gyro_bias : initial / configured gyro bias, body FLU [rad/s].
    accel_bias : configured accelerometer bias, body FLU [m/s^2].
    history_length : how far back delayed inputs are re-propagated [s]; 0 disables.
    time_step : stamps are snapped to multiples of this [s] (the physics step); 0 disables.
    """

    mode: str = "filter"
    gravity: float = 9.81
    mocap_position_std: float = 0.002
    mocap_velocity_std: float = 0.0
    accel_noise_std: float = 0.5
    initial_velocity_std: float = 1.0
    attitude_gain: float = 0.1
    gyro_bias_gain: float = 0.0
    gyro_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    accel_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    history_length: float = 0.1
    time_step: float = 1e-3

    def __post_init__(self) -> None:
        s = object.__setattr__
        if self.mode not in _MODES:
            raise InputError(f"estimator.mode: {self.mode!r}, allowed: {list(_MODES)}")
        s(self, "gravity", check_range("estimator.gravity", self.gravity, 0.0, 100.0))
        s(self, "mocap_position_std", check_range(
            "estimator.mocap_position_std", self.mocap_position_std, 0.0, 10.0, lo_open=True))
        s(self, "mocap_velocity_std", check_range(
            "estimator.mocap_velocity_std", self.mocap_velocity_std, 0.0, 100.0))
        s(self, "accel_noise_std", check_range(
            "estimator.accel_noise_std", self.accel_noise_std, 0.0, 1e3, lo_open=True))
        s(self, "initial_velocity_std", check_range(
            "estimator.initial_velocity_std", self.initial_velocity_std, 0.0, 1e3, lo_open=True))
        s(self, "attitude_gain", check_range("estimator.attitude_gain", self.attitude_gain,
                                             0.0, 1.0))
        s(self, "gyro_bias_gain", check_range("estimator.gyro_bias_gain", self.gyro_bias_gain,
                                              0.0, 1e3))
        gb = check_vector("estimator.gyro_bias", self.gyro_bias, 3, -10.0, 10.0)
        s(self, "gyro_bias", (float(gb[0]), float(gb[1]), float(gb[2])))
        ab = check_vector("estimator.accel_bias", self.accel_bias, 3, -100.0, 100.0)
        s(self, "accel_bias", (float(ab[0]), float(ab[1]), float(ab[2])))
        s(self, "history_length", check_range("estimator.history_length", self.history_length,
                                              0.0, 10.0))
        s(self, "time_step", check_range("estimator.time_step", self.time_step, 0.0, 0.05))


@dataclass(frozen=True)
class EstimateState:
    """Estimate at ``stamp`` [s]: position [m] and velocity [m/s] world ENU, quaternion
    (x, y, z, w) body -> world, body rate [rad/s] FLU. ``initialized`` is False until the first
    mo-cap sample has been processed."""

    position: np.ndarray
    velocity: np.ndarray
    quaternion: np.ndarray
    angular_velocity: np.ndarray
    stamp: float
    initialized: bool


class _Core:
    """Filter state. Arrays are replaced, never mutated, so a shallow copy is a snapshot."""

    __slots__ = ("P", "accel", "bg", "gyro", "has_imu", "init", "p", "q", "t", "v")

    def __init__(self, bg: np.ndarray) -> None:
        self.t = -math.inf
        self.p = np.zeros(3)
        self.v = np.zeros(3)
        self.q = np.array([0.0, 0.0, 0.0, 1.0])
        self.P = (0.0, 0.0, 0.0)  # P00, P01, P11 of every axis
        self.bg = bg
        self.gyro = np.zeros(3)
        self.accel = np.zeros(3)
        self.has_imu = False
        self.init = False

    def copy(self) -> _Core:
        c = _Core.__new__(_Core)
        c.P, c.accel, c.bg, c.gyro, c.has_imu = self.P, self.accel, self.bg, self.gyro, self.has_imu
        c.init, c.p, c.q, c.t, c.v = self.init, self.p, self.q, self.t, self.v
        return c


def _norm(a: np.ndarray) -> float:
    """``np.linalg.norm`` of a float vector, bit for bit (the same dot product), without its
    Python-level dispatch."""
    return math.sqrt(a.dot(a))


def _vec(field: str, value, n: int) -> np.ndarray:
    a = np.array(value, dtype=float).reshape(-1)
    if a.size != n:
        raise InputError(f"{field}: expected {n} entries, got {a.size}")
    if not all(map(math.isfinite, a.tolist())):
        raise InputError(f"{field}: {a.tolist()} is not finite (allowed: finite real numbers)")
    return a


class Estimator:
    """Mo-cap + IMU estimator; see the module docstring.

    Feed it ``predict_imu(t, gyro, accel)`` for every delivered IMU sample and
    ``correct_mocap(t, position, quaternion[, velocity])`` for every delivered mo-cap sample,
    ``t`` being the measurement's *stamp* (true sample time), in delivery order. Read
    :attr:`estimate` (at the latest processed stamp) or :meth:`estimate_at` (extrapolated).
    """

    def __init__(self, params: EstimatorParams | None = None) -> None:
        self.params = params if params is not None else EstimatorParams()
        p = self.params
        self._passthrough = p.mode == "passthrough"
        self._ab = np.array(p.accel_bias, dtype=float)
        self._qa = p.accel_noise_std ** 2
        self._rp = p.mocap_position_std ** 2
        self._rv = p.mocap_velocity_std ** 2
        self.reset()

    def reset(self) -> None:
        """Forget everything (back to the uninitialised state)."""
        self._core = _Core(np.array(self.params.gyro_bias, dtype=float))
        self._keys: list[tuple[float, int]] = []
        self._hist: list[tuple[int, tuple, _Core]] = []
        self.stale_count = 0
        self.replay_count = 0

    # ----------------------------------------------------------------- inputs
    def predict_imu(self, t: float, gyro, accel) -> None:
        """Process an IMU sample stamped ``t`` [s]: gyro [rad/s], specific force [m/s^2], body."""
        payload = (_vec("estimator.gyro", gyro, 3), _vec("estimator.accel", accel, 3))
        self._insert(self._snap(t), _IMU, payload)

    def correct_mocap(self, t: float, position, quaternion, velocity=None) -> None:
        """Process a mo-cap sample stamped ``t`` [s]: position [m], quaternion (x, y, z, w),
        optional velocity [m/s] (world ENU; used in passthrough or if ``mocap_velocity_std``)."""
        pos = _vec("estimator.mocap_position", position, 3)
        q = _vec("estimator.mocap_quaternion", quaternion, 4)
        nq = _norm(q)
        if abs(nq - 1.0) > QUAT_NORM_TOL:
            raise InputError(f"estimator.mocap_quaternion: norm {nq:.6g}, allowed: 1 +- "
                             f"{QUAT_NORM_TOL:g}")
        vel = None if velocity is None else _vec("estimator.mocap_velocity", velocity, 3)
        self._insert(self._snap(t), _MOCAP, (pos, q, vel))

    # ----------------------------------------------------------------- outputs
    @property
    def initialized(self) -> bool:
        """True once a mo-cap sample has been processed."""
        return self._core.init

    @property
    def gyro_bias(self) -> np.ndarray:
        """Current gyro bias estimate [rad/s] (body)."""
        return self._core.bg.copy()

    @property
    def covariance(self) -> np.ndarray:
        """2x2 covariance of (position [m], velocity [m/s]) of each axis."""
        a, b, d = self._core.P
        return np.array([[a, b], [b, d]])

    @property
    def estimate(self) -> EstimateState:
        """Estimate at the latest processed stamp."""
        return self._output(self._core)

    def estimate_at(self, t: float) -> EstimateState:
        """Estimate propagated (with the latest IMU sample) to ``t`` [s], without changing the
        filter; ``t`` before the latest processed stamp returns :attr:`estimate`."""
        t = self._snap(t)
        if t <= self._core.t:
            return self._output(self._core)
        c = self._core.copy()
        self._propagate(c, t)
        return self._output(c)

    def _output(self, c: _Core) -> EstimateState:
        if self._passthrough:
            w = c.gyro.copy()
        else:
            w = c.gyro - c.bg if c.has_imu else np.zeros(3)
        return EstimateState(position=c.p.copy(), velocity=c.v.copy(), quaternion=c.q.copy(),
                             angular_velocity=w, stamp=c.t if c.t > -math.inf else 0.0,
                             initialized=c.init)

    # ----------------------------------------------------------------- history / replay
    def _snap(self, t: float) -> float:
        t = check_finite("estimator.stamp", t)
        ts = self.params.time_step
        return round(t / ts) * ts if ts > 0.0 else t

    def _insert(self, t: float, kind: int, payload: tuple) -> None:
        core = self._core
        if self.params.history_length <= 0.0:
            if t < core.t:
                self.stale_count += 1
                t = core.t
            self._apply(core, t, kind, payload)
            return
        keys, hist = self._keys, self._hist
        i = bisect.bisect_right(keys, (t, kind))
        base = hist[i][2] if i < len(keys) else core
        if base.t > t:  # older than the history: treat as current
            self.stale_count += 1
            t = core.t
            i = bisect.bisect_right(keys, (t, kind))
        if i == len(keys):  # in order: apply on top
            snap = core.copy()
            self._apply(core, t, kind, payload)
        else:  # restore the snapshot at t, apply, re-apply every later input
            self.replay_count += 1
            c = hist[i][2].copy()
            snap = c.copy()
            self._apply(c, t, kind, payload)
            for j in range(i, len(keys)):
                kk, pk, _ = hist[j]
                hist[j] = (kk, pk, c.copy())
                self._apply(c, keys[j][0], kk, pk)
            self._core = c
        keys.insert(i, (t, kind))
        hist.insert(i, (kind, payload, snap))
        self._prune()

    def _prune(self) -> None:
        horizon = self._core.t - self.params.history_length
        j = bisect.bisect_left(self._keys, (horizon, -1))
        if j > 0:
            del self._keys[:j]
            del self._hist[:j]

    # ----------------------------------------------------------------- filter
    def _apply(self, c: _Core, t: float, kind: int, payload: tuple) -> None:
        self._propagate(c, t)
        if kind == _IMU:
            c.gyro, c.accel = payload
            c.has_imu = True
        else:
            self._correct(c, *payload)

    def _propagate(self, c: _Core, t: float) -> None:
        h = t - c.t
        c.t = t
        if self._passthrough or not c.init or not h > 0.0:
            return
        if c.has_imu:
            # on floats, the operations of the array expressions in their order (bit for bit);
            # the norm and R(q_mid) a stay numpy (their dot products)
            hh = 0.5 * h
            half = quat_exp([(g - b) * hh for g, b in zip(c.gyro.tolist(), c.bg.tolist(),
                                                          strict=True)])
            q_mid = quat_multiply(c.q, half)
            q = quat_multiply(q_mid, half)
            n = _norm(q)
            c.q = q / (-n if q[3] < 0.0 else n)
            ax, ay, az = (quat_to_rot(q_mid) @ (c.accel - self._ab)).tolist()
            az -= self.params.gravity
            k = 0.5 * h * h
            (px, py, pz), (vx, vy, vz) = c.p.tolist(), c.v.tolist()
            c.p = np.array([px + vx * h + ax * k, py + vy * h + ay * k, pz + vz * h + az * k])
            c.v = np.array([vx + ax * h, vy + ay * h, vz + az * h])
        else:  # no IMU yet: constant-velocity model
            c.p = c.p + c.v * h
        P00, P01, P11 = c.P
        qa = self._qa
        h2 = h * h
        c.P = (P00 + 2.0 * h * P01 + h2 * P11 + qa * h2 * h2 * 0.25,
               P01 + h * P11 + qa * h2 * h * 0.5,
               P11 + qa * h2)

    def _correct(self, c: _Core, pos: np.ndarray, q_meas: np.ndarray,
                 vel: np.ndarray | None) -> None:
        if self._passthrough:
            c.p = pos.copy()
            c.q = q_meas.copy()
            if vel is not None:
                c.v = vel.copy()
            c.init = True
            return
        n = _norm(q_meas)
        q_meas = q_meas / (-n if q_meas[3] < 0.0 else n)
        fuse_v = self._rv > 0.0 and vel is not None
        if not c.init:
            c.p = pos.copy()
            c.q = q_meas
            c.v = vel.copy() if fuse_v else np.zeros(3)
            c.P = (self._rp, 0.0, self._rv if fuse_v else self.params.initial_velocity_std ** 2)
            c.init = True
            return
        # position: scalar update with H = [1, 0] on every axis
        P00, P01, P11 = c.P
        S = P00 + self._rp
        k0, k1 = P00 / S, P01 / S
        # on floats, the array expressions entry by entry (bit for bit)
        cp, cv = c.p.tolist(), c.v.tolist()
        y = [a - b for a, b in zip(pos.tolist(), cp, strict=True)]
        cp = [a + k0 * b for a, b in zip(cp, y, strict=True)]
        cv = [a + k1 * b for a, b in zip(cv, y, strict=True)]
        P00, P01, P11 = P00 * self._rp / S, P01 * (1.0 - k0), P11 - k1 * P01
        if fuse_v:  # velocity: scalar update with H = [0, 1]
            S = P11 + self._rv
            k0, k1 = P01 / S, P11 / S
            y = [a - b for a, b in zip(vel.tolist(), cv, strict=True)]
            cp = [a + k0 * b for a, b in zip(cp, y, strict=True)]
            cv = [a + k1 * b for a, b in zip(cv, y, strict=True)]
            P00, P01, P11 = P00 - k0 * P01, P01 * (1.0 - k1), P11 * self._rv / S
        c.p, c.v = np.array(cp), np.array(cv)
        c.P = (P00, P01, P11)
        # attitude: complementary correction on the body-side error rotation vector
        e = quat_log(quat_multiply(quat_conjugate(c.q), q_meas))
        kq = self.params.attitude_gain
        if kq > 0.0:
            q = quat_multiply(c.q, quat_exp(kq * e))
            nq = _norm(q)
            c.q = q / (-nq if q[3] < 0.0 else nq)
        kb = self.params.gyro_bias_gain
        if kb > 0.0:
            c.bg = c.bg - kb * e


__all__ = ["EstimateState", "Estimator", "EstimatorParams"]
