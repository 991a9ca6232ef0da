"""The one record of a run that every report reads: in-process runs and bags of either controller
stack become a :class:`Trajectory` (one row per control tick, SI units, quaternions
(x, y, z, w))."""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

from quad_sim.rotation import euler_from_quat


def _nan(n: int, *shape: int) -> np.ndarray:
    return np.full((n, *shape), np.nan)


def euler_angles(quaternion: np.ndarray) -> np.ndarray:
    """ZYX Euler angles (roll, pitch, yaw) [rad] of (n, 4) quaternions, unwrapped over time
    (a flip or a full turn shows as such)."""
    q = np.asarray(quaternion, float).reshape(-1, 4)
    if not q.size:
        return np.zeros((0, 3))
    return np.unwrap(np.array([euler_from_quat(x) for x in q]), axis=0)


@dataclass
class Trajectory:
    """Logged signals, one row per control tick. Units SI; quaternions (x, y, z, w).

    What every stack gives: time, the true state, the position setpoint in force (NaN when
    the run flies attitude/altitude references), the demand y_c = (T, tau) sent to the mixer,
    the rotor commands and thrusts, q_X and the saturation flags. What a stack tracks, where
    it has it (NaN otherwise):

    - ``attitude_sp`` (n, 4): the attitude its attitude loop tracked (the cascade's R_p, or the
      quaternion of an attitude/altitude reference); ``attitude_sp_new`` (n,): computed in that
      tick (the cascade runs every n-th tick and holds its output in between);
    - ``reference`` (n, 4): roll, pitch, yaw [rad] and altitude [m] an attitude/altitude
      controller tracked;
    - ``estimate_position`` (n, 3) [m], ``estimate_quaternion`` (n, 4): the controller's state
      estimate (a bag that does not record it: NaN);
    - ``stamp`` (n,): the stamp of the IMU sample the tick's command was computed from (the
      tick time without an IMU latency);
    - ``imu_gyro``, ``imu_accel`` (n, 3): that IMU sample [rad/s, m/s^2] (what the controller
      saw); ``rate_sp`` (n, 3) [rad/s] and ``rate_sp_stamp`` (n,): the rate loop's setpoint
      (the cascade's, held between cascade ticks) and its stamp; ``excitation`` (n, 3)
      [rad/s]: the identification multisine added to it (paper 001; NaN when off);
    - with a ground (docs/ground.md): ``land_stage`` (n,) text ``"<detector stage>/<flight
      phase>"`` per tick (None without a land detector), ``contact_events`` (the plant's
      :class:`~quad_sim.ground.ContactEvent` list) and ``ground_height`` [m].
    """

    variant: str
    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    quaternion: np.ndarray
    angular_velocity: np.ndarray
    yaw: np.ndarray
    position_sp: np.ndarray
    yaw_sp: np.ndarray
    demand: np.ndarray  # y_c sent to the mixer (4,)
    thrust_cmd: np.ndarray  # rotor commands [N]
    thrust_actual: np.ndarray  # rotor thrusts after the motor lag [N]
    q_x: np.ndarray
    saturated: np.ndarray  # bool per tick: any rotor at a bound
    thrust_max: np.ndarray
    step_time: float = 0.0
    stack: str = "cascade_rate"
    attitude_sp: np.ndarray | None = None
    attitude_sp_new: np.ndarray | None = None
    reference: np.ndarray | None = None
    estimate_position: np.ndarray | None = None
    estimate_quaternion: np.ndarray | None = None
    stamp: np.ndarray | None = None
    imu_gyro: np.ndarray | None = None
    imu_accel: np.ndarray | None = None
    rate_sp: np.ndarray | None = None
    rate_sp_stamp: np.ndarray | None = None
    excitation: np.ndarray | None = None
    land_stage: np.ndarray | None = None
    contact_events: tuple | None = None
    ground_height: float | None = None
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        n = int(np.asarray(self.t).size)
        if self.attitude_sp is None:
            self.attitude_sp = _nan(n, 4)
        if self.attitude_sp_new is None:
            self.attitude_sp_new = np.zeros(n, bool)
        if self.reference is None:
            self.reference = _nan(n, 4)
        if self.estimate_position is None:
            self.estimate_position = _nan(n, 3)
        if self.estimate_quaternion is None:
            self.estimate_quaternion = _nan(n, 4)
        if self.stamp is None:
            self.stamp = np.asarray(self.t, float)
        for name in ("imu_gyro", "imu_accel", "rate_sp", "excitation"):
            if getattr(self, name) is None:
                setattr(self, name, _nan(n, 3))
        if self.rate_sp_stamp is None:
            self.rate_sp_stamp = np.full(n, np.nan)

    @property
    def has_position_setpoint(self) -> bool:
        """Whether the run flew position setpoints (their metrics apply)."""
        return bool(self.t.size) and bool(np.all(np.isfinite(self.position_sp)))

    @property
    def has_reference(self) -> bool:
        """Whether an attitude/altitude controller's reference was recorded (at some tick)."""
        return bool(np.any(np.isfinite(self.reference[:, 0])))

    def select(self, rows: np.ndarray) -> Trajectory:
        """The trajectory of the ticks ``rows`` (a boolean mask); itself if all are taken."""
        rows = np.asarray(rows, bool)
        if rows.all():
            return self
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "_cache":
                continue
            if (isinstance(v, np.ndarray) and v.ndim >= 1 and v.shape[0] == rows.size
                    and f.name != "thrust_max"):
                v = v[rows]
            out[f.name] = v
        return Trajectory(**out)

    @property
    def euler(self) -> np.ndarray:
        """True ZYX Euler angles [rad] (n, 3), unwrapped."""
        if "euler" not in self._cache:
            self._cache["euler"] = euler_angles(self.quaternion)
        return self._cache["euler"]

    @property
    def euler_estimate(self) -> np.ndarray:
        """The estimate's ZYX Euler angles [rad] (n, 3), unwrapped (NaN where not recorded)."""
        if "euler_est" not in self._cache:
            q = self.estimate_quaternion
            self._cache["euler_est"] = (euler_angles(q) if np.all(np.isfinite(q))
                                        else np.full((q.shape[0], 3), np.nan))
        return self._cache["euler_est"]
