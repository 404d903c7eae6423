"""Whether a keyframe map turns from keyframe to keyframe as the camera's gyro says it turned.

A map can hold every keyframe and reproject them all well and still be bent: COLMAP places a
run of keyframes on a second copy of a repeated street (windows, tiles, parked cars), and two
maps of one video (the lens table's focal length fixed and refined, plain and guided matching)
then disagree with nothing in the pictures to say which is right: on a synthetic street walk
the bent map reprojected at 0.6843 px and the sound one at 0.6846. The gyro measures each turn
between two keyframes apart from the pictures. On eight street takes the sound maps' largest
misfit was 1.1-2.2° (most pairs 0.5-0.9°), the bent maps' 8-26°.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pycolmap

from ..camera_gyro import GyroPath, gyro_covers
from ..capture.video import TelemetryStream
from ..rotations import matrix_angle
from .keyframes import Keyframes
from .merge import camera_poses

#: Keyframes further apart than this (seconds) are not compared: the gyro's bias (a GoPro's is
#: about 0.5°/s) would add a degree.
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
    """The largest angle (degrees) between the map's turn and the gyro's from each registered
    keyframe to the next (``frame_of``: keyframe image name to video frame); None without a
    gyro, or where it does not cover the keyframes, or with no two keyframes near enough."""
    if gyro is None:
        return None
    poses = camera_poses(model)
    names = sorted(poses, key=frame_of.__getitem__)
    times = np.array([frame_of[name] / fps for name in names])
    if len(times) < 2 or not gyro_covers(gyro, times[0], times[-1]):
        return None
    R_wc = np.array([poses[name][0] for name in names])
    map_turns = np.swapaxes(R_wc[:-1], 1, 2) @ R_wc[1:]
    gyro_turns = GyroPath(gyro, times[0], times[-1]).between(times[:-1], times[1:])
    near = np.diff(times) <= MAX_GAP_S
    if not near.any():
        return None
    return float(np.degrees(matrix_angle(map_turns[near], gyro_turns[near]).max()))


def bent(misfit_deg: float | None) -> bool:
    """Whether the gyro says a map is bent (False where it cannot say)."""
    return misfit_deg is not None and misfit_deg > MAX_MISFIT_DEG
