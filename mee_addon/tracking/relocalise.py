"""Keyframes the map could not hold, placed in it afterwards by their SIFT features alone.

Incremental mapping needs parallax, and a head that stands still gives none: at the start of
a take, while the watches are strapped on, the keyframes of a standing head end in no model,
although they see what the main model mapped from elsewhere a little later (a street walk
lost its first 9 seconds so). Each keyframe outside the main model has its features matched
against the main model's 3D points, one descriptor a point, with Lowe's ratio test between
points, so windows and tiles that look alike leave no match rather than a wrong one; then PnP
places it under a strict inlier bound, since a keyframe put in the wrong place is worse than
one left out.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pycolmap

from .register import solve_pnp

#: Lowe's ratio: a feature's nearest map point must be this much nearer than the next one.
RATIO = 0.8
#: PnP inliers a relocalised keyframe needs: four times what a frame between keyframes needs,
#: as nothing else (no neighbouring keyframe, no KLT track) vouches for its place.
MIN_INLIERS = 100


@dataclass(frozen=True)
class Relocalised:
    """A keyframe placed in the main model: its pose and the inlier keypoints (COLMAP pixel
    convention) with the 3D points they see, which the registration follows into its frames."""

    pose: pycolmap.Rigid3d
    xy: np.ndarray  # (M, 2)
    xyz: np.ndarray  # (M, 3)


def _map_points(db: pycolmap.Database, model: pycolmap.Reconstruction) -> tuple[np.ndarray, np.ndarray]:
    """Every 3D point of ``model`` once: its position and the SIFT descriptor of its first
    observation (a point's observations are a few keyframes apart and describe it alike)."""
    descriptors: dict[int, np.ndarray] = {}
    xyz, rows = [], []
    for point in model.points3D.values():
        element = point.track.elements[0]
        if element.image_id not in descriptors:
            descriptors[element.image_id] = db.read_descriptors(element.image_id).data
        xyz.append(point.xyz)
        rows.append(descriptors[element.image_id][element.point2D_idx])
    return np.array(xyz, np.float64).reshape(-1, 3), np.array(rows, np.float32).reshape(-1, 128)


def relocalise(database: Path, names: list[str], model: pycolmap.Reconstruction,
               limit: int) -> dict[str, Relocalised]:
    """Those of the keyframes ``names`` that ``model`` does not hold, placed in it where their
    features find at least MIN_INLIERS of its points; up to ``limit`` inliers each are kept
    for the registration, as ``keyframe_observations`` keeps for mapped keyframes."""
    held = {image.name for image in model.images.values() if image.has_pose}
    missing = [name for name in names if name not in held]
    if not missing or not model.points3D:
        return {}
    camera = next(iter(model.cameras.values()))
    db = pycolmap.Database.open(database)
    try:
        xyz, map_descriptors = _map_points(db, model)
        matcher = cv2.BFMatcher(cv2.NORM_L2)
        placed = {}
        for name in missing:
            image = db.read_image_with_name(name)
            keypoints = db.read_keypoints(image.image_id)[:, :2].astype(np.float64)
            features = db.read_descriptors(image.image_id).data.astype(np.float32)
            if len(features) < MIN_INLIERS:
                continue
            pairs = [m for m in matcher.knnMatch(features, map_descriptors, k=2)
                     if len(m) == 2 and m[0].distance < RATIO * m[1].distance]
            query = np.array([m[0].queryIdx for m in pairs], int)
            train = np.array([m[0].trainIdx for m in pairs], int)
            found = solve_pnp(keypoints[query], xyz[train], camera, MIN_INLIERS)
            if found is None:
                continue
            pose, inliers = found
            placed[name] = Relocalised(pose, keypoints[query[inliers]][:limit], xyz[train[inliers]][:limit])
    finally:
        db.close()
    return placed
