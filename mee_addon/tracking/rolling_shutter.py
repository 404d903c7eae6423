"""Keypoints moved to where a global shutter at mid-readout would have seen them, by the camera's gyro.

A GoPro reads its rows out over 10-30 ms, so a head turning 47°/s (the median on the street's
happy walks) films the top of a frame about a degree before its bottom. PnP with a global-shutter
camera turns that skew into a position error: on those walks 60-78 % of the frame-to-frame
jitter of the tracked camera (about 2 cm) followed the head's rate of turn. The gyro measures the
turn during the readout, so each keypoint's ray is turned from its row's time to the frame's
middle row before the pose is solved. The camera's motion along the readout is left: 1.3 m/s for
10 ms moves it a centimetre, which a few metres away shifts a point by a fraction of a pixel.

The readout is not in a GoPro's file and differs by model, resolution and frame rate, so it is
read off the keyframe map: the map's keypoints are moved for each readout tried and the map
bundle-adjusted again, and the readout it reprojects best at is the camera's. PnP on a single
frame cannot tell it as well (the map's points, adjusted to the skewed keyframes, absorb half of
it: 10 ms against the synthetic camera's 20), the whole map can (19 ms there).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import pycolmap
from scipy.spatial.transform import Rotation

from ..camera_gyro import rates_at
from ..capture.video import TelemetryStream


@dataclass(frozen=True)
class RollingShutter:
    """A readout of ``readout_s`` from the top row to the bottom of an image ``height`` pixels
    high (at the resolution the keypoints are in), the camera's gyro in its OpenCV axes on the
    video's clock, and the video's frame rate, which puts a frame's middle row at index / fps."""

    gyro: TelemetryStream
    readout_s: float
    height: int
    fps: float

    def unroll(self, xy: np.ndarray, camera: pycolmap.Camera, frame: int) -> np.ndarray:
        """``xy`` (COLMAP pixels, the lens's distortion in them) of video frame ``frame`` as the
        camera posed at its middle row's time would see them."""
        return self._turned(xy, camera, frame, 1.0)

    def roll(self, xy: np.ndarray, camera: pycolmap.Camera, frame: int) -> np.ndarray:
        """``unroll`` undone: where the image holds points a global shutter saw at ``xy`` (to a
        hundredth of a pixel: the row each is turned by is read from the unrolled position)."""
        return self._turned(xy, camera, frame, -1.0)

    def _turned(self, xy: np.ndarray, camera: pycolmap.Camera, frame: int, sign: float) -> np.ndarray:
        xy = np.asarray(xy, dtype=np.float64)
        if self.readout_s == 0 or len(xy) == 0:
            return xy
        offset_s = sign * (xy[:, 1] / self.height - 0.5) * self.readout_s
        turns = Rotation.from_rotvec(offset_s[:, None] * rates_at(self.gyro, [frame / self.fps])).as_matrix()
        rays = np.concatenate([camera.cam_from_img(xy), np.ones((len(xy), 1))], axis=1)
        return camera.img_from_cam(np.einsum("nij,nj->ni", turns, rays))


def unrolled(shutter: RollingShutter | None, xy: np.ndarray, camera: pycolmap.Camera, frame: int) -> np.ndarray:
    """``shutter.unroll``; ``xy`` as it is where no rolling shutter is undone (None)."""
    return xy if shutter is None else shutter.unroll(xy, camera, frame)


#: Readouts tried first (seconds; negative: read from the bottom row up, a camera mounted upside
#: down that turns its picture), then half of READOUT_STEP_S either side of the best, and the
#: vertex of a parabola through the three; the best of all tried is taken. GoPros read out in
#: 5-30 ms.
COARSE_READOUTS_S = (-0.02, 0.0, 0.01, 0.02, 0.03, 0.04)
READOUT_STEP_S = 0.01
#: A readout is taken only where it lowers the map's reprojection error by this share: a global
#: shutter, or a gyro that does not turn with the picture, leaves it where it was.
MIN_GAIN = 0.005
#: Points reprojecting further than this (pixels) after an adjustment are dropped, as COLMAP's
#: mapper drops them (its ``filter_max_reproj_error``).
MAX_POINT_ERROR_PX = 4.0


def unrolled_model(model: pycolmap.Reconstruction, shutter: RollingShutter,
                   frame_of: dict[str, int]) -> pycolmap.Reconstruction:
    """A copy of ``model`` with every keyframe's keypoints unrolled and the map bundle-adjusted
    again, the lens held as it is (``frame_of``: keyframe image name to video frame)."""
    return _adjusted(model, shutter, frame_of)[0]


def _adjusted(model: pycolmap.Reconstruction, shutter: RollingShutter,
              frame_of: dict[str, int]) -> tuple[pycolmap.Reconstruction, float]:
    """``unrolled_model``, and how well it reprojects: the mean over its points of each one's
    error (pixels), held to MAX_POINT_ERROR_PX so that one point gone astray does not decide."""
    unrolled = copy.deepcopy(model)
    for image in unrolled.images.values():
        if not image.has_pose or image.num_points2D() == 0:
            continue
        points = image.points2D  # the image's own keypoints, changed in place
        moved = shutter.unroll(np.array([p.xy for p in points]), image.camera, frame_of[image.name])
        for point, xy in zip(points, moved, strict=True):
            point.xy = xy
    options = pycolmap.BundleAdjustmentOptions()
    options.refine_focal_length = options.refine_principal_point = options.refine_extra_params = False
    options.print_summary = False
    options.ceres.solver_options.num_threads = 1  # parallel sums would make two runs of one video differ
    pycolmap.bundle_adjustment(unrolled, options)
    unrolled.update_point_3d_errors()
    errors = {i: point.error for i, point in unrolled.points3D.items()}
    score = float(np.mean(np.minimum(np.nan_to_num(list(errors.values()), nan=np.inf), MAX_POINT_ERROR_PX)))
    # A point seen twice from nearly one place can slide behind a camera (on one street map: an
    # error of 1e154 px); COLMAP's mapper drops such points after each adjustment, and so does this.
    for point_id, error in errors.items():
        if not error <= MAX_POINT_ERROR_PX:
            unrolled.delete_point3D(point_id)
    return unrolled, score


@dataclass(frozen=True)
class ReadoutFit:
    """The readout the map reprojects best at (0 where none helps), the map unrolled by it, and
    the map's error (pixels; ``_adjusted``) at each readout tried, for the record."""

    readout_s: float
    model: pycolmap.Reconstruction
    error_px: dict[float, float]


def fit_readout(model: pycolmap.Reconstruction, gyro: TelemetryStream, height: int, fps: float,
                frame_of: dict[str, int]) -> ReadoutFit:
    """The camera's readout read off ``model`` (see the module's docstring); ``height`` is the
    keypoints' image height, ``fps`` the video's frame rate."""
    tried: dict[float, tuple[float, pycolmap.Reconstruction]] = {}

    def error(readout: float) -> float:
        if readout not in tried:
            adjusted, score = _adjusted(model, RollingShutter(gyro, readout, height, fps), frame_of)
            tried[readout] = score, adjusted
        return tried[readout][0]

    best = min(COARSE_READOUTS_S, key=error)
    step = READOUT_STEP_S / 2
    sides = error(best - step), error(best + step)
    curvature = sides[0] + sides[1] - 2 * error(best)
    vertex = best + (0.5 * step * (sides[0] - sides[1]) / curvature if curvature > 0 else 0.0)
    error(float(np.clip(vertex, best - step, best + step)))
    # The best tried, the parabola's vertex included: on a room map the errors of neighbouring
    # readouts zigzagged by 2-5 % (adjustments settling in different places), and the vertex
    # between two bad neighbours of the best was worse than the best itself.
    readout = min(tried, key=error)
    gain = 1 - error(readout) / error(0.0)
    errors = {round(r, 4): round(e, 4) for r, (e, _) in sorted(tried.items())}
    if gain < MIN_GAIN:
        return ReadoutFit(0.0, model, errors)
    return ReadoutFit(readout, tried[readout][1], errors)
