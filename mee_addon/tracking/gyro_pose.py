"""A frame's position where the camera's gyro gives its rotation: three unknowns, not six.

Followed past the map's end, PnP's rotation drifts 3-5° in 1.5 s on the street walks (the new
points it stands on are triangulated from the poses before, so errors compound), and a degree
of rotation with the points 4 m away moves the camera 7 cm. The gyro, its bias measured against
the mapped frames, drifts a few tenths of a degree over the same stretch, so the rotation is
taken from it and only the position is solved: by RANSAC over pairs of points, then least
squares on the inliers reweighted by depth so the residual is the reprojection error. With
three unknowns a frame also needs fewer points, so a bow that turns the head more than it
moves it, which triangulates nothing new, is followed further on the points it has.
"""

from __future__ import annotations

import numpy as np
import pycolmap

from .register import MAX_ERROR_PX

#: Inliers a position needs; PnP's six unknowns need 25 (``register.MIN_INLIERS``).
MIN_POSITION_INLIERS = 15
#: RANSAC hypotheses (pairs of points); with half the points outliers, 1 - 0.75^100 finds a clean pair.
HYPOTHESES = 100
#: Reweighting rounds of the final least squares.
REFINE_ROUNDS = 3


def _solve(rays: np.ndarray, rotated: np.ndarray, depth: np.ndarray | None = None) -> np.ndarray:
    """The translation t putting each ``rotated`` point (R X) plus t on its ray (u, v, 1), least
    squares; with ``depth`` each point's two equations are divided by it (residual in the image)."""
    u, v = rays[:, 0], rays[:, 1]
    zero, one = np.zeros(len(u)), np.ones(len(u))
    A = np.concatenate([np.stack([one, zero, -u], axis=1), np.stack([zero, one, -v], axis=1)])
    b = np.concatenate([u * rotated[:, 2] - rotated[:, 0], v * rotated[:, 2] - rotated[:, 1]])
    if depth is not None:
        w = np.concatenate([1.0 / depth, 1.0 / depth])
        A, b = A * w[:, None], b * w
    return np.linalg.lstsq(A, b, rcond=None)[0]


def _errors_px(camera: pycolmap.Camera, xy: np.ndarray, rotated: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Reprojection errors in the image's pixels, through the lens as PnP measures them (on a
    fisheye the undistorted plane stretches a pixel to 3.6 at the corners); inf behind the camera."""
    cam = rotated + t
    front = cam[:, 2] > 1e-6
    error = np.full(len(cam), np.inf)
    if front.any():
        error[front] = np.linalg.norm(camera.img_from_cam(cam[front]) - xy[front], axis=1)
    return error


def solve_translation(xy: np.ndarray, xyz: np.ndarray, camera: pycolmap.Camera, R_cw: np.ndarray,
                      seed: int, min_inliers: int = MIN_POSITION_INLIERS) -> tuple[np.ndarray, np.ndarray] | None:
    """cam_from_world's translation for a camera turned ``R_cw`` seeing world points ``xyz`` at
    COLMAP pixels ``xy`` (the lens model undistorts them), and which matches are its inliers;
    None with fewer than ``min_inliers``. ``seed`` fixes the RANSAC draws: the same frame gives
    the same pose every run."""
    if len(xy) < min_inliers:
        return None
    xy = np.asarray(xy, dtype=np.float64)
    rays = camera.cam_from_img(xy)
    rotated = np.asarray(xyz, dtype=np.float64) @ R_cw.T
    rng = np.random.default_rng(seed)
    best, best_count = None, 0
    for _ in range(HYPOTHESES):
        pair = rng.choice(len(rays), 2, replace=False)
        t = _solve(rays[pair], rotated[pair])
        count = int(np.sum(_errors_px(camera, xy, rotated, t) < MAX_ERROR_PX))
        if count > best_count:
            best, best_count = t, count
    if best is None or best_count < min_inliers:
        return None
    t = best
    for _ in range(REFINE_ROUNDS):
        inliers = _errors_px(camera, xy, rotated, t) < MAX_ERROR_PX
        if inliers.sum() < min_inliers:
            return None
        t = _solve(rays[inliers], rotated[inliers], (rotated[inliers] + t)[:, 2])
    inliers = _errors_px(camera, xy, rotated, t) < MAX_ERROR_PX
    return (t, inliers) if inliers.sum() >= min_inliers else None
