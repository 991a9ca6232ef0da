"""PX4's attitude law (quad_control/cascade/attitude.py, ``px4``) against PX4's own tests, the
optional rate limits of the paper's law, and the cascade's parameters for both.

Ported from PX4-Autopilot ``src/modules/mc_att_control/AttitudeControl/AttitudeControlTest.cpp``
(the v1.14/v1.15 test, read at lectronuser/PX4-Autopilot 7abef0bc3112bce84694ee8bb5fe9ca62a58040c
and yuxuan20230525/PX4-Autopilot 3e99bd0b3a9f6b617a5993b44ce970f7e5f18bab): AllZeroCase,
AttitudeControlConvergence (gains 0.5, 0.6, 0.3, yaw weight 0.4, rate limit 100 rad/s, the eight
quaternions, every pair, with the state negated after every step against unwinding) and
YawWeightScaling (gains 6.5, 6.5, 2.8, yaw weight 0.4 and 0). PX4 writes quaternions (w, x, y, z);
here they are (x, y, z, w). The algorithm: ``AttitudeControl.cpp`` of the same versions.

Then PX4 in its own frames: ``AttitudeControl::update`` and the ``matrix::Quaternion`` functions
it calls transcribed in NED/FRD, run on the same physical situations (random attitudes, the
ported quaternions, yaw errors within 1.37e-5 deg of 180 deg, a 180 deg pitch error, opposite
thrust axes with a tie) and compared with the law in ENU/FLU.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from quad_control.cascade import Cascade, CascadeParams
from quad_control.cascade.attitude import (
    PX4_DEFAULTS,
    AttitudeControl,
    PX4AttitudeControl,
    make_attitude_controller,
)
from quad_control.config import default_params
from quad_control.schema import check
from quad_sim.rotation import (
    quat_conjugate,
    quat_exp,
    quat_from_euler,
    quat_multiply,
    quat_to_rot,
)
from quad_sim.validation import InputError

IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])


def _q(w, x, y, z) -> np.ndarray:
    """PX4's Quatf(w, x, y, z), normalised, as (x, y, z, w)."""
    q = np.array([x, y, z, w], float)
    return q / np.linalg.norm(q)


def _canonical(q: np.ndarray) -> np.ndarray:
    for c in (q[3], q[0], q[1], q[2]):
        if abs(c) > 1e-7:
            return q if c > 0 else -q
    return q


def _rotvec_quat(v: np.ndarray) -> np.ndarray:
    """PX4's Quatf(AxisAnglef(v)): the rotation by |v| about v."""
    return quat_exp(np.asarray(v, float)) if np.linalg.norm(v) > 1e-10 else IDENTITY.copy()


def test_px4_all_zero_case():
    law = PX4AttitudeControl([0.0, 0.0, 0.0])
    np.testing.assert_array_equal(law.update(IDENTITY, IDENTITY), np.zeros(3))
    law = make_attitude_controller("px4", PX4_DEFAULTS["kp"])
    np.testing.assert_array_equal(law.update(IDENTITY, IDENTITY), np.zeros(3))


PX4_QUATS = [
    _q(1, 0, 0, 0), _q(0, 1, 0, 0), _q(0, 0, 1, 0), _q(0, 0, 0, 1),
    _q(0.698, 0.024, -0.681, -0.220), _q(-0.820, -0.313, 0.225, -0.423),
    _q(0.599, -0.172, 0.755, -0.204), _q(0.216, -0.662, 0.290, -0.656),
]


@pytest.mark.parametrize("i", range(8))
@pytest.mark.parametrize("j", range(8))
def test_px4_attitude_control_convergence(i, j):
    law = PX4AttitudeControl([0.5, 0.6, 0.3], yaw_weight=0.4, rate_max=[100.0] * 3)
    state, goal = PX4_QUATS[i].copy(), PX4_QUATS[j]
    rate = np.full(3, 1000.0)
    steps = 100
    while steps > 0:
        new = law.update(state, goal)
        state = quat_multiply(state, _rotvec_quat(new))
        state = -state / np.linalg.norm(state)  # antipodal states against unwinding
        if np.linalg.norm(new) >= np.linalg.norm(rate):
            break
        rate = new
        steps -= 1
    np.testing.assert_allclose(_canonical(state), _canonical(goal), atol=1e-4)
    assert steps > 0


def test_px4_yaw_weight_scaling():
    yaw_gain, yaw_sp = 2.8, 0.1
    pure_yaw = np.array([0.0, 0.0, math.sin(yaw_sp / 2), math.cos(yaw_sp / 2)])
    law = PX4AttitudeControl([6.5, 6.5, yaw_gain], yaw_weight=0.4, rate_max=[1000.0] * 3)
    rate = law.update(IDENTITY, pure_yaw)
    np.testing.assert_array_equal(rate[:2], [0.0, 0.0])
    assert rate[2] == pytest.approx(yaw_sp * yaw_gain, abs=1e-4)
    law = PX4AttitudeControl([6.5, 6.5, yaw_gain], yaw_weight=0.0, rate_max=[1000.0] * 3)
    rate = law.update(IDENTITY, pure_yaw)
    np.testing.assert_array_equal(rate, np.zeros(3))  # no actuation, no NaN


# --------------------------------------------------------------------------------------------
def _random_quats(rng, n):
    out = rng.normal(size=(n, 4))
    return out / np.linalg.norm(out, axis=1)[:, None]


def test_px4_law_with_yaw_weight_1_and_no_limit_is_the_full_quaternion_law():
    rng = np.random.default_rng(5)
    kp = [6.5, 6.5, 2.8]
    px4 = PX4AttitudeControl(kp, yaw_weight=1.0, rate_max=None)
    paper = AttitudeControl(kp)
    for q, qp in zip(_random_quats(rng, 200), _random_quats(rng, 200), strict=True):
        np.testing.assert_allclose(px4.update(q, qp), paper.update(q, qp), atol=1e-9)


def test_px4_tilt_first_for_a_90_deg_yaw_plus_10_deg_roll_error():
    """The issue's case: the paper's law couples the yaw error into roll/pitch; PX4's with yaw
    weight 0 commands the tilt only, and with 0.4 keeps roll/pitch closer to the tilt."""
    qp = quat_from_euler(math.radians(10.0), 0.0, math.radians(90.0))
    kp = [8.0, 8.0, 4.0]
    tilt = 2 * kp[0] * math.sin(math.radians(10.0) / 2)  # roll rate of the tilt alone
    w0 = PX4AttitudeControl(kp, yaw_weight=0.0, rate_max=None).update(IDENTITY, qp)
    assert w0[2] == pytest.approx(0.0, abs=1e-12)
    assert np.hypot(w0[0], w0[1]) == pytest.approx(tilt, rel=1e-9)
    paper = AttitudeControl(kp).update(IDENTITY, qp)
    w4 = PX4AttitudeControl(kp, yaw_weight=0.4, rate_max=None).update(IDENTITY, qp)

    def angle_to_tilt(w):  # between the roll/pitch command and the tilt-only direction
        c = (w[:2] @ w0[:2]) / (np.linalg.norm(w[:2]) * np.linalg.norm(w0[:2]))
        return math.degrees(math.acos(min(1.0, c)))

    assert angle_to_tilt(paper) == pytest.approx(45.0, abs=0.5)  # yaw coupled into roll/pitch
    assert angle_to_tilt(w4) < 20.0
    assert np.linalg.norm(w4[:2]) == pytest.approx(tilt, rel=0.05)


@pytest.mark.parametrize("law", ["paper000", "px4"])
def test_quaternion_sign_flips_give_the_same_rates(law):
    rng = np.random.default_rng(9)
    c = make_attitude_controller(law, [8.0, 8.0, 4.0])
    for q, qp in zip(_random_quats(rng, 200), _random_quats(rng, 200), strict=True):
        r = c.update(q, qp)
        for a, b in ((q, -qp), (-q, qp), (-q, -qp)):
            np.testing.assert_allclose(c.update(a, b), r, atol=1e-12)


def test_px4_rate_limits_default_to_px4s():
    law = make_attitude_controller("px4", [6.5, 6.5, 2.8])
    np.testing.assert_allclose(law.rate_max, np.radians([220.0, 220.0, 200.0]))
    assert law.yaw_weight == 0.4
    big = quat_from_euler(math.radians(120.0), math.radians(-100.0), math.radians(170.0))
    r = law.update(IDENTITY, big)
    assert np.all(np.abs(r) <= law.rate_max + 1e-12)
    assert np.any(np.isclose(np.abs(r), law.rate_max))


def test_px4_yaw_rate_feed_forward_is_about_world_z():
    law = PX4AttitudeControl([6.5, 6.5, 2.8])
    np.testing.assert_allclose(law.update(IDENTITY, IDENTITY, 0.5), [0.0, 0.0, 0.5], atol=1e-15)
    tilt = 0.5
    q = quat_from_euler(0.0, tilt, 0.0)
    r = law.update(q, q, 0.5)
    np.testing.assert_allclose(r, [-math.sin(tilt) * 0.5, 0.0, math.cos(tilt) * 0.5],
                               atol=1e-12)
    with pytest.raises(InputError, match="yaw_rate_ff"):
        law.update(q, q, float("nan"))


def test_paper_law_rate_limits_are_optional_and_default_off():
    rng = np.random.default_rng(1)
    kp = np.array([8.0, 8.0, 4.0])
    default = AttitudeControl(kp)
    assert default.rate_max is None
    assert AttitudeControl(kp, rate_max=[0.0, 0.0, 0.0]).rate_max is None
    limited = AttitudeControl(kp, rate_max=[1.0, 1.0, 0.5])
    for q, qp in zip(_random_quats(rng, 100), _random_quats(rng, 100), strict=True):
        qe = quat_multiply(quat_conjugate(q), qp)
        exact = 2.0 * kp * (1.0 if qe[3] >= 0 else -1.0) * qe[:3]  # paper 000 (7)
        np.testing.assert_array_equal(default.update(q, qp), exact)  # bit for bit
        np.testing.assert_array_equal(limited.update(q, qp),
                                      np.clip(exact, [-1, -1, -0.5], [1, 1, 0.5]))


@pytest.mark.parametrize("law", ["paper000", "px4"])
def test_bad_quaternions_are_refused(law):
    c = make_attitude_controller(law, [8.0, 8.0, 4.0])
    for bad in ([float("nan"), 0, 0, 1], [0, 0, 0, float("inf")], [0, 0, 0, 2.0]):
        with pytest.raises(InputError):
            c.update(IDENTITY, np.array(bad, float))
        with pytest.raises(InputError):
            c.update(np.array(bad, float), IDENTITY)


# --------------------------------------------------------------------------------------------
def test_cascade_builds_the_law_from_its_parameters(x500):
    p = default_params("cascade_controller")
    c = Cascade(CascadeParams.from_params(p), x500)
    assert isinstance(c.attitude, AttitudeControl) and c.attitude.rate_max is None
    p2 = check("cascade_controller", {**p, "attitude_law": "px4", "px4.yaw_weight": 0.3,
                                      "px4.rate_max": [100.0, 100.0, 50.0]})
    c2 = Cascade(CascadeParams.from_params(p2), x500)
    assert isinstance(c2.attitude, PX4AttitudeControl)
    assert c2.attitude.yaw_weight == 0.3
    np.testing.assert_allclose(c2.attitude.rate_max, np.radians([100.0, 100.0, 50.0]))
    # a runtime change: new gains and limits, the law kept; another law is refused
    p3 = {**p2, "kp_att": [6.5, 6.5, 2.8], "px4.rate_max": [220.0, 220.0, 200.0]}
    c2.set_gains(CascadeParams.from_params(p3))
    np.testing.assert_allclose(c2.attitude.kp, [6.5, 6.5, 2.8])
    np.testing.assert_allclose(c2.attitude.rate_max, np.radians([220.0, 220.0, 200.0]))
    with pytest.raises(InputError, match="attitude_law"):
        c2.set_gains(CascadeParams.from_params(p))
    p4 = check("cascade_controller", {**p, "paper000.rate_max": [90.0, 90.0, 45.0]})
    c4 = Cascade(CascadeParams.from_params(p4), x500)
    np.testing.assert_allclose(c4.attitude.rate_max, np.radians([90.0, 90.0, 45.0]))


def test_cascade_yaw_rate_feed_forward_is_off_by_default_and_as_px4s(x500):
    """yaw_rate_ff: the setpoint's yaw rate goes to the law (PX4: trajectory_setpoint.yawspeed,
    NaN -> 0); a yaw step without a rate gets none (PX4 does not differentiate the setpoint)."""
    p = default_params("cascade_controller")
    assert p["yaw_rate_ff"] is False and CascadeParams.from_params(p).yaw_rate_ff is False
    base = check("cascade_controller", {**p, "attitude_law": "px4", "kp_att": [6.5, 6.5, 2.8]})
    on_p = CascadeParams.from_params({**base, "yaw_rate_ff": True})
    ref, off, on = (Cascade(CascadeParams.from_params(base), x500),
                    Cascade(CascadeParams.from_params(base), x500), Cascade(on_p, x500))
    q = quat_from_euler(0.05, -0.03, 0.3)
    x, v, sp = np.array([0.0, 0.0, 1.0]), np.array([0.1, 0.0, 0.0]), np.array([0.2, 0.1, 1.1])
    R = quat_to_rot(q)
    # yaw 0.3 rad, then a step to 1.0 rad: no rate given (NaN or 0), no feed-forward, on or off
    for yaw, rate in ((0.3, math.nan), (0.3, 0.0), (1.0, math.nan), (1.0, 0.0), (1.0, 0.4)):
        r_ref = ref.update(x, v, q, sp, yaw).rate_sp
        r_off = off.update(x, v, q, sp, yaw, rate).rate_sp
        r_on = on.update(x, v, q, sp, yaw, rate).rate_sp
        np.testing.assert_array_equal(r_off, r_ref)  # off: a given rate is ignored
        if rate == 0.4:  # R^T e3 times the world-z rate, in body axes (within the limits)
            np.testing.assert_allclose(r_on - r_off, R[2, :] * 0.4, atol=1e-12)
        else:
            np.testing.assert_array_equal(r_on, r_off)
    on.set_gains(CascadeParams.from_params(base))  # at run time: off again
    np.testing.assert_array_equal(on.update(x, v, q, sp, 1.0, 0.4).rate_sp,
                                  ref.update(x, v, q, sp, 1.0).rate_sp)
    # the paper's law has no feed-forward: on changes nothing
    paper = [Cascade(CascadeParams.from_params({**p, "yaw_rate_ff": f}), x500)
             for f in (False, True)]
    np.testing.assert_array_equal(*(c.update(x, v, q, sp, 1.0, 0.4).rate_sp for c in paper))


def test_unknown_attitude_law_is_refused():
    p = default_params("cascade_controller")
    with pytest.raises(InputError, match=r"attitude_law.*'magic'"):
        CascadeParams.from_params({**p, "attitude_law": "magic"})


# --------------------------------------------------------------------------------------------
# PX4 in its own frames. PX4 runs AttitudeControl::update on quaternions (w, x, y, z) of body
# FRD -> world NED; this package on (x, y, z, w) of body FLU -> world ENU. Below, PX4's update
# as written (AttitudeControl.cpp and matrix/Quaternion.hpp of the versions in the module
# docstring: Quaternion(src, dst), canonical(), dcm_z(), inversed(), operator*), in NED/FRD, fed
# with the same physical situation, its rates turned back to FLU. It runs in float64 (PX4:
# float32): the vectors below sit well inside or outside the FLT_EPSILON band, so the rounding
# does not move a decision (test_near_180_deg_vectors_in_float32 runs them in float32 too).
_FLT_EPS = float(np.finfo(np.float32).eps)  # FLT_EPSILON
_A_ENU_TO_NED = np.array([0.0, math.sqrt(0.5), math.sqrt(0.5), 0.0])  # (w, x, y, z): x <-> y, -z
_B_FRD_TO_FLU = np.array([0.0, 1.0, 0.0, 0.0])  # 180 deg about x: y, z negated


def _px4_mul(q, p):
    """matrix::Quaternion::operator* (Hamilton), (w, x, y, z)."""
    return np.array([q[0] * p[0] - q[1] * p[1] - q[2] * p[2] - q[3] * p[3],
                     q[1] * p[0] + q[0] * p[1] - q[3] * p[2] + q[2] * p[3],
                     q[2] * p[0] + q[3] * p[1] + q[0] * p[2] - q[1] * p[3],
                     q[3] * p[0] - q[2] * p[1] + q[1] * p[2] + q[0] * p[3]])


def _px4_inversed(q):
    n = q @ q
    return np.array([q[0] / n, -q[1] / n, -q[2] / n, -q[3] / n])


def _px4_canonical(q):
    """Quaternion::canonical(): the first element with |q(i)| > FLT_EPSILON made positive."""
    for i in range(4):
        if abs(q[i]) > _FLT_EPS:
            return q * (1 if q[i] > 0 else -1)
    return q


def _px4_dcm_z(q):
    a, b, c, d = q
    return np.array([2 * (a * c + b * d), 2 * (c * d - a * b), a * a - b * b - c * c + d * d])


def _px4_two_vectors(src, dst, eps=1e-5):
    """Quaternion(src, dst): the shortest rotation; for opposite vectors 180 deg about src x
    the axis of src's smallest component."""
    cr = np.cross(src, dst)
    dt = src @ dst
    q = np.zeros(4, dtype=src.dtype)
    if np.linalg.norm(cr) < eps and dt < 0:
        a = np.abs(src)
        if a[0] < a[1]:
            cr = np.array([1, 0, 0]) if a[0] < a[2] else np.array([0, 0, 1])
        else:
            cr = np.array([0, 1, 0]) if a[1] < a[2] else np.array([0, 0, 1])
        q[0] = 0
        cr = np.cross(src, cr.astype(src.dtype))
    else:
        q[0] = dt + np.sqrt((src @ src) * (dst @ dst))
    q[1:] = cr
    return q / np.linalg.norm(q)


def _px4_update(q, qd, kp, yaw_weight, rate_limit, yawspeed=math.nan):
    """AttitudeControl::setProportionalGain then ::update, as written (NED, FRD, (w,x,y,z))."""
    dtype = q.dtype
    gain = np.array(kp, dtype)
    yaw_w = min(max(yaw_weight, 0.0), 1.0)
    if yaw_w > 1e-4:
        gain[2] /= dtype.type(yaw_w)
    yaw_w = dtype.type(yaw_w)
    e_z, e_z_d = _px4_dcm_z(q), _px4_dcm_z(qd)
    qd_red = _px4_two_vectors(e_z, e_z_d)
    if abs(qd_red[1]) > 1 - 1e-5 or abs(qd_red[2]) > 1 - 1e-5:
        qd_red = qd
    else:
        qd_red = _px4_mul(qd_red, q)
    qd_dyaw = _px4_canonical(_px4_mul(_px4_inversed(qd_red), qd))
    qd_dyaw[0] = min(max(qd_dyaw[0], -1), 1)
    qd_dyaw[3] = min(max(qd_dyaw[3], -1), 1)
    qd = _px4_mul(qd_red, np.array([np.cos(yaw_w * np.arccos(qd_dyaw[0])), 0, 0,
                                    np.sin(yaw_w * np.arcsin(qd_dyaw[3]))], dtype))
    qe = _px4_mul(_px4_inversed(q), qd)
    rate = 2 * _px4_canonical(qe)[1:] * gain
    if math.isfinite(yawspeed):
        rate = rate + _px4_dcm_z(_px4_inversed(q)) * dtype.type(yawspeed)
    lim = np.asarray(rate_limit, dtype)
    return np.clip(rate, -lim, lim)


def _ned_frd(q, dtype=np.float64):
    """The attitude (x, y, z, w) body FLU -> world ENU as PX4's (w, x, y, z) FRD -> NED."""
    x, y, z, w = q
    p = np.array([w, x, y, z], dtype)
    return _px4_mul(_px4_mul(_A_ENU_TO_NED.astype(dtype), p), _B_FRD_TO_FLU.astype(dtype))


def _px4_rates(q, qd, kp, yaw_weight, rate_limit, yaw_rate=math.nan, dtype=np.float64):
    """PX4's body-rate setpoint [rad/s] for attitude q and setpoint qd (x, y, z, w, FLU ->
    ENU) and the yaw-rate feed-forward about ENU z (up; PX4's yawspeed is about NED z, down),
    as FLU rates."""
    r = _px4_update(_ned_frd(q, dtype), _ned_frd(qd, dtype), kp, yaw_weight, rate_limit,
                    -yaw_rate)
    return np.array([r[0], -r[1], -r[2]], float)


def test_ned_frd_conversion_is_the_same_physical_attitude():
    rng = np.random.default_rng(3)
    a_mat = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # ENU -> NED
    b_mat = np.diag([1.0, -1.0, -1.0])  # FRD -> FLU
    for q in _random_quats(rng, 20):
        p = _ned_frd(q)
        np.testing.assert_allclose(quat_to_rot(np.array([*p[1:], p[0]])),
                                   a_mat @ quat_to_rot(q) @ b_mat, atol=1e-15)
    # facing east (ENU identity) is yaw 90 deg in NED (up to the sign of the quaternion)
    np.testing.assert_allclose(-_ned_frd(IDENTITY), [math.sqrt(0.5), 0, 0, math.sqrt(0.5)])


def test_the_law_is_px4s_transcription_on_random_attitudes():
    rng = np.random.default_rng(11)
    law = make_attitude_controller("px4", PX4_DEFAULTS["kp"])
    for q, qp in zip(_random_quats(rng, 300), _random_quats(rng, 300), strict=True):
        ff = float(rng.normal())
        np.testing.assert_allclose(law.update(q, qp, ff),
                                   _px4_rates(q, qp, PX4_DEFAULTS["kp"], 0.4,
                                              PX4_DEFAULTS["rate_max"], ff), atol=1e-10)


@pytest.mark.parametrize("i", range(8))
def test_the_law_is_px4s_transcription_on_the_ported_quaternions(i):
    kp, limit = [0.5, 0.6, 0.3], [100.0] * 3  # AttitudeControlConvergence's settings
    law = PX4AttitudeControl(kp, yaw_weight=0.4, rate_max=limit)
    for goal in PX4_QUATS:
        np.testing.assert_allclose(law.update(PX4_QUATS[i], goal),
                                   _px4_rates(PX4_QUATS[i], goal, kp, 0.4, limit), atol=1e-9)


def _yaw_then(q, deg):
    """q followed by a rotation of ``deg`` about body z."""
    return quat_multiply(q, quat_from_euler(0.0, 0.0, math.radians(deg)))


_TILTED = quat_from_euler(math.radians(10.0), math.radians(-5.0), math.radians(20.0))
#: (attitude, setpoint): a yaw error within 1.37e-5 deg of 180 deg (|q_e,w| <= FLT_EPSILON), and
#: a 180 deg pitch error (q_e = (0, +-1, 0, 0)): the sign of z (y) decides the way to turn, and
#: it flips between FLU and FRD. Before the fix the law turned the other way from PX4 on each.
NEAR_180 = {
    "yaw 180 deg": (IDENTITY, quat_from_euler(0.0, 0.0, math.pi)),
    "yaw 180 - 1e-5 deg": (IDENTITY, quat_from_euler(0.0, 0.0, math.radians(180.0 - 1e-5))),
    "yaw 180 + 1e-5 deg": (IDENTITY, quat_from_euler(0.0, 0.0, math.radians(180.0 + 1e-5))),
    "yaw 180 - 1.3e-5 deg": (IDENTITY, quat_from_euler(0.0, 0.0, math.radians(180.0 - 1.3e-5))),
    "heading 30 -> 210 deg": (quat_from_euler(0.0, 0.0, math.radians(30.0)),
                              quat_from_euler(0.0, 0.0, math.radians(210.0))),
    "tilted, 180 deg about body z": (_TILTED, _yaw_then(_TILTED, 180.0)),
    "ported pair (w=1) -> (z=1)": (PX4_QUATS[0], PX4_QUATS[3]),
    "pitch 180 deg": (IDENTITY, np.array([0.0, 1.0, 0.0, 0.0])),
}


@pytest.mark.parametrize("name", list(NEAR_180))
def test_near_180_deg_errors_turn_the_way_px4_does(name):
    q, qp = NEAR_180[name]
    kp, w, limit = PX4_DEFAULTS["kp"], PX4_DEFAULTS["yaw_weight"], PX4_DEFAULTS["rate_max"]
    px4 = _px4_rates(q, qp, kp, w, limit)
    rate = make_attitude_controller("px4", kp).update(q, qp)
    np.testing.assert_allclose(rate, px4, atol=1e-9)
    # PX4 turns the clamped way about FRD +z / +y, i.e. about FLU -z / -y
    axis = 1 if name.startswith("pitch") else 2
    assert px4[axis] == pytest.approx(-limit[axis], rel=1e-12)
    # the same without the rate limits: 2 sin(0.4 * 90 deg) K_yaw / 0.4 about -z
    free = PX4AttitudeControl(kp, rate_max=None).update(q, qp)
    np.testing.assert_allclose(free, _px4_rates(q, qp, kp, w, [1e9] * 3), atol=1e-9)
    if axis == 2:
        assert free[2] == pytest.approx(-2 * math.sin(math.radians(36.0)) * kp[2] / w, rel=1e-6)


@pytest.mark.parametrize("name", ["yaw 180 deg", "yaw 180 - 1e-5 deg", "pitch 180 deg"])
def test_near_180_deg_vectors_in_float32(name):
    """PX4 computes in float32: the decision is the same there."""
    q, qp = NEAR_180[name]
    kp, limit = PX4_DEFAULTS["kp"], PX4_DEFAULTS["rate_max"]
    np.testing.assert_allclose(_px4_rates(q, qp, kp, 0.4, limit, dtype=np.float32),
                               make_attitude_controller("px4", kp).update(q, qp), atol=1e-5)


@pytest.mark.parametrize("deg, sign", [(180.0 - 2e-5, 1.0), (180.0 + 2e-5, -1.0),
                                       (179.0, 1.0), (181.0, -1.0)])
def test_just_outside_the_band_both_take_the_short_way(deg, sign):
    qp = quat_from_euler(0.0, 0.0, math.radians(deg))
    kp, limit = PX4_DEFAULTS["kp"], PX4_DEFAULTS["rate_max"]
    rate = make_attitude_controller("px4", kp).update(IDENTITY, qp)
    np.testing.assert_allclose(rate, _px4_rates(IDENTITY, qp, kp, 0.4, limit), atol=1e-9)
    assert rate[2] == pytest.approx(sign * limit[2], rel=1e-12)


@pytest.mark.parametrize("theta", [0.3, 0.7])
def test_opposite_thrust_axes_with_a_tie_take_px4s_axis(theta):
    """Thrust axes exactly opposite and |e_x| = |e_y| < |e_z|: PX4's Quaternion(src, dst)
    gives the tie to its y axis, NED y = east = ENU x; on ENU components it went to ENU y."""
    u = np.array([1.0, -1.0, 0.0]) / math.sqrt(2.0)
    q = np.array([*(u * math.sin(theta / 2)), math.cos(theta / 2)])
    qp = quat_multiply(q, np.array([1.0, 0.0, 0.0, 0.0]))  # flipped about body x
    e_z, e_z_ned = quat_to_rot(q)[:, 2], _px4_dcm_z(_ned_frd(q))
    assert abs(e_z[0]) == abs(e_z[1]) < abs(e_z[2])  # the tie, exactly, in both frames
    assert abs(e_z_ned[0]) == abs(e_z_ned[1])
    kp, limit = PX4_DEFAULTS["kp"], [100.0] * 3
    np.testing.assert_allclose(PX4AttitudeControl(kp, rate_max=limit).update(q, qp),
                               _px4_rates(q, qp, kp, 0.4, limit), atol=1e-9)


def _canonical_flu(q: np.ndarray) -> np.ndarray:
    """The rule the law applied before: PX4's canonical() on the FLU components as given."""
    for c in (q[3], q[0], q[1], q[2]):
        if abs(c) > _FLT_EPS:
            return q if c > 0.0 else -q
    return q


def test_every_ported_vector_unchanged_but_the_exact_180_deg_pairs(monkeypatch):
    """The fix changes the first-step rates of PX4's own vectors only for the pairs whose error
    is exactly 180 deg about body y or z (in the band, so they now turn PX4's way); every other
    pair and the yaw-weight vectors give the same rates to the last bit."""
    from quad_control.cascade import attitude

    kp, limit = [0.5, 0.6, 0.3], [100.0] * 3
    law = PX4AttitudeControl(kp, yaw_weight=0.4, rate_max=limit)
    pure_yaw = np.array([0.0, 0.0, math.sin(0.05), math.cos(0.05)])
    yaw_laws = [PX4AttitudeControl([6.5, 6.5, 2.8], yaw_weight=w, rate_max=[1000.0] * 3)
                for w in (0.4, 0.0)]

    def rates():
        pairs = {(i, j): law.update(a, b) for i, a in enumerate(PX4_QUATS)
                 for j, b in enumerate(PX4_QUATS)}
        return pairs, [c.update(IDENTITY, pure_yaw) for c in yaw_laws]

    new_pairs, new_yaw = rates()
    shortest = attitude.shortest_rotation
    monkeypatch.setattr(attitude, "_canonical_frd", _canonical_flu)
    monkeypatch.setattr(attitude, "shortest_rotation",
                        lambda src, dst, eps=1e-5, ned=False: shortest(src, dst, eps))
    old_pairs, old_yaw = rates()
    changed = {k for k in new_pairs if not np.array_equal(new_pairs[k], old_pairs[k])}
    assert changed == {(0, 2), (0, 3), (1, 2), (1, 3), (2, 0), (2, 1), (3, 0), (3, 1)}
    for k in changed:  # 180 deg about y or z: the old rule turned the other way
        np.testing.assert_array_equal(np.abs(new_pairs[k]), np.abs(old_pairs[k]))
        assert np.sign(new_pairs[k]).tolist() != np.sign(old_pairs[k]).tolist()
    for a, b in zip(new_yaw, old_yaw, strict=True):
        np.testing.assert_array_equal(a, b)


# --------------------------------------------------------------------------------------------
def test_px4_defaults_variant_flies_the_step_with_px4s_law_and_mixer():
    """The px4_defaults variant on the paper-000 step, in process: stable, every rate setpoint
    PX4's law (its gains, yaw weight, limits) on the cascade's estimate and R_p, within
    MC_*RATE_MAX, and every rotor command PX4's sequential desaturation (MC_AIRMODE 0)."""
    from quad_control.interfaces import wrench_from_yc
    from quad_control.loop.closed_loop import run_inprocess
    from quad_control.loop.configuration import build_config
    from quad_control.loop.scenario import load_scenario
    from quad_control.mixer import make_mixer

    sc = load_scenario("paper000_step")
    cfg = build_config(sc, "px4_defaults")
    assert (cfg.mixer.method, dict(cfg.mixer.options)) == (
        "sequential_desaturation", {"sequential_desaturation.airmode": 0})
    cp = cfg.cascade
    assert (cp.attitude_law, cp.attitude_options, cp.yaw_rate_ff) == (
        "px4", {"yaw_weight": 0.4, "rate_max": [220.0, 220.0, 200.0]}, True)
    np.testing.assert_array_equal(cp.kp_att, PX4_DEFAULTS["kp"])
    law = Cascade(cp, cfg.airframe).attitude
    assert isinstance(law, PX4AttitudeControl)
    np.testing.assert_allclose(law.rate_max, PX4_DEFAULTS["rate_max"], rtol=1e-15)

    tr = run_inprocess(sc, "px4_defaults")
    assert tr.t[-1] == pytest.approx(sc.duration) and np.isfinite(tr.position).all()
    last = tr.t > sc.duration - 1.0  # settled on the setpoint (x2 4 m, x3 2 m, yaw 30 deg)
    assert np.abs(tr.position[last] - tr.position_sp[last]).max() < 0.03
    assert np.abs(tr.yaw[last] - tr.yaw_sp[last]).max() < math.radians(0.2)
    assert np.abs(tr.angular_velocity[last]).max() < 0.05
    new = np.flatnonzero(tr.attitude_sp_new)
    assert new.size == tr.t.size  # cascade at the IMU rate
    for k in new:
        np.testing.assert_array_equal(
            tr.rate_sp[k], law.update(tr.estimate_quaternion[k], tr.attitude_sp[k]))
    assert np.all(np.abs(tr.rate_sp) <= law.rate_max)
    mixer = make_mixer(cfg.mixer, cfg.airframe)
    for k in np.flatnonzero(tr.saturated)[::5]:
        np.testing.assert_array_equal(
            tr.thrust_cmd[k], mixer.allocate(wrench_from_yc(tr.demand[k])).controls)
    assert tr.saturated.any()  # the step saturates: the desaturation acted
