"""The bounds every chain message is held to, defined once (pure Python, numpy only).

A consumer refuses a message outside these bounds (:mod:`quad_control.nodes.inputs`), and the
producer of that message saturates its output to the same bounds (the stages of
:mod:`quad_control.loop.stages`, the mixer's q_X, the simulator's published truth): a producer
never emits what its consumer refuses. One tolerance per quantity: the input check of a unit
quaternion and the estimator use :data:`QUAT_NORM_TOL`, and the stamp checks of every node use
:data:`MAX_GAP_S` and :data:`LEAD_S`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: | |q| - 1 | allowed for a unit quaternion anywhere (mo-cap, odometry, setpoints,
#: references, the estimator's mo-cap input) [-]
QUAT_NORM_TOL = 1e-3
#: Largest step [s] between two accepted stamps of one stream, and how far a stamp may lie
#: from the node's clock (a node's clock is the newest accepted stamp of its driving stream).
MAX_GAP_S = 1.0
#: Largest step [s] ahead that one message may move a stream's accepted clock, and how far a
#: stamp may lie ahead of the node's clock. A larger step ahead is taken only when the
#: following samples confirm it (:class:`quad_control.nodes.inputs.StampGate`).
LEAD_S = 0.1

# Sizes of what users write (parameter files, scenario and variant files, parameter values):
# larger inputs are refused at once, naming the file or key and the limit.
#: a YAML file read by :func:`quad_control.yaml_load.load_yaml_file` [bytes] (256 KiB: a few
#: thousand setpoints; the pure-Python YAML parser takes seconds per MiB)
MAX_FILE_BYTES = 256 * 1024
#: characters of a string parameter (PATH_MAX: names and paths)
MAX_STRING_CHARS = 4096
#: entries of an array parameter (20 000 setpoints of 5 numbers)
MAX_ARRAY_ENTRIES = 100_000


@dataclass(frozen=True)
class Limits:
    """Plausible ranges of the quantities on the chain's topics (SI units). A value outside
    is refused by its consumer as a sensor or transport fault; its producer saturates to it."""

    #: body rate [rad/s]: 2000 deg/s, the full scale of a flight-controller gyro
    gyro_max: float = 35.0
    #: specific force [m/s^2]: 16 g, the full scale of a flight-controller accelerometer
    accel_max: float = 16 * 9.81
    #: position [m] in ``world`` (the bounds of ``dynamics_sim.initial_position``)
    position_max: float = 1000.0
    #: | |q| - 1 | of a unit quaternion
    quat_norm_tol: float = QUAT_NORM_TOL
    #: body-rate setpoint [rad/s]
    rate_sp_max: float = 35.0
    #: a wrench (demand, q_X) bound as a multiple of the airframe's total thrust / torque
    wrench_factor: float = 10.0
    #: ground truth: body rate [rad/s], specific force [m/s^2], position and velocity
    #: [m, m/s] (a rigid body can leave the sensor ranges; only absurd values are refused)
    truth_gyro_max: float = 1000.0
    truth_accel_max: float = 1e4
    truth_position_max: float = 1e6


LIMITS = Limits()


def wrench_bounds(airframe, lim: Limits = LIMITS) -> tuple[float, float]:
    """(force [N], torque [N m]) bounds of a demand or q_X: ``wrench_factor`` x the total
    thrust and x the total thrust at the longest arm (at least 0.1 m)."""
    total = float(np.sum(airframe.thrust_max))
    arm = max(float(np.linalg.norm(np.asarray(r.position)[:2])) for r in airframe.rotors)
    return lim.wrench_factor * total, lim.wrench_factor * total * max(arm, 0.1)


def clamp(x: float, lo: float, hi: float) -> float:
    """``x`` within [lo, hi] (``x`` itself, bit for bit, when inside)."""
    return lo if x < lo else hi if x > hi else x


def clamp_vec(v: np.ndarray, bound: float) -> np.ndarray:
    """``v`` with every entry within +-``bound`` (``v`` itself when every entry is inside)."""
    vals = v.tolist() if type(v) is np.ndarray else list(v)
    if all(-bound <= x <= bound for x in vals):
        return v
    return np.array([clamp(x, -bound, bound) for x in vals], dtype=float)  # NaN stays NaN


def clamp_wrench(w: np.ndarray, force_max: float, torque_max: float) -> np.ndarray:
    """A body wrench (f_x, f_y, f_z [N], tau (3) [N m]) within +-``force_max`` /
    +-``torque_max`` per axis (``w`` itself when inside)."""
    vals = w.tolist()
    if all(-force_max <= x <= force_max for x in vals[:3]) and \
            all(-torque_max <= x <= torque_max for x in vals[3:]):
        return w
    return np.concatenate([clamp_vec(np.asarray(vals[:3]), force_max),
                           clamp_vec(np.asarray(vals[3:]), torque_max)])


__all__ = ["LEAD_S", "LIMITS", "MAX_ARRAY_ENTRIES", "MAX_FILE_BYTES", "MAX_GAP_S",
           "MAX_STRING_CHARS", "QUAT_NORM_TOL", "Limits", "clamp", "clamp_vec", "clamp_wrench",
           "wrench_bounds"]
