"""Every frame between two keyframes, registered by PnP against the keyframes' 3D points.

The keyframes' SIFT keypoints that see a 3D point are followed by KLT forwards from the
keyframe before and backwards from the keyframe after, so each in-between frame gets 2D-3D
matches from both sides and the drift of either track stays within one keyframe gap. A frame
only one side reaches (the other keyframe was not mapped) still gets a pose from that side.
"""

from __future__ import annotations

import os
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass

import cv2
import numpy as np
import pycolmap

from ..capture.video import iter_frames
from ..progress import Report
from .colmap_map import SEED
from .keyframes import Keyframes, track
from .rolling_shutter import RollingShutter, unrolled

#: Fewer PnP inliers than this and the pose is left to interpolation.
MIN_INLIERS = 25
#: RANSAC threshold in pixels at the mapping resolution.
MAX_ERROR_PX = 3.0


@dataclass
class Registration:
    """Per video frame: world-to-camera pose, the model (segment) it is in, how it was found."""

    R_cw: np.ndarray  # (N, 3, 3)
    t_cw: np.ndarray  # (N, 3)
    segment: np.ndarray  # (N,) model index, -1 where no pose
    solved: np.ndarray  # (N,) bool: a keyframe of the map or a PnP pose
    inliers: np.ndarray  # (N,) PnP inliers (keyframes: their 3D observations)


@dataclass(frozen=True)
class KeyView:
    """A mapped keyframe as the registration needs it."""

    model: int
    pose: pycolmap.Rigid3d
    xy: np.ndarray  # (M, 2) keypoints, COLMAP pixel convention
    xyz: np.ndarray  # (M, 3)


def _follow(frames: list[np.ndarray], start: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """KLT positions (COLMAP convention) and validity of ``start`` points in each of ``frames``,
    tracked from frames[0] on; entry 0 is the start itself."""
    points = (start - 0.5).astype(np.float32).reshape(-1, 1, 2)
    alive = np.ones(len(start), bool)
    out = [(start, alive.copy())]
    for prev, cur in zip(frames, frames[1:], strict=False):
        points, ok = track(prev, cur, points)
        alive &= ok
        out.append((points.reshape(-1, 2).astype(np.float64) + 0.5, alive.copy()))
    return out


def solve_pnp(xy: np.ndarray, xyz: np.ndarray, camera: pycolmap.Camera,
              min_inliers: int = MIN_INLIERS) -> tuple[pycolmap.Rigid3d, np.ndarray] | None:
    """cam_from_world by RANSAC PnP and which matches are its inliers, or None with fewer than
    ``min_inliers``. The camera is the map's, lens model included: pycolmap undistorts the
    keypoints to normalised rays before solving, and measures the RANSAC error in pixels of
    the distorted image. pycolmap releases the GIL, so frames are solved side by side."""
    if len(xy) < min_inliers:
        return None
    estimation = pycolmap.AbsolutePoseEstimationOptions()
    estimation.ransac.max_error = MAX_ERROR_PX
    estimation.ransac.random_seed = SEED
    found = pycolmap.estimate_and_refine_absolute_pose(xy, xyz, camera, estimation)
    if found is None or found["num_inliers"] < min_inliers:
        return None
    return found["cam_from_world"], np.asarray(found["inlier_mask"], bool)


def _pnp(xy: np.ndarray, xyz: np.ndarray, camera: pycolmap.Camera, model: int) -> tuple[pycolmap.Rigid3d, int, int] | None:
    """(pose, model, inliers) of a frame between keyframes (``solve_pnp``)."""
    found = solve_pnp(xy, xyz, camera)
    return None if found is None else (found[0], model, int(found[1].sum()))


def _interval(frames: list[np.ndarray], wanted: list[bool], first: KeyView | None, last: KeyView | None,
              cameras: list[pycolmap.Camera], pool: ThreadPoolExecutor, shutter: RollingShutter | None,
              start: int) -> list[tuple[pycolmap.Rigid3d, int, int] | None]:
    """(pose, model, inliers) of each ``wanted`` frame in ``frames`` (video frames ``start``
    on), tracked from the mapped keyframe at either end (``first`` is frames[0], ``last``
    frames[-1]); None where no side gives a pose, and for frames not wanted. ``shutter`` is
    undone in each frame's keypoints before it is posed."""
    n = len(frames)
    # The two directions are independent and OpenCV releases the GIL: track them side by side.
    ahead = pool.submit(_follow, frames, first.xy) if first else None
    behind = pool.submit(_follow, frames[::-1], last.xy) if last else None
    forward = ahead.result() if ahead else [None] * n
    backward = behind.result()[::-1] if behind else [None] * n
    jobs: list[Future | None] = []
    for k in range(n):
        sides = [(view, tracked) for view, tracked in ((first, forward[k]), (last, backward[k])) if view]
        if len({view.model for view, _ in sides}) > 1:  # keyframes in different models: the nearer one
            sides = [sides[0] if k < n / 2 else sides[1]]
        if not sides or not wanted[k]:
            jobs.append(None)
            continue
        xy = np.concatenate([t[0][t[1]] for _, t in sides])
        xyz = np.concatenate([view.xyz[t[1]] for view, t in sides])
        camera = cameras[sides[0][0].model]
        jobs.append(pool.submit(_pnp, unrolled(shutter, xy, camera, start + k), xyz, camera, sides[0][0].model))
    return [None if job is None else job.result() for job in jobs]


def register_frames(video: str | os.PathLike, size: tuple[int, int], keyframes: Keyframes,
                    views: dict[int, KeyView], cameras: list[pycolmap.Camera], threads: int = 1,
                    report: Report | None = None, stride: int = 1, shutter: RollingShutter | None = None) -> Registration:
    """Poses of every ``stride``-th frame and of the keyframes; ``views`` maps the mapped
    keyframes' video indices to their views. The frames between are left to interpolation:
    at 60 fps and above a head does not turn measurably in a frame, and PnP is most of the cost.
    ``shutter`` is undone in each frame's keypoints before its pose is solved."""
    n = keyframes.frames
    reg = Registration(np.tile(np.eye(3), (n, 1, 1)), np.zeros((n, 3)), np.full(n, -1), np.zeros(n, bool),
                       np.zeros(n, int))

    def put(index: int, pose: pycolmap.Rigid3d, model: int, inliers: int) -> None:
        reg.R_cw[index] = pose.rotation.matrix()
        reg.t_cw[index] = pose.translation
        reg.segment[index] = model
        reg.solved[index] = True
        reg.inliers[index] = inliers

    def solve(frames: list[np.ndarray], first: int, last: int | None) -> None:
        """Register frames first.. (the buffer) from the mapped keyframes at its ends."""
        wanted = [first + k not in views and (first + k) % stride == 0 for k in range(len(frames))]
        results = _interval(frames, wanted, views.get(first), views.get(last) if last is not None else None, cameras, pool,
                            shutter, first)
        for index, found in enumerate(results, start=first):
            if found is not None:
                put(index, *found)

    for index, view in views.items():
        put(index, view.pose, view.model, len(view.xy))
    key_set = set(keyframes.indices.tolist())
    buffer: list[np.ndarray] = []
    start = 0
    pool = ThreadPoolExecutor(max_workers=max(1, threads))
    for index, _, image in iter_frames(video, size=size):
        buffer.append(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY))
        if index not in key_set:
            continue
        solve(buffer, start, index)
        buffer, start = buffer[-1:], index
        if report is not None:
            report(index / n, f"registering frames: {index} of {n}")
    if len(buffer) > 1:  # frames after the last keyframe (a blank ending)
        solve(buffer, start, None)
    pool.shutdown()
    return reg
