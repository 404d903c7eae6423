"""Partial models that share keyframes, brought into one set of coordinates.

COLMAP starts a new model where it cannot extend the current one, and lets models share a
few images. Where two share enough keyframes, the shared cameras say exactly how one model
sits in the other (rotation from their orientations, scale and offset from their centres),
so the trajectory continues in one frame instead of breaking into segments; models that
share nothing stay segments of their own and are reported as such.

Only where the shared cameras agree: a model can be bent where it was built from few views
(its scale drifting tenfold between the board close-ups and the head-height walk on a street
take), and then no similarity maps its shared cameras onto the other's. Merged anyway, the
trajectory jumps and the board's alignment inherits the bend; kept apart, the model stays a
segment of its own, which calibration joins across the gap or leaves out.
"""

from __future__ import annotations

import numpy as np
import pycolmap

from .. import rotations as rot

#: Shared keyframes needed to trust the similarity between two models.
MIN_SHARED = 3
#: The most the shared centres may miss after the similarity (RMS), as a share of their mean
#: distance from their centroid: a few per cent between two sound models of the same views.
MAX_CENTRE_MISFIT = 0.1
#: The most the shared cameras' orientations may miss after the similarity (degrees, RMS).
MAX_ROTATION_MISFIT_DEG = 3.0

Poses = dict[str, tuple[np.ndarray, np.ndarray]]


def camera_poses(model: pycolmap.Reconstruction) -> Poses:
    """(R_wc, centre) of every registered keyframe, by name."""
    out = {}
    for image in model.images.values():
        if image.has_pose:
            out[image.name] = (image.cam_from_world().rotation.matrix().T, np.asarray(image.projection_center()).ravel())
    return out


def fit_poses(src: Poses, dst: Poses) -> tuple[pycolmap.Sim3d, bool] | None:
    """dst_from_src over the shared keyframes and whether it carries them onto each other
    (``MAX_CENTRE_MISFIT``, ``MAX_ROTATION_MISFIT_DEG``); None where they cannot be compared:
    fewer than MIN_SHARED, or centres without spread."""
    shared = sorted(set(src) & set(dst))
    if len(shared) < MIN_SHARED:
        return None
    # The rotation from the cameras' orientations: well posed even for centres on a line.
    R = rot.kabsch(np.concatenate([src[n][0].T for n in shared]), np.concatenate([dst[n][0].T for n in shared]))
    a = np.array([src[n][1] for n in shared])
    b = np.array([dst[n][1] for n in shared])
    radius_a, radius_b = np.linalg.norm(a - a.mean(0), axis=1).mean(), np.linalg.norm(b - b.mean(0), axis=1).mean()
    if radius_a < 1e-9:
        return None
    scale = radius_b / radius_a
    shift = b.mean(0) - scale * R @ a.mean(0)
    centre_misfit = np.sqrt(np.mean(np.sum((scale * a @ R.T + shift - b) ** 2, axis=1)))
    turned = rot.matrix_angle(R @ np.array([src[n][0] for n in shared]), np.array([dst[n][0] for n in shared]))
    rotation_misfit = float(np.degrees(np.sqrt(np.mean(turned**2))))
    # A Python bool: it goes into the stage's JSON record (``maps_agree``), which numpy's bool breaks.
    fits = bool(centre_misfit <= MAX_CENTRE_MISFIT * radius_b and rotation_misfit <= MAX_ROTATION_MISFIT_DEG)
    return pycolmap.Sim3d(scale, pycolmap.Rotation3d(R), shift), fits


def similarity(src: Poses, dst: Poses) -> pycolmap.Sim3d | None:
    """dst_from_src over their shared keyframes, or None where they cannot be compared or it
    does not carry the shared cameras onto each other."""
    fit = fit_poses(src, dst)
    return fit[0] if fit is not None and fit[1] else None


def agree(src: Poses, dst: Poses) -> bool | None:
    """Whether one similarity carries the shared cameras of two maps of the same keyframes onto
    each other; None where too few are shared to say."""
    fit = fit_poses(src, dst)
    return None if fit is None else fit[1]


def merge_overlapping(models: list[pycolmap.Reconstruction]) -> list[int]:
    """The segment of each model (models largest first). A model sharing keyframes with an
    earlier segment is transformed in place into its coordinates and joins it."""
    poses = [camera_poses(model) for model in models]
    segment = list(range(len(models)))
    for k in range(1, len(models)):
        for base in range(k):
            if segment[base] != base:
                continue
            sim = similarity(poses[k], poses[base])
            if sim is not None:
                models[k].transform(sim)
                poses[k] = camera_poses(models[k])
                segment[k] = base
                break
    return segment
