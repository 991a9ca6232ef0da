"""quad_sim.rotation against scipy.spatial.transform.Rotation (same (x, y, z, w) order)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from quad_sim.rotation import (
    euler_from_quat,
    quat_conjugate,
    quat_exp,
    quat_from_euler,
    quat_from_yaw,
    quat_log,
    quat_multiply,
    quat_to_rot,
    rot_to_quat,
    yaw_from_quat,
)

RNG = np.random.default_rng(7)
QUATS = [q / np.linalg.norm(q) for q in RNG.normal(size=(50, 4))]
# angles < pi (the log is unique there)
ROTVECS = [np.zeros(3), np.array([1e-9, 0.0, -2e-9]), np.array([0.3, -1.2, 0.7]),
           np.array([0.0, 0.0, np.pi - 1e-6]), *RNG.uniform(-1.8, 1.8, size=(30, 3))]


@pytest.mark.parametrize("q", QUATS[:10])
def test_quat_to_rot_and_back(q):
    np.testing.assert_allclose(quat_to_rot(q), Rotation.from_quat(q).as_matrix(), atol=1e-14)
    back = rot_to_quat(quat_to_rot(q))
    assert back[3] >= 0.0
    np.testing.assert_allclose(back, q if q[3] >= 0 else -q, atol=1e-12)


def test_multiply_and_conjugate_match_scipy():
    for a, b in zip(QUATS[:25], QUATS[25:], strict=True):
        ref = (Rotation.from_quat(a) * Rotation.from_quat(b)).as_matrix()
        np.testing.assert_allclose(quat_to_rot(quat_multiply(a, b)), ref, atol=1e-13)
        np.testing.assert_allclose(quat_to_rot(quat_conjugate(a)),
                                   Rotation.from_quat(a).inv().as_matrix(), atol=1e-13)


@pytest.mark.parametrize("phi", ROTVECS)
def test_exp_and_log_match_scipy_rotvec(phi):
    q = quat_exp(phi)
    ref = Rotation.from_rotvec(phi).as_quat()
    np.testing.assert_allclose(q, ref if ref[3] * q[3] >= 0 else -ref, atol=1e-14)
    np.testing.assert_allclose(quat_log(q), phi, atol=1e-12)
    np.testing.assert_allclose(quat_log(-q), phi, atol=1e-12)  # sign of q does not matter


@pytest.mark.parametrize("q", QUATS[:20])
def test_log_of_random_quaternion_is_scipy_rotvec(q):
    np.testing.assert_allclose(quat_log(q), Rotation.from_quat(q).as_rotvec(), atol=1e-12)


def test_euler_zyx_and_yaw_match_scipy():
    for roll, pitch, yaw in RNG.uniform([-3, -1.5, -3], [3, 1.5, 3], size=(20, 3)):
        q = quat_from_euler(roll, pitch, yaw)
        ref = Rotation.from_euler("ZYX", [yaw, pitch, roll])
        np.testing.assert_allclose(quat_to_rot(q), ref.as_matrix(), atol=1e-13)
        np.testing.assert_allclose(euler_from_quat(q), (roll, pitch, yaw), atol=1e-12)
        assert yaw_from_quat(q) == pytest.approx(yaw, abs=1e-12)
    np.testing.assert_allclose(quat_to_rot(quat_from_yaw(0.4)),
                               Rotation.from_euler("z", 0.4).as_matrix(), atol=1e-15)
