"""A followed frame posed with the camera gyro's rotation: its position from the points it sees
(``tracking.gyro_pose``), PnP's rotation kept near the gyro's (``tracking.extend._pose``), and
the gyro's lag and bias fitted against tracked rotations (``camera_gyro.fit_gyro``), so the
rotation it carries on is the picture's."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mee_addon.camera_gyro import fit_gyro
from mee_addon.capture.video import TelemetryStream
from mee_addon.lens_profiles import HERO9_WIDE
from mee_addon.rotations import matrix_angle
from mee_addon.tracking.colmap_map import MapCamera
from mee_addon.tracking.extend import GYRO_REACH_DEG, _Points, _pose
from mee_addon.tracking.gyro_pose import MIN_POSITION_INLIERS, solve_translation

LENS = HERO9_WIDE.lens(640, 360)


def _scene(rng: np.random.Generator, points: int, outliers: float):
    """A fisheye camera 4 m from a field of points, what it sees (COLMAP pixels) with a share
    of the matches wrong, and its true pose."""
    camera = MapCamera(LENS).camera()
    R_cw = Rotation.from_euler("xyz", [5, -20, 3], degrees=True).as_matrix()
    t_cw = np.array([0.3, -0.2, 0.5])
    cam = np.column_stack([rng.uniform(-4, 4, points), rng.uniform(-2, 2, points), rng.uniform(2, 8, points)])
    xyz = (cam - t_cw) @ R_cw  # world points: cam = R xyz + t
    xy = camera.img_from_cam(cam) + rng.normal(0, 0.3, (points, 2))
    wrong = rng.random(points) < outliers
    xy[wrong] = rng.uniform([0, 0], [640, 360], (wrong.sum(), 2))
    return camera, R_cw, t_cw, xyz, xy, wrong


def test_the_position_is_found_among_wrong_matches():
    camera, R_cw, t_cw, xyz, xy, wrong = _scene(np.random.default_rng(1), 120, 0.4)
    t, inliers = solve_translation(xy, xyz, camera, R_cw, seed=0)
    assert np.linalg.norm(-R_cw.T @ t - -R_cw.T @ t_cw) < 0.01  # the camera centre within a centimetre
    assert inliers[~wrong].mean() > 0.95 and inliers[wrong].mean() < 0.05


def test_too_few_points_that_fit_give_no_position():
    camera, R_cw, _, xyz, xy, wrong = _scene(np.random.default_rng(2), 60, 0.0)
    assert solve_translation(xy[: MIN_POSITION_INLIERS - 1], xyz[: MIN_POSITION_INLIERS - 1], camera, R_cw, seed=0) is None
    # A rotation 10° off: no one position puts enough points where they are seen.
    turned = Rotation.from_euler("y", 10, degrees=True).as_matrix() @ R_cw
    assert solve_translation(xy, xyz, camera, turned, seed=0) is None


def test_the_same_frame_gives_the_same_position_every_run():
    camera, R_cw, _, xyz, xy, _ = _scene(np.random.default_rng(3), 80, 0.3)
    a, b = (solve_translation(xy, xyz, camera, R_cw, seed=7) for _ in range(2))
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


def _head_turning(t: np.ndarray) -> np.ndarray:
    """R_wc of a head looking about as it walks: turning, nodding and rolling at 0.5-1.8 Hz."""
    return Rotation.from_euler("zxy", np.column_stack([0.6 * np.sin(2 * np.pi * 0.5 * t), 0.12 * np.sin(2 * np.pi * 1.8 * t),
                                                       0.05 * np.sin(2 * np.pi * 0.9 * t + 1)])).as_matrix()


@pytest.mark.parametrize("lag_ms", [-12.0, 0.0, 9.0])
def test_the_gyro_lag_and_bias_are_found_against_the_tracked_rotations(lag_ms):
    """The picture's pose at frame time t is the body's at t + lag (a rolling shutter's
    mid-readout); the gyro reads the body at 200 Hz with a bias of about 0.5°/s."""
    rng = np.random.default_rng(4)
    bias = np.radians([0.4, -0.6, 0.3])
    g_t = np.arange(0.0, 6.0, 1 / 200)
    R = _head_turning(g_t)
    rates = Rotation.from_matrix(np.einsum("nji,njk->nik", R[:-1], R[1:])).as_rotvec() * 200 + bias
    gyro = TelemetryStream("GYRO", 0.5 * (g_t[1:] + g_t[:-1]), rates + rng.normal(0, 0.01, rates.shape), "rad/s", None,
                           "ZXY", "camera")
    frames = np.arange(1.0, 5.0, 1 / 30)
    noise = Rotation.from_rotvec(rng.normal(0, np.radians(0.03), (len(frames), 3))).as_matrix()
    tracked = _head_turning(frames + lag_ms / 1000) @ noise
    fit = fit_gyro(gyro, frames, tracked, 3.0)
    assert abs(fit.lag_s * 1000 - lag_ms) <= 2.0
    assert np.degrees(np.abs(fit.bias - bias)).max() < 0.05
    assert fit.disagreement_deg < 0.1
    # Carried 2 s on from a tracked frame, the rotation lands on the tracked one.
    turn = fit.path(gyro, frames[0], frames[60]).between(frames[[0]], frames[[60]])[0]
    assert np.degrees(matrix_angle(tracked[0] @ turn, tracked[60])) < 0.3


def _followed(xy: np.ndarray, xyz: np.ndarray) -> tuple[_Points, np.ndarray]:
    """Points as ``extend`` follows them, every one with its world position known (OpenCV pixels)."""
    zeros = np.zeros((len(xy), 3))
    return _Points(xy - 0.5, xyz, zeros, zeros), np.ones(len(xy), bool)


def test_with_too_few_points_for_pnp_the_gyro_rotation_still_gives_a_position():
    """A bow turns the head more than it moves it and triangulates nothing new: the points thin out."""
    camera, R_cw, t_cw, xyz, xy, _ = _scene(np.random.default_rng(5), 20, 0.0)  # PnP needs 25
    points, known = _followed(xy, xyz)
    assert _pose(points.xy[known], points.xyz[known], camera, None, seed=0) is None
    R, t, inliers = _pose(points.xy[known], points.xyz[known], camera, R_cw, seed=0)
    assert np.array_equal(R, R_cw) and inliers.all()
    assert np.linalg.norm(R_cw.T @ (t_cw - t)) < 0.01


def test_pnp_is_kept_within_reach_of_the_gyro():
    camera, R_cw, t_cw, xyz, xy, _ = _scene(np.random.default_rng(6), 150, 0.2)
    points, known = _followed(xy, xyz)
    alone, _, _ = _pose(points.xy[known], points.xyz[known], camera, None, seed=0)
    near = Rotation.from_euler("z", GYRO_REACH_DEG / 2, degrees=True).as_matrix() @ R_cw
    assert np.array_equal(_pose(points.xy[known], points.xyz[known], camera, near, seed=0)[0], alone)  # PnP's own, within reach
    far = Rotation.from_euler("z", 2.0, degrees=True).as_matrix() @ R_cw  # a gyro says PnP has drifted 2°
    R, t, _ = _pose(points.xy[known], points.xyz[known], camera, far, seed=0)
    assert np.degrees(matrix_angle(R, far)) == pytest.approx(GYRO_REACH_DEG, abs=1e-6)
    assert np.degrees(matrix_angle(R, alone)) == pytest.approx(2.0 - GYRO_REACH_DEG, abs=0.05)
