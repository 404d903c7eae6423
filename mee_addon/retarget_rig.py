"""The performer's motion onto a user's own rig: bone maps and the per-frame bone rotations.

A character's rig has its own bone names, rest pose (T or A pose), bone rolls and proportions.
Each mapped target bone is given the source joint's world rotation since rest, after a fixed
alignment that turns the source's rest bone direction onto the target's (both rest poses
stand the same way, so the alignment is the smallest rotation between them; the hips, which
branch, align on two directions: up the spine and across the hips). The bone then points
where the performer's does whatever its roll, and the root bone carries the performer's
travel scaled by the ratio of hip heights. Bones the map leaves out keep their rest pose
relative to their parent.

Presets name the bones of common rigs. Mixamo's ``mixamorig:`` skeleton is driven directly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import rotations as rot
from .motion import Motion
from .skeleton import SMPL_JOINTS

#: Engine joint -> Mixamo bone (the bone whose head is at that joint).
MIXAMO = {
    "pelvis": "Hips", "spine1": "Spine", "spine2": "Spine1", "spine3": "Spine2", "neck": "Neck", "head": "Head",
    **{f"{side}_{joint}": f"{side.title()}{bone}" for side in ("left", "right") for joint, bone in (
        ("collar", "Shoulder"), ("shoulder", "Arm"), ("elbow", "ForeArm"), ("wrist", "Hand"), ("hip", "UpLeg"),
        ("knee", "Leg"), ("ankle", "Foot"), ("foot", "ToeBase"))},
}
BONE_MAPS = {"mixamo": {joint: f"mixamorig:{bone}" for joint, bone in MIXAMO.items()}}


@dataclass(frozen=True)
class RigRest:
    """A target rig at rest: bones with parents before children, armature-space rest matrices
    (4x4, the bone's head at the translation), Z up as Blender armatures are."""

    names: tuple[str, ...]
    parents: tuple[int, ...]
    rest: np.ndarray  # (B, 4, 4)


def detect_bone_map(bone_names: list[str]) -> tuple[str, dict[str, str]] | None:
    """The preset whose bones the rig has (at least the hips, spine, arms and legs), if any."""
    for name, bone_map in BONE_MAPS.items():
        if sum(b in bone_names for b in bone_map.values()) >= len(bone_map) - 2:
            return name, {j: b for j, b in bone_map.items() if b in bone_names}
    return None


def _alignments(motion: Motion, rig: RigRest, bone_map: dict[str, str]) -> dict[int, np.ndarray]:
    """Per mapped target bone, the rotation from the source's rest directions to the target's."""
    skel = motion.skeleton
    src_rest = skel.rest_positions()
    heads = rig.rest[:, :3, 3]
    bone_of = {rig.names.index(b): skel.index(j) for j, b in bone_map.items()}
    align: dict[int, np.ndarray] = {}
    for b in range(len(rig.names)):
        if b not in bone_of:
            continue
        s = bone_of[b]
        kids = [(bone_of[c], c) for c in range(len(rig.names)) if _mapped_parent(rig, c, bone_of) == b and c in bone_of]
        src_dirs = [src_rest[sc] - src_rest[s] for sc, _ in kids]
        dst_dirs = [heads[tc] - heads[b] for _, tc in kids]
        sides = {skel.names[sc].split("_")[0]: k for k, (sc, _) in enumerate(kids)}
        if {"left", "right"} <= set(sides) and len(kids) >= 3:
            # A branching bone (hips, chest): up the middle child, and across from right to left.
            middle = next(k for k, (sc, _) in enumerate(kids) if not skel.names[sc].startswith(("left", "right")))
            across = [src_dirs[sides["left"]] - src_dirs[sides["right"]], dst_dirs[sides["left"]] - dst_dirs[sides["right"]]]
            align[b] = rot.kabsch(np.array([src_dirs[middle], across[0]]) / _norms([src_dirs[middle], across[0]]),
                                  np.array([dst_dirs[middle], across[1]]) / _norms([dst_dirs[middle], across[1]]))
        elif kids:
            align[b] = rot.rotation_between(src_dirs[0], dst_dirs[0])
        else:  # an end bone turns as its parent was turned
            parent = _mapped_parent(rig, b, bone_of)
            align[b] = align.get(parent, np.eye(3))
    return align


def _norms(vectors: list[np.ndarray]) -> np.ndarray:
    return np.linalg.norm(np.array(vectors), axis=1, keepdims=True)


def _mapped_parent(rig: RigRest, bone: int, mapped: dict[int, int]) -> int:
    """The nearest ancestor that is mapped, or -1."""
    p = rig.parents[bone]
    while p >= 0 and p not in mapped:
        p = rig.parents[p]
    return p


def retarget_to_rig(motion: Motion, rig: RigRest, bone_map: dict[str, str]) -> tuple[np.ndarray, np.ndarray, float]:
    """Each bone's pose rotation in its own rest frame per frame (T, B, 4, scalar last; identity
    for unmapped bones), the root bone's pose location in its rest frame (T, 3), and the scale
    from the performer to the rig (their hip heights)."""
    unknown = sorted(set(bone_map) - set(SMPL_JOINTS)) + sorted(b for b in bone_map.values() if b not in rig.names)
    if unknown:
        raise KeyError(f"the bone map names what neither body has: {', '.join(unknown)}")
    skel = motion.skeleton
    positions, world = motion.global_transforms()
    align = _alignments(motion, rig, bone_map)
    bone_of = {rig.names.index(b): skel.index(j) for j, b in bone_map.items()}
    rest_rot = rig.rest[:, :3, :3]
    frames = motion.num_frames
    posed = np.empty((frames, len(rig.names), 3, 3))
    basis = np.empty_like(posed)
    for b, p in enumerate(rig.parents):
        relative = rest_rot[b] if p < 0 else rest_rot[p].T @ rest_rot[b]
        parent_pose = np.eye(3) if p < 0 else posed[:, p]
        if b in bone_of:
            posed[:, b] = world[:, bone_of[b]] @ align[b].T @ rest_rot[b]
            basis[:, b] = relative.T @ np.swapaxes(parent_pose, -1, -2) @ posed[:, b]
        else:
            posed[:, b] = parent_pose @ relative
            basis[:, b] = np.eye(3)
    root = rig.parents.index(-1)
    scale = _leg_ratio(motion, rig, bone_map)
    travel = positions[:, skel.index(_joint_of(bone_map, rig.names[root]))] * scale
    location = (travel - rig.rest[root, :3, 3]) @ rest_rot[root]
    return rot.matrix_to_quat(basis), location, scale


def _leg_ratio(motion: Motion, rig: RigRest, bone_map: dict[str, str]) -> float:
    """How much longer the rig's legs are than the performer's (hip to knee to ankle, both
    sides), which fixes how far its hips travel; 1 where the map has no legs."""
    chain = [f"{side}_{joint}" for side in ("left", "right") for joint in ("hip", "knee", "ankle")]
    if not all(j in bone_map for j in chain):
        return 1.0
    src = motion.skeleton.rest_positions()
    heads = rig.rest[:, :3, 3]
    length = 0.0, 0.0
    for side in (chain[:3], chain[3:]):
        for a, b in zip(side, side[1:], strict=False):
            length = (length[0] + np.linalg.norm(src[motion.skeleton.index(b)] - src[motion.skeleton.index(a)]),
                      length[1] + np.linalg.norm(heads[rig.names.index(bone_map[b])] - heads[rig.names.index(bone_map[a])]))
    return float(length[1] / length[0])


def _joint_of(bone_map: dict[str, str], bone: str) -> str:
    joint = next((j for j, b in bone_map.items() if b == bone), None)
    if joint is None:
        raise KeyError(f"the rig's root bone '{bone}' is not in the bone map: map the pelvis to it")
    return joint
