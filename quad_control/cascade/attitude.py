"""Attitude laws: paper 000 (7) (``paper000``, the default) and PX4's ``AttitudeControl`` (``px4``).

**paper000**, the quaternion-error proportional law of paper 000 (7):

    q_e     = q^-1 (x) q_p                   (error rotation R^T R_p, expressed in body axes)
    omega^d = 2 K_{p,R} sgn(q_e,w) q_e,vec   [rad/s, body FLU]

The sign of the scalar part picks the shorter of the two rotations (at exactly 180 deg,
sgn(0) is taken as +1). The paper writes the argument as R_p^T R; its linearisation (12)
uses (phi_p - phi, ...), i.e. desired minus actual, which is what q^-1 (x) q_p gives. It has no
yaw de-prioritisation; optional per-axis rate limits (``rate_max``, default off) clamp omega^d.

**px4**, written anew after PX4's ``AttitudeControl::update`` (PX4-Autopilot
``src/modules/mc_att_control/AttitudeControl/AttitudeControl.cpp``, the v1.14/v1.15 algorithm,
read at yuxuan20230525/PX4-Autopilot 3e99bd0b and ANCL/PX4-Autopilot b50690b3; tests after
``AttitudeControlTest.cpp``, lectronuser/PX4-Autopilot 7abef0bc), in this package's frames (the
algorithm is frame-free: "thrust axis" is the body z axis, yaw is about world z, except for
two choices PX4 makes on its own components, see below):

1. tilt first: q_red = (shortest rotation taking the body z axis e_z = R e3 to the desired
   e_z,d = R_p e3, in world axes) (x) q, the desired attitude reached by tilting only;
2. yaw blended with the yaw weight w (``MC_YAW_WEIGHT``): q_dyaw = canon(q_red^-1 (x) q_p) (a
   pure rotation about z), q_d = q_red (x) (cos(w acos q_dyaw,w), 0, 0, sin(w asin q_dyaw,z));
3. omega^d = K' 2 canon(q^-1 (x) q_d)_vec, with K' = K but the yaw gain divided by w (PX4
   compensates the yaw weight, so a small pure yaw error still sees K_yaw);
4. yaw-rate feed-forward: + R^T e3 psi_dot_ff (world-z rate in body axes);
5. clamp each axis to +-rate_max (``MC_ROLLRATE_MAX``, ``MC_PITCHRATE_MAX``, ``MC_YAWRATE_MAX``).

canon is PX4's ``canonical()`` (the first of (w, x, y, z) whose magnitude exceeds FLT_EPSILON
made positive) applied in PX4's frame: both canonicalised rotations are in body axes, and PX4's
body frame is FRD, where y and z are the negated FLU y and z (:func:`_canonical_frd`). The
frame matters only when w and x are both within FLT_EPSILON of 0, e.g. a yaw error within
1.37e-5 deg of 180 deg or a 180 deg pitch error: there the sign of z (or y) decides the way
to turn, and applied to the FLU components (as this law did before, CHANGELOG.md) it
turned the other way from PX4. The other choice is the 180 deg axis of step 1 for exactly
opposite thrust axes, which PX4 takes from the NED components of e_z (ties included,
:func:`shortest_rotation` with ``ned=True``). Everything else is frame-free, so the law equals
PX4's on the same physical situation (``test/test_attitude_px4.py`` runs a transcription of
PX4's ``update`` in NED/FRD against it).

PX4's defaults (v1.15 and the releases before it): ``MC_ROLL_P`` = ``MC_PITCH_P`` = 6.5,
``MC_YAW_P`` = 2.8 [1/s], ``MC_YAW_WEIGHT`` = 0.4, ``MC_ROLLRATE_MAX`` = ``MC_PITCHRATE_MAX`` =
220 deg/s, ``MC_YAWRATE_MAX`` = 200 deg/s (:data:`PX4_DEFAULTS`; PX4-Autopilot PR #24968,
merged June 2025, lowered ``MC_ROLL_P`` / ``MC_PITCH_P`` to 4.0 on main). The
``cascade_controller`` node passes its ``kp_att`` (the paper's 8, 8, 4 by default, so that the
two laws differ in structure only; the ``px4_defaults`` variant sets PX4's),
``px4.yaw_weight``, ``px4.rate_max`` and, with ``yaw_rate_ff``, the setpoint's yaw rate.

Both laws give the same omega^d for q and -q (attitude or setpoint): the error is made canonical.
"""

from __future__ import annotations

import math

import numpy as np

from quad_control.interfaces import AttitudeController
from quad_control.params import Param
from quad_control.registry import Registry
from quad_sim.rotation import quat_conjugate, quat_multiply, quat_to_rot
from quad_sim.validation import InputError, check_range, check_vector

#: The registered attitude laws (``cascade_controller.attitude_law``). A law is registered with
#: a factory ``factory(kp, **options)``: ``kp`` (3,) [1/s] and the law's options in the units
#: of its table (the node parameters ``<law>.<option>``); the factory parses them.
ATTITUDE_LAWS: Registry[AttitudeController] = Registry("attitude law", AttitudeController,
                                                       "cascade_controller.attitude_law")
register = ATTITUDE_LAWS.register


def available() -> list[str]:
    return ATTITUDE_LAWS.names()


def make_attitude_controller(name: str, kp, **options) -> AttitudeController:
    """Build a registered attitude law with gains ``kp`` (3,) [1/s] and its ``options`` (in
    the units of its parameter table) and check it against
    :class:`~quad_control.interfaces.AttitudeController`."""
    return ATTITUDE_LAWS.make(name, kp, **options)


def _check_quaternions(q, qp) -> tuple[np.ndarray, np.ndarray]:
    q = np.asarray(q, float)
    qp = np.asarray(qp, float)
    if q.shape != (4,) or qp.shape != (4,):
        raise InputError(f"attitude: quaternions must have 4 entries, got {q.shape}, {qp.shape}")
    if not (np.isfinite(q).all() and np.isfinite(qp).all()):
        raise InputError("attitude: quaternions must be finite")
    for name, v in (("attitude", q), ("attitude setpoint", qp)):
        n = math.sqrt(v.dot(v))  # np.linalg.norm(v), bit for bit
        if abs(n - 1.0) > 1e-3:
            raise InputError(f"{name}: quaternion norm {n:.6g}, allowed 1 +- 1e-3")
    return q, qp


def _rate_limit(rate_max) -> np.ndarray | None:
    """Per-axis limits [rad/s] (3,), or None (no limit) for None or all zeros; a zero entry
    leaves that axis unlimited."""
    if rate_max is None:
        return None
    r = check_vector("attitude.rate_max", rate_max, 3, 0.0, 1e4)
    if not np.any(r > 0.0):
        return None
    return np.where(r > 0.0, r, np.inf)


class AttitudeControl:
    """omega^d = 2 K sgn(q_e0) q_e_vec (no feed-forward; rate limits optional, default off).

    Parameters
    ----------
    kp : array_like (3,)
        Diagonal of K_{p,R} [1/s].
    rate_max : array_like (3,), optional
        Clamp of omega^d per body axis [rad/s]; None or zeros (the default): no limit, the law
        of the paper exactly.
    """

    name = "paper000"

    def __init__(self, kp, rate_max=None) -> None:
        self.kp = check_vector("attitude.kp", kp, 3, 0.0, 1e3)
        self.rate_max = _rate_limit(rate_max)

    def update(self, attitude: np.ndarray, attitude_sp: np.ndarray,
               yaw_rate_ff: float = 0.0) -> np.ndarray:
        """Body-rate setpoint [rad/s] from the current and desired quaternions (x, y, z, w)."""
        q, qp = _check_quaternions(attitude, attitude_sp)
        qx, qy, qz, qw = q.tolist()
        ex, ey, ez, ew = quat_multiply((-qx, -qy, -qz, qw), qp).tolist()
        sgn = 1.0 if ew >= 0.0 else -1.0
        kx, ky, kz = self.kp.tolist()
        # 2 K sgn q_e,vec, in the order of the array expression ((2 K) sgn) q_e,vec
        rate = np.array([2.0 * kx * sgn * ex, 2.0 * ky * sgn * ey, 2.0 * kz * sgn * ez])
        if self.rate_max is not None:
            rate = np.clip(rate, -self.rate_max, self.rate_max)
        return rate


#: PX4's defaults (mc_att_control_params.c): gains [1/s], yaw weight [-], rate limits [rad/s]
PX4_DEFAULTS = {
    "kp": (6.5, 6.5, 2.8),                                     # MC_ROLL_P, MC_PITCH_P, MC_YAW_P
    "yaw_weight": 0.4,                                         # MC_YAW_WEIGHT
    "rate_max": tuple(math.radians(x) for x in (220.0, 220.0, 200.0)),  # MC_*RATE_MAX
}


def _px4_axis(a0: float, a1: float, a2: float) -> int:
    """Index of the axis PX4's ``Quaternion(src, dst)`` takes for opposite vectors, from the
    magnitudes (a0, a1, a2) of ``src``'s components: the smallest, ties to the later axis."""
    if a0 < a1:
        return 0 if a0 < a2 else 2
    return 1 if a1 < a2 else 2


#: PX4's world NED axes x, y, z as ENU vectors (north = ENU y, east = ENU x, down = -ENU z)
_NED_AXES_IN_ENU = ((0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, -1.0))
_ENU_AXES = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def shortest_rotation(src: np.ndarray, dst: np.ndarray, eps: float = 1e-5,
                      ned: bool = False) -> np.ndarray:
    """Quaternion (x, y, z, w) of the shortest rotation taking ``src`` to ``dst`` (PX4's
    ``Quaternion(src, dst)``: half-way construction; for opposite vectors, 180 deg about an
    axis normal to ``src``, ``src`` crossed with the coordinate axis of its smallest component,
    ties going to the later axis).

    ``ned``: ``src`` and ``dst`` are world ENU vectors and the axis for opposite vectors is the
    one PX4 picks on their NED components (x and y swapped, z negated), so that the rotation
    is PX4's on the same physical vectors. The choice differs from the one on the ENU
    components only on a tie |src_x| = |src_y| < |src_z|: on ENU components the tie goes to
    ENU y, on NED components to NED y = east = ENU x. Every other branch is frame-free."""
    cr = np.cross(src, dst)
    dt = float(src @ dst)
    if np.linalg.norm(cr) < eps and dt < 0.0:
        a = np.abs(src)
        if ned:
            axis = np.array(_NED_AXES_IN_ENU[_px4_axis(a[1], a[0], a[2])])
        else:
            axis = np.array(_ENU_AXES[_px4_axis(a[0], a[1], a[2])])
        w = 0.0
        cr = np.cross(src, axis)
    else:
        w = dt + math.sqrt(float(src @ src) * float(dst @ dst))
    q = np.array([cr[0], cr[1], cr[2], w])
    return q / np.linalg.norm(q)


_FLT_EPSILON = float(np.finfo(np.float32).eps)


def _canonical_frd(q: np.ndarray) -> np.ndarray:
    """PX4's ``canonical()`` applied in PX4's body frame FRD to a body-axes rotation ``q``
    (x, y, z, w) expressed in FLU; the result in FLU.

    From FLU to FRD a body-axes rotation keeps w and x and negates y and z (conjugation by
    180 deg about x), so PX4 decides on (w, x, -y, -z): the first whose magnitude exceeds
    ``FLT_EPSILON`` is made positive. Deciding on the FLU components as given (what this law
    did before) differs only when |w| <= FLT_EPSILON and |x| <= FLT_EPSILON, so that y or z
    decides: a rotation within 2 asin(FLT_EPSILON) = 2.4e-7 rad (1.37e-5 deg) of 180 deg
    about an axis (nearly) normal to body x, e.g. a yaw error of 180 deg. There the two turn
    opposite ways. Negating is exact: the decision is bit for bit PX4's on FRD components."""
    for c in (q[3], q[0], -q[1], -q[2]):
        if abs(c) > _FLT_EPSILON:
            return q if c > 0.0 else -q
    return q


class PX4AttitudeControl:
    """PX4's ``AttitudeControl``: tilt first, yaw weighted, yaw-rate feed-forward, rate limits.

    Parameters
    ----------
    kp : array_like (3,)
        Gains roll, pitch, yaw [1/s] (``MC_ROLL_P``, ``MC_PITCH_P``, ``MC_YAW_P``); the yaw
        gain is divided by the yaw weight inside, as PX4 does.
    yaw_weight : float
        ``MC_YAW_WEIGHT`` in [0, 1] (PX4's default 0.4).
    rate_max : array_like (3,), optional
        Clamp per body axis [rad/s]; default PX4's 220, 220, 200 deg/s. None or zeros: none.
    """

    name = "px4"

    def __init__(self, kp, yaw_weight: float = PX4_DEFAULTS["yaw_weight"],
                 rate_max=PX4_DEFAULTS["rate_max"]) -> None:
        self.yaw_weight = min(max(check_range("attitude.yaw_weight", yaw_weight, 0.0, 1.0),
                                  0.0), 1.0)
        self.kp = kp
        self.rate_max = _rate_limit(rate_max)

    @property
    def kp(self) -> np.ndarray:
        """The gains as given (roll, pitch, yaw) [1/s]."""
        return self._kp

    @kp.setter
    def kp(self, kp) -> None:
        self._kp = check_vector("attitude.kp", kp, 3, 0.0, 1e3)
        self._gain = self._kp.copy()
        if self.yaw_weight > 1e-4:  # compensate the yaw weight rescaling the output
            self._gain[2] /= self.yaw_weight

    def update(self, attitude: np.ndarray, attitude_sp: np.ndarray,
               yaw_rate_ff: float = 0.0) -> np.ndarray:
        """Body-rate setpoint [rad/s] from the current and desired quaternions (x, y, z, w) and
        the yaw-rate feed-forward [rad/s] about world z."""
        q, qd = _check_quaternions(attitude, attitude_sp)
        ff = float(yaw_rate_ff)
        if not math.isfinite(ff):
            raise InputError(f"attitude.yaw_rate_ff: {ff} is not finite")
        R = quat_to_rot(q)
        e_z = R[:, 2]
        e_z_d = quat_to_rot(qd)[:, 2]
        q_red = shortest_rotation(e_z, e_z_d, ned=True)  # PX4's axis for opposite e_z
        if abs(q_red[0]) > 1.0 - 1e-5 or abs(q_red[1]) > 1.0 - 1e-5:
            # thrust axes exactly opposite: full attitude control (PX4's corner case)
            q_red = qd
        else:
            q_red = quat_multiply(q_red, q)  # the tilt, in world axes, applied to q
        q_dyaw = _canonical_frd(quat_multiply(quat_conjugate(q_red), qd))
        cw = min(max(q_dyaw[3], -1.0), 1.0)
        sz = min(max(q_dyaw[2], -1.0), 1.0)
        w = self.yaw_weight
        q_d = quat_multiply(q_red, np.array([0.0, 0.0, math.sin(w * math.asin(sz)),
                                             math.cos(w * math.acos(cw))]))
        qe = _canonical_frd(quat_multiply(quat_conjugate(q), q_d))
        rate = 2.0 * qe[:3] * self._gain
        rate = rate + R[2, :] * ff  # world z in body axes (row 3 of R = R^T e3)
        if self.rate_max is not None:
            rate = np.clip(rate, -self.rate_max, self.rate_max)
        return rate


@register("paper000", description="Attitude law paper000 (attitude_law: paper000).", params=(
    Param("rate_max", "float_array", [0.0, 0.0, 0.0], "deg/s",
          "attitude_law paper000: body-rate setpoint limits roll, pitch, yaw; 0 = no limit "
          "(the default: the paper's law exactly)", False, 0.0, 1e5, length=3),))
def paper000_law(kp, rate_max=(0.0, 0.0, 0.0)) -> AttitudeControl:
    """The paper's law from its options: ``rate_max`` [deg/s] (zeros: no limit)."""
    r = check_vector("paper000.rate_max", rate_max, 3, 0.0, 1e5)
    return AttitudeControl(kp, rate_max=np.radians(r) if np.any(r > 0.0) else None)


@register("px4", description="Attitude law px4, after PX4's AttitudeControl (attitude_law: px4).",
          params=(
    Param("yaw_weight", "float", 0.4, "-",
          "attitude_law px4: MC_YAW_WEIGHT, yaw de-prioritisation against roll/pitch (PX4's "
          "default 0.4)", False, 0.0, 1.0),
    Param("rate_max", "float_array", [220.0, 220.0, 200.0], "deg/s",
          "attitude_law px4: MC_ROLLRATE_MAX, MC_PITCHRATE_MAX, MC_YAWRATE_MAX (PX4's "
          "defaults 220, 220, 200); 0 = no limit", False, 0.0, 1e5, length=3)))
def px4_law(kp, yaw_weight=PX4_DEFAULTS["yaw_weight"], rate_max=(220.0, 220.0, 200.0)
            ) -> PX4AttitudeControl:
    """PX4's law from its options: ``yaw_weight`` [-], ``rate_max`` [deg/s]."""
    yw = check_range("px4.yaw_weight", yaw_weight, 0.0, 1.0)
    r = check_vector("px4.rate_max", rate_max, 3, 0.0, 1e5)
    return PX4AttitudeControl(kp, yaw_weight=yw, rate_max=np.radians(r))


__all__ = ["ATTITUDE_LAWS", "PX4_DEFAULTS", "AttitudeControl", "PX4AttitudeControl", "available",
           "make_attitude_controller", "register", "shortest_rotation"]
