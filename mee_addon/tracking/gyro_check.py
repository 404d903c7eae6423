"""Whether a keyframe map turns from keyframe to keyframe as the camera's gyro says it turned.

A map can hold every keyframe and reproject them all well and still be bent: COLMAP places a
run of keyframes on a second copy of a repeated street (windows, tiles, parked cars), and two
maps of one video (the lens table's focal length fixed and refined, plain and guided matching)
then disagree with nothing in the pictures to say which is right: on a synthetic street walk
the bent map reprojected at 0.6843 px and the sound one at 0.6846. The gyro measures each turn
between two keyframes apart from the pictures, once its bias (a GoPro's is about 0.5°/s) is
taken out. A gyro can also not turn with the picture at all (a gimbal's or the camera's own
stabilisation between them: the real HERO5 clip in ``tests/fixtures``, filmed from a Karma
drone, left 1.7° between its gyro and its sound map at the median pair and a "bias" of 4.8°/s,
where the synthetic GoPro's left 0.06-0.09°), and then it judges nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pycolmap

from ..camera_gyro import GyroPath, gyro_covers, median_bias, turns_with_picture
from ..capture.video import TelemetryStream
from ..rotations import matrix_angle
from .keyframes import Keyframes
from .merge import camera_poses

#: Keyframes further apart than this (seconds) are not compared: what the gyro drifts by over longer
#: would blur a bent stretch's misfit with the noise of many.
MAX_GAP_S = 2.0
#: A map whose turn between two neighbouring keyframes is further than this from the gyro's is bent.
MAX_MISFIT_DEG = 5.0


@dataclass(frozen=True)
class MapCheck:
    """The video's gyro (None: none in known axes, or a picture stabilised in the camera, which
    turns less than the camera) and frame rate, for judging its keyframe maps."""

    gyro: TelemetryStream | None
    fps: float

    def misfit_deg(self, models: list[pycolmap.Reconstruction], keys: Keyframes) -> float | None:
        """``gyro_misfit_deg`` of the largest model; None without one."""
        if not models:
            return None
        return gyro_misfit_deg(models[0], dict(zip(keys.names, keys.indices.tolist(), strict=True)), self.fps, self.gyro)


def gyro_misfit_deg(model: pycolmap.Reconstruction, frame_of: dict[str, int], fps: float,
                    gyro: TelemetryStream | None) -> float | None:
    """The largest angle (degrees) between the map's turn and the gyro's, its bias taken out, from
    each registered keyframe to the next (``frame_of``: keyframe image name to video frame); None
    without a gyro, where it does not cover the keyframes, with no two keyframes near enough,
    or where it does not turn with the picture (``MAX_MEDIAN_MISFIT_DEG``, ``MAX_BIAS_DEG_S``)."""
    if gyro is None:
        return None
    poses = camera_poses(model)
    names = sorted(poses, key=frame_of.__getitem__)
    times = np.array([frame_of[name] / fps for name in names])
    if len(times) < 2 or not gyro_covers(gyro, times[0], times[-1]):
        return None
    R_wc = np.array([poses[name][0] for name in names])
    near = np.diff(times) <= MAX_GAP_S
    if not near.any():
        return None
    starts, ends = times[:-1][near], times[1:][near]
    map_turns = np.swapaxes(R_wc[:-1][near], 1, 2) @ R_wc[1:][near]
    bias = median_bias(GyroPath(gyro, times[0], times[-1]).between(starts, ends), map_turns, ends - starts)
    misfits = np.degrees(matrix_angle(map_turns, GyroPath(gyro, times[0], times[-1], bias).between(starts, ends)))
    if not turns_with_picture(float(np.median(misfits)), bias):
        return None
    return float(misfits.max())


def bent(misfit_deg: float | None) -> bool:
    """Whether the gyro says a map is bent (False where it cannot say)."""
    return misfit_deg is not None and misfit_deg > MAX_MISFIT_DEG
