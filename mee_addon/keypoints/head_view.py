"""Where the head camera's picture was taken from, in the world: what keypoints are seen from.

The picture's orientation is the image's (``R_wc_image`` when the camera stabilised its video,
else the body's): keypoints are pixels of that picture. Only frames the tracker solved in the
coordinates the calibration aligned (its ``slam_model``, and the models it joined to that one
across a gap) count; the rest have no view, so nothing is projected into them and their
keypoints constrain nothing.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..artefacts import read_calibration
from ..errors import InputError
from ..lens import Lens


@dataclass(frozen=True)
class HeadView:
    R_wc: np.ndarray  # (N, 3, 3) camera (OpenCV axes) to world
    p_wc: np.ndarray  # (N, 3) camera centre, world, metres
    seen: np.ndarray  # (N,) bool: a pose in the aligned coordinates
    lens: Lens

    def to_camera(self, points_world: np.ndarray) -> np.ndarray:
        """(N, ..., 3) world points at each frame into that frame's camera axes."""
        d = np.asarray(points_world) - self.p_wc.reshape((len(self.p_wc),) + (1,) * (np.ndim(points_world) - 2) + (3,))
        return np.einsum("nji,n...j->n...i", self.R_wc, d)

    def project(self, points_world: np.ndarray) -> np.ndarray:
        """Pixels of (N, ..., 3) world points; NaN behind the camera or where the frame has no view."""
        uv = self.lens.project(self.to_camera(points_world))
        uv[~self.seen] = np.nan
        return uv


def read_head_view(folder: Path) -> HeadView:
    """The world head camera of a take whose slam and calibrate stages have run."""
    calibration = read_calibration(folder)
    if calibration is None or calibration.world_from_slam is None:
        raise InputError(folder / "calibration.json", "has no camera alignment (world_from_slam)",
                         "Run the calibrate stage with camera tracking done, and check its findings")
    path = folder / "camera.npz"
    try:
        with np.load(path, allow_pickle=False) as cam:
            R = cam["R_wc_image"] if "R_wc_image" in cam else cam["R_wc"]
            p, status = cam["p_wc"], cam["status"]
            segment = cam["segment"] if "segment" in cam else np.zeros(len(status), dtype=int)
            lens = Lens.from_json(json.loads(str(cam["lens_json"])))
    except (OSError, KeyError, ValueError, TypeError) as exc:
        raise InputError(path, f"is not a camera trajectory with its lens ({exc})", "Run the slam stage again") from exc
    tracked = status > 0
    seen = np.zeros(len(status), dtype=bool)
    R, p = R.copy(), p.copy()
    for theirs, into_model in calibration.aligned_models(segment, tracked):
        R[theirs], p[theirs] = into_model.rotations(R[theirs]), into_model.points(p[theirs])
        seen |= theirs
    world = calibration.world_from_slam
    return HeadView(world.rotations(R), world.points(p), seen, lens)
