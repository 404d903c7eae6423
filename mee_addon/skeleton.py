"""Skeletons: joint names, parents and rest offsets, and the SMPL-like body every stage uses.

The SMPL-like skeleton has SMPL's 24 joint names and parents, so results line up with the
literature, but its rest pose and bone lengths are our own, built from published
anthropometric segment proportions (fractions of stature, after Drillis and Contini). No
SMPL model file or anything derived from one is used.

The rest pose is a T-pose in the engine's world frame (Z up, facing -Y, left is +X) in
which every joint's local frame is aligned with the world, so a local rotation of
identity everywhere *is* the T-pose.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

SMPL_JOINTS: tuple[str, ...] = (
    "pelvis", "left_hip", "right_hip", "spine1", "left_knee", "right_knee", "spine2",
    "left_ankle", "right_ankle", "spine3", "left_foot", "right_foot", "neck", "left_collar",
    "right_collar", "head", "left_shoulder", "right_shoulder", "left_elbow", "right_elbow",
    "left_wrist", "right_wrist", "left_hand", "right_hand",
)
SMPL_PARENTS: tuple[int, ...] = (
    -1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21,
)
#: The 22 joints that body metrics are computed over: SMPL order minus the two hands.
BODY_JOINTS: tuple[int, ...] = tuple(range(22))
#: Each side's wrist joint, left then right: the order every per-hand array keeps.
WRISTS: tuple[int, int] = (SMPL_JOINTS.index("left_wrist"), SMPL_JOINTS.index("right_wrist"))
#: The joints F_est's first stage predicts relative to the head: left and right wrists, then ankles.
END_EFFECTORS: tuple[int, ...] = (*WRISTS, SMPL_JOINTS.index("left_ankle"), SMPL_JOINTS.index("right_ankle"))

DEFAULT_HEIGHT_M = 1.70

# Rest positions of the left half and the midline as fractions of stature: (x, y, z)
# with x to the performer's left, y backwards (they face -Y), z up from the floor.
# Heights follow Drillis and Contini (ankle 0.039, knee 0.285, hip joint ~0.50,
# shoulder 0.818, chin 0.870); arm segments 0.186 (upper arm) and 0.146 (forearm);
# thigh 0.245, shank 0.246; the head top is at 1.0 by definition.
_TEMPLATE_FRACTIONS: dict[str, tuple[float, float, float]] = {
    "pelvis": (0.0, 0.0, 0.530),
    "left_hip": (0.052, 0.0, 0.500),
    "spine1": (0.0, 0.005, 0.590),
    "left_knee": (0.052, -0.004, 0.285),
    "spine2": (0.0, 0.008, 0.660),
    "left_ankle": (0.052, 0.012, 0.039),
    "spine3": (0.0, 0.006, 0.725),
    "left_foot": (0.056, -0.085, 0.012),
    "neck": (0.0, 0.008, 0.836),
    "left_collar": (0.028, 0.002, 0.800),
    "head": (0.0, -0.004, 0.900),
    "left_shoulder": (0.105, 0.008, 0.818),
    "left_elbow": (0.291, 0.008, 0.818),
    "left_wrist": (0.437, 0.008, 0.818),
    "left_hand": (0.495, 0.008, 0.818),
}
_HEAD_TO_ANKLE_FRACTION = _TEMPLATE_FRACTIONS["head"][2] - _TEMPLATE_FRACTIONS["left_ankle"][2]


@dataclass(frozen=True)
class Skeleton:
    """A joint tree with rest offsets in metres (each joint's position in its parent's frame)."""

    names: tuple[str, ...]
    parents: tuple[int, ...]
    offsets: np.ndarray = field(repr=False)

    def __post_init__(self) -> None:
        offsets = np.array(self.offsets, dtype=np.float64)
        if offsets.shape != (len(self.names), 3) or len(self.parents) != len(self.names):
            raise ValueError("names, parents and offsets must describe the same joints")
        if any(p >= i for i, p in enumerate(self.parents)):
            raise ValueError("every parent must come before its child")
        offsets.setflags(write=False)
        object.__setattr__(self, "offsets", offsets)

    @property
    def num_joints(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        return self.names.index(name)

    def children(self, joint: int) -> list[int]:
        return [i for i, p in enumerate(self.parents) if p == joint]

    def rest_positions(self) -> np.ndarray:
        """Joint positions of the rest pose, the root at its rest offset."""
        pos = np.zeros((self.num_joints, 3))
        for j, p in enumerate(self.parents):
            pos[j] = self.offsets[j] if p < 0 else pos[p] + self.offsets[j]
        return pos

    def stature(self) -> float:
        """Standing height, sole to crown, from the head-to-ankle span of the rest pose.

        Joints sit inside the body, so the crown and sole are not joints; the span
        between the head joint and the ankles is the same fixed fraction of stature for
        every body built from our proportions, and that holds for fitted skeletons too.
        """
        pos = self.rest_positions()
        ankles = [self.index(n) for n in ("left_ankle", "right_ankle")]
        span = pos[self.index("head"), 2] - pos[ankles, 2].mean()
        return float(span / _HEAD_TO_ANKLE_FRACTION)

    def scaled(self, factor: float) -> Skeleton:
        return Skeleton(self.names, self.parents, self.offsets * factor)


def smpl_like_skeleton(height_m: float = DEFAULT_HEIGHT_M) -> Skeleton:
    """The SMPL-like body at ``height_m`` (sole to head top), feet on the floor (z = 0)."""
    positions = np.zeros((len(SMPL_JOINTS), 3))
    for j, name in enumerate(SMPL_JOINTS):
        side = name.split("_", 1)
        if side[0] == "right":
            x, y, z = _TEMPLATE_FRACTIONS["left_" + side[1]]
            positions[j] = (-x, y, z)
        else:
            positions[j] = _TEMPLATE_FRACTIONS[name]
    positions *= height_m
    offsets = positions.copy()
    for j, p in enumerate(SMPL_PARENTS):
        if p >= 0:
            offsets[j] = positions[j] - positions[p]
    return Skeleton(SMPL_JOINTS, SMPL_PARENTS, offsets)
