"""The one record of a run that every report reads: in-process runs and bags both become a
:class:`Trajectory` (one row per control tick, SI units, quaternions (x, y, z, w))."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Trajectory:
    """Logged signals, one row per rate-loop tick. Units SI; quaternions (x, y, z, w)."""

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
