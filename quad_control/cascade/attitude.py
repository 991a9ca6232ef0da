"""Attitude loop of paper 000 (7): quaternion-error proportional law, as PX4's.

    q_e     = q^-1 (x) q_p                   (error rotation R^T R_p, expressed in body axes)
    omega^d = 2 K_{p,R} sgn(q_e,w) q_e,vec   [rad/s, body FLU]

The sign of the scalar part picks the shorter of the two rotations (at exactly 180 deg,
sgn(0) is taken as +1). The paper writes the argument as R_p^T R; its linearisation (12)
uses (phi_p - phi, ...), i.e. desired minus actual, which is what q^-1 (x) q_p gives.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from quad_control.interfaces import AttitudeController
from quad_sim.rotation import quat_conjugate, quat_multiply
from quad_sim.validation import InputError, check_vector

_REGISTRY: dict[str, Callable[..., AttitudeController]] = {}


def register(name: str):
    """Class decorator: make an attitude law available to :func:`make_attitude_controller`."""

    def deco(cls):
        _REGISTRY[name] = cls
        return cls

    return deco


def available() -> list[str]:
    return sorted(_REGISTRY)


def make_attitude_controller(name: str, kp, **options) -> AttitudeController:
    """Build a registered attitude law with gains ``kp`` (3,) [1/s] and check it against
    :class:`~quad_control.interfaces.AttitudeController`."""
    if name not in _REGISTRY:
        raise InputError(f"attitude law: {name!r} unknown, allowed: {available()}")
    law = _REGISTRY[name](kp, **options)
    if not isinstance(law, AttitudeController):
        raise TypeError(f"attitude law {name!r} does not satisfy the AttitudeController interface")
    return law


@register("paper000")
class AttitudeControl:
    """omega^d = 2 K sgn(q_e0) q_e_vec (no feed-forward, no rate limits).

    Parameters
    ----------
    kp : array_like (3,)
        Diagonal of K_{p,R} [1/s].
    """

    name = "paper000"

    def __init__(self, kp) -> None:
        self.kp = check_vector("attitude.kp", kp, 3, 0.0, 1e3)

    def update(self, attitude: np.ndarray, attitude_sp: np.ndarray,
               yaw_rate_ff: float = 0.0) -> np.ndarray:
        """Body-rate setpoint [rad/s] from the current and desired quaternions (x, y, z, w)."""
        q = np.asarray(attitude, float)
        qp = np.asarray(attitude_sp, float)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qp))):
            raise InputError("attitude: quaternions must be finite")
        for name, v in (("attitude", q), ("attitude setpoint", qp)):
            n = float(np.linalg.norm(v))
            if abs(n - 1.0) > 1e-3:
                raise InputError(f"{name}: quaternion norm {n:.6g}, allowed 1 +- 1e-3")
        qe = quat_multiply(quat_conjugate(q), qp)
        sgn = 1.0 if qe[3] >= 0.0 else -1.0
        return 2.0 * self.kp * sgn * qe[:3]


__all__ = ["AttitudeControl", "available", "make_attitude_controller", "register"]
