"""The numpy rotation kernels against scipy, and the torch ones against the numpy ones."""

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation, Slerp

from mee_addon import rotations as rot
from mee_addon import rotations_torch as trot

RNG = np.random.default_rng(7)
QUATS = Rotation.random(500, random_state=3).as_quat()


def test_quat_matrix_round_trip_matches_scipy():
    m = rot.quat_to_matrix(QUATS)
    np.testing.assert_allclose(m, Rotation.from_quat(QUATS).as_matrix(), atol=1e-12)
    back = rot.matrix_to_quat(m)
    np.testing.assert_allclose(np.abs(np.sum(back * QUATS, axis=-1)), 1.0, atol=1e-12)


def test_normalising_unit_quaternions_again_leaves_them_exactly_as_they_are():
    # Every Motion normalises its rotations: a frame a stage did not touch must come out bit for bit.
    once = rot.quat_normalize(RNG.normal(size=(20000, 4)))
    assert np.array_equal(rot.quat_normalize(once), once)
    np.testing.assert_allclose(np.linalg.norm(once, axis=-1), 1.0, atol=4e-16)


def test_multiply_and_rotate_match_scipy():
    a, b = QUATS[:250], QUATS[250:]
    expected = (Rotation.from_quat(a) * Rotation.from_quat(b)).as_quat()
    got = rot.quat_multiply(a, b)
    np.testing.assert_allclose(np.abs(np.sum(got * expected, axis=-1)), 1.0, atol=1e-12)
    v = RNG.normal(size=(250, 3))
    np.testing.assert_allclose(rot.quat_rotate(a, v), Rotation.from_quat(a).apply(v), atol=1e-12)


def test_axis_angle_matches_scipy_including_tiny_angles():
    directions = RNG.normal(size=(100, 3))
    directions /= np.linalg.norm(directions, axis=-1, keepdims=True)
    rv = np.concatenate([directions * RNG.uniform(0, 3.1, size=(100, 1)), RNG.normal(size=(5, 3)) * 1e-9, np.zeros((1, 3))])
    np.testing.assert_allclose(rot.axis_angle_to_quat(rv), Rotation.from_rotvec(rv).as_quat(), atol=1e-12)
    np.testing.assert_allclose(rot.quat_to_axis_angle(Rotation.from_rotvec(rv).as_quat()), rv, atol=1e-9)


@pytest.mark.parametrize("order", ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"])
def test_euler_round_trip_matches_scipy_intrinsic(order):
    angles = RNG.uniform(-np.pi, np.pi, size=(300, 3))
    angles[:, 1] = RNG.uniform(-1.5, 1.5, size=300)
    m = rot.euler_to_matrix(angles, order)
    np.testing.assert_allclose(m, Rotation.from_euler(order, angles).as_matrix(), atol=1e-12)
    np.testing.assert_allclose(rot.euler_to_matrix(rot.matrix_to_euler(m, order), order), m, atol=1e-10)


def test_euler_at_gimbal_lock_still_reproduces_the_matrix():
    angles = np.array([[0.3, np.pi / 2, -0.2], [1.0, -np.pi / 2, 0.4]])
    m = rot.euler_to_matrix(angles, "ZXY")
    np.testing.assert_allclose(rot.euler_to_matrix(rot.matrix_to_euler(m, "ZXY"), "ZXY"), m, atol=1e-7)


def test_sixd_round_trip_and_gram_schmidt_of_noisy_input():
    m = Rotation.from_quat(QUATS).as_matrix()
    np.testing.assert_allclose(rot.sixd_to_matrix(rot.matrix_to_6d(m)), m, atol=1e-12)
    noisy = rot.sixd_to_matrix(rot.matrix_to_6d(m) + RNG.normal(scale=0.05, size=(500, 6)))
    np.testing.assert_allclose(noisy @ np.swapaxes(noisy, -1, -2), np.broadcast_to(np.eye(3), noisy.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(noisy), 1.0, atol=1e-12)


def test_slerp_matches_scipy():
    a, b = QUATS[:100], QUATS[100:200]
    t = RNG.uniform(size=100)
    got = rot.quat_slerp(a, b, t)
    for i in range(0, 100, 9):
        want = Slerp([0, 1], Rotation.from_quat([a[i], b[i]]))(t[i]).as_quat()
        assert abs(abs(np.dot(got[i], want)) - 1.0) < 1e-10


def test_continuity_removes_sign_flips():
    q = np.repeat(QUATS[:1], 10, axis=0)
    q[1::2] *= -1
    fixed = rot.quat_continuous(q)
    assert np.all(np.sum(fixed[1:] * fixed[:-1], axis=-1) > 0)


def test_rotation_between_and_kabsch():
    a = RNG.normal(size=(50, 3))
    b = RNG.normal(size=(50, 3))
    r = rot.rotation_between(a, b)
    got = (r @ a[..., None])[..., 0]
    np.testing.assert_allclose(got / np.linalg.norm(got, axis=-1, keepdims=True), b / np.linalg.norm(b, axis=-1, keepdims=True), atol=1e-10)
    opposite = rot.rotation_between(np.array([0.0, 0, 1]), np.array([0.0, 0, -1]))
    np.testing.assert_allclose(opposite @ [0, 0, 1], [0, 0, -1], atol=1e-12)
    true = Rotation.random(random_state=5).as_matrix()
    pts = RNG.normal(size=(6, 3))
    np.testing.assert_allclose(rot.kabsch(pts, pts @ true.T), true, atol=1e-10)


def test_torch_conversions_agree_with_numpy():
    m = rot.quat_to_matrix(QUATS)
    tm = torch.from_numpy(m)
    np.testing.assert_allclose(trot.matrix_to_6d(tm).numpy(), rot.matrix_to_6d(m), atol=1e-12)
    np.testing.assert_allclose(trot.sixd_to_matrix(torch.from_numpy(rot.matrix_to_6d(m))).numpy(), m, atol=1e-10)
    np.testing.assert_allclose(trot.quat_to_matrix(torch.from_numpy(QUATS)).numpy(), m, atol=1e-12)
    q = trot.matrix_to_quat(tm).numpy()
    np.testing.assert_allclose(np.abs(np.sum(q * QUATS, axis=-1)), 1.0, atol=1e-10)
    rv = Rotation.from_quat(QUATS).as_rotvec()
    np.testing.assert_allclose(trot.axis_angle_to_matrix(torch.from_numpy(rv)).numpy(), m, atol=1e-10)
    np.testing.assert_allclose(trot.matrix_to_axis_angle(tm).numpy(), rv, atol=1e-8)
    t = RNG.uniform(size=250)
    got = trot.quat_slerp(torch.from_numpy(QUATS[:250]), torch.from_numpy(QUATS[250:]), torch.from_numpy(t)).numpy()
    want = rot.quat_slerp(QUATS[:250], QUATS[250:], t)
    np.testing.assert_allclose(np.abs(np.sum(got * want, axis=-1)), 1.0, atol=1e-10)
