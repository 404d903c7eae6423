"""The one motion type every stage takes and returns, and forward kinematics over it."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import rotations as rot
from .interpolation import Interpolation
from .skeleton import Skeleton


@dataclass(frozen=True)
class Motion:
    """A skeleton animated over time.

    ``root_translation`` (T, 3) is the root joint's world position in metres;
    ``local_rotations`` (T, J, 4) are scalar-last quaternions of each joint relative to its
    parent (the root's relative to the world). Identity everywhere is the rest pose.
    """

    skeleton: Skeleton
    fps: float
    root_translation: np.ndarray = field(repr=False)
    local_rotations: np.ndarray = field(repr=False)

    def __post_init__(self) -> None:
        trans = np.asarray(self.root_translation, dtype=np.float64)
        quats = np.asarray(self.local_rotations, dtype=np.float64)
        frames = len(trans)
        if trans.shape != (frames, 3) or quats.shape != (frames, self.skeleton.num_joints, 4):
            raise ValueError(
                f"expected ({frames}, 3) translations and ({frames}, {self.skeleton.num_joints}, 4)"
                f" rotations, got {trans.shape} and {quats.shape}"
            )
        if self.fps <= 0:
            raise ValueError("fps must be positive")
        if not np.all(np.linalg.norm(quats, axis=-1) > 1e-6):
            raise ValueError("rotations include quaternions of zero length")
        quats = rot.quat_normalize(quats)
        object.__setattr__(self, "root_translation", trans)
        object.__setattr__(self, "local_rotations", quats)

    @property
    def num_frames(self) -> int:
        return len(self.root_translation)

    @property
    def duration_s(self) -> float:
        return self.num_frames / self.fps

    def global_transforms(self) -> tuple[np.ndarray, np.ndarray]:
        """World positions (T, J, 3) and world rotation matrices (T, J, 3, 3) of every joint."""
        return forward_kinematics(self.skeleton, self.root_translation, rot.quat_to_matrix(self.local_rotations))

    def joint_positions(self) -> np.ndarray:
        return self.global_transforms()[0]

    def slice(self, start: int, stop: int | None = None) -> Motion:
        return Motion(self.skeleton, self.fps, self.root_translation[start:stop], self.local_rotations[start:stop])


def forward_kinematics(
    skeleton: Skeleton, root_translation: np.ndarray, local_matrices: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """World positions and rotations from local rotation matrices (T, J, 3, 3)."""
    translations = np.broadcast_to(skeleton.offsets, local_matrices.shape[:2] + (3,)).copy()
    translations[:, 0] = root_translation
    return chain_transforms(skeleton.parents, translations, local_matrices)


def chain_transforms(
    parents: tuple[int, ...], local_translations: np.ndarray, local_matrices: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """World positions (T, J, 3) and rotations (T, J, 3, 3) down a joint tree.

    ``local_translations`` (T, J, 3) are each joint's position in its parent's frame (the
    root's in the world). Loops over joints, never over frames: each step is one batched
    product over the whole clip, which keeps an hour of motion in well under a second.
    """
    frames, joints = local_matrices.shape[:2]
    positions = np.empty((frames, joints, 3))
    globals_ = np.empty((frames, joints, 3, 3))
    for j, p in enumerate(parents):
        if p < 0:
            globals_[:, j] = local_matrices[:, j]
            positions[:, j] = local_translations[:, j]
        else:
            globals_[:, j] = globals_[:, p] @ local_matrices[:, j]
            positions[:, j] = positions[:, p] + (globals_[:, p] @ local_translations[:, j, :, None])[..., 0]
    return positions, globals_


def rest_motion(skeleton: Skeleton, frames: int = 1, fps: float = 30.0) -> Motion:
    """The rest pose held for ``frames`` frames."""
    quats = np.zeros((frames, skeleton.num_joints, 4))
    quats[..., 3] = 1.0
    return Motion(skeleton, fps, np.tile(skeleton.offsets[0], (frames, 1)), quats)


def resample_motion(motion: Motion, fps: float) -> Motion:
    """The motion at another frame rate: slerp for rotations, linear for the root."""
    if abs(fps - motion.fps) < 1e-9:
        return motion
    times = np.arange(0.0, (motion.num_frames - 1) / motion.fps + 1e-9, 1.0 / fps)
    at = Interpolation.between(np.arange(motion.num_frames) / motion.fps, times)
    return Motion(motion.skeleton, fps, at.linear(motion.root_translation), at.slerp(motion.local_rotations))
