"""Keyframes the map could not hold, placed in it afterwards by their SIFT features alone.

Incremental mapping needs parallax, and a head that stands still gives none: at the start of
a take, while the watches are strapped on, the keyframes of a standing head end in no model,
although they see what the main model mapped from elsewhere a little later (a street walk
lost its first 9 seconds so). Each keyframe in no model has its features matched
against the main model's 3D points, one descriptor a point, with Lowe's ratio test between
points, so windows and tiles that look alike leave no match rather than a wrong one; then PnP
places it if it finds at least a strict number of inliers, since a keyframe put in the wrong
place is worse than one left out.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pycolmap

from .register import solve_pnp
from .rolling_shutter import RollingShutter, unrolled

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


def _map_points(db: pycolmap.Database, model: pycolmap.Reconstruction) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every 3D point of ``model`` once: its position, the SIFT descriptor of its first
    observation (a point's observations are a few keyframes apart and describe it alike) and
    its track's length (the longest tracks are the best triangulated)."""
    descriptors: dict[int, np.ndarray] = {}
    xyz, rows, lengths = [], [], []
    for point in model.points3D.values():
        element = point.track.elements[0]
        if element.image_id not in descriptors:
            descriptors[element.image_id] = db.read_descriptors(element.image_id).data
        xyz.append(point.xyz)
        rows.append(descriptors[element.image_id][element.point2D_idx])
        lengths.append(point.track.length())
    return np.array(xyz, np.float64).reshape(-1, 3), np.array(rows, np.float32).reshape(-1, 128), np.array(lengths, int)


def _matches(features: np.ndarray, map_descriptors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(feature, map point) index pairs passing the ratio test, one feature a point at most (its
    nearest), so that no point is counted twice towards the inlier bound."""
    best: dict[int, tuple[float, int]] = {}
    for pair in cv2.BFMatcher(cv2.NORM_L2).knnMatch(features, map_descriptors, k=2):
        if len(pair) == 2 and pair[0].distance < RATIO * pair[1].distance:
            point = pair[0].trainIdx
            if point not in best or pair[0].distance < best[point][0]:
                best[point] = (pair[0].distance, pair[0].queryIdx)
    points = np.array(sorted(best), int)
    return np.array([best[p][1] for p in points], int), points


def relocalise(database: Path, missing: dict[str, int], model: pycolmap.Reconstruction, limit: int,
               shutter: RollingShutter | None = None) -> dict[str, Relocalised]:
    """The keyframes ``missing`` (in no model; name to video frame), placed in ``model`` where their features find
    at least MIN_INLIERS of its points; up to ``limit`` inliers each are kept for the
    registration, those on the longest tracks first, as ``keyframe_observations`` keeps them
    for mapped keyframes.

    Keyframes of another model are not taken from it: a model that keeps its own coordinates
    and loses some of its keyframes to the main one would switch between the two from one
    keyframe to the next, which the trajectory cannot bridge. ``shutter`` is undone in a
    keyframe's keypoints before it is posed (as it was in the map's own); the placed keyframes
    keep their keypoints as the image holds them, for KLT."""
    if not missing or not model.points3D:
        return {}
    camera = next(iter(model.cameras.values()))
    db = pycolmap.Database.open(database)
    try:
        xyz, map_descriptors, lengths = _map_points(db, model)
        placed = {}
        for name, frame in missing.items():
            image = db.read_image_with_name(name)
            if image is None:
                continue
            keypoints = db.read_keypoints(image.image_id)[:, :2].astype(np.float64)
            features = db.read_descriptors(image.image_id).data.astype(np.float32)
            if len(features) < MIN_INLIERS:
                continue
            query, points = _matches(features, map_descriptors)
            found = solve_pnp(unrolled(shutter, keypoints[query], camera, frame), xyz[points], camera, MIN_INLIERS)
            if found is None:
                continue
            pose, inliers = found
            kept = np.flatnonzero(inliers)[np.argsort(-lengths[points[inliers]], kind="stable")][:limit]
            placed[name] = Relocalised(pose, keypoints[query[kept]], xyz[points[kept]])
    finally:
        db.close()
    return placed
