"""Retargeting BVH skeletons onto the SMPL-like skeleton by a joint map.

Studios name and orient their bones in many ways (Maya-style axes along each bone, zero
poses that are not T-poses), so nothing here trusts a file's rest pose. For each mapped
joint we work out once, from the skeleton itself, how that source joint would be turned
if the performer stood in our T-pose (``tpose``), then every frame is a product with that
constant. The fitted skeleton keeps the performer's own bone lengths, so mapped joints land
exactly where the source's own forward kinematics puts them.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from . import rotations as rot
from .bvh import BvhClip
from .errors import InputError
from .motion import Motion
from .skeleton import SMPL_JOINTS, SMPL_PARENTS, Skeleton, smpl_like_skeleton

JointMap = Mapping[str, str | None]

#: Bandai Namco Research Motion Dataset 1 and 2 (22 joints; spine2 and the hands have no source).
BANDAI_NAMCO_MAP: JointMap = {
    "pelvis": "Hips", "left_hip": "UpperLeg_L", "right_hip": "UpperLeg_R", "spine1": "Spine",
    "left_knee": "LowerLeg_L", "right_knee": "LowerLeg_R", "spine2": None,
    "left_ankle": "Foot_L", "right_ankle": "Foot_R", "spine3": "Chest",
    "left_foot": "Toes_L", "right_foot": "Toes_R", "neck": "Neck",
    "left_collar": "Shoulder_L", "right_collar": "Shoulder_R", "head": "Head",
    "left_shoulder": "UpperArm_L", "right_shoulder": "UpperArm_R",
    "left_elbow": "LowerArm_L", "right_elbow": "LowerArm_R",
    "left_wrist": "Hand_L", "right_wrist": "Hand_R", "left_hand": None, "right_hand": None,
}

#: The CMU motion capture database's 31-joint BVH skeleton.
CMU_MAP: JointMap = {
    "pelvis": "Hips", "left_hip": "LeftUpLeg", "right_hip": "RightUpLeg", "spine1": "LowerBack",
    "left_knee": "LeftLeg", "right_knee": "RightLeg", "spine2": "Spine",
    "left_ankle": "LeftFoot", "right_ankle": "RightFoot", "spine3": "Spine1",
    "left_foot": "LeftToeBase", "right_foot": "RightToeBase", "neck": "Neck1",
    "left_collar": "LeftShoulder", "right_collar": "RightShoulder", "head": "Head",
    "left_shoulder": "LeftArm", "right_shoulder": "RightArm",
    "left_elbow": "LeftForeArm", "right_elbow": "RightForeArm",
    "left_wrist": "LeftHand", "right_wrist": "RightHand",
    "left_hand": "LeftFingerBase", "right_hand": "RightFingerBase",
}

#: Our own skeleton, as ``write_bvh`` exports it, so exported clips come back in.
SMPL_MAP: JointMap = {name: name for name in SMPL_JOINTS}

KNOWN_MAPS: dict[str, JointMap] = {"bandai-namco": BANDAI_NAMCO_MAP, "cmu": CMU_MAP, "smpl": SMPL_MAP}


def detect_joint_map(clip: BvhClip) -> JointMap:
    """The built-in map whose source joints the clip has, or an error naming what is missing."""
    present = set(clip.names)
    best_name, best_missing = "", None
    for name, joint_map in KNOWN_MAPS.items():
        missing = sorted(s for s in joint_map.values() if s and s not in present)
        if not missing:
            return joint_map
        if best_missing is None or len(missing) < len(best_missing):
            best_name, best_missing = name, missing
    raise InputError(
        clip.path,
        f"no built-in joint map fits this skeleton; closest is '{best_name}', which lacks joints {best_missing}",
        f"Pass a joint map naming, for each SMPL joint, one of this file's joints: {list(clip.names)}",
    )


def _validate_map(clip: BvhClip, joint_map: JointMap) -> dict[int, int]:
    unknown_targets = sorted(set(joint_map) - set(SMPL_JOINTS))
    missing = sorted(s for s in joint_map.values() if s and s not in clip.names)
    if unknown_targets or missing:
        problem = []
        if missing:
            problem.append(f"the map names joints the file does not have: {missing}")
        if unknown_targets:
            problem.append(f"the map names unknown SMPL joints: {unknown_targets}")
        raise InputError(clip.path, "; ".join(problem), f"This file's joints are {list(clip.names)}")
    mapping = {SMPL_JOINTS.index(t): clip.names.index(s) for t, s in joint_map.items() if s}
    if 0 not in mapping:
        raise InputError(clip.path, "the joint map gives no source for 'pelvis'", "Map pelvis to the hip/root joint")
    return mapping


def _mapped_descendants(mapping: dict[int, int]) -> dict[int, list[int]]:
    """For each mapped target joint, the nearest mapped joints below it (through unmapped ones)."""
    below: dict[int, list[int]] = {j: [] for j in mapping}
    for j in range(len(SMPL_JOINTS)):
        if j in mapping and j != 0:
            a = SMPL_PARENTS[j]
            while a not in mapping:
                a = SMPL_PARENTS[a]
            below[a].append(j)
    return below


def _mapped_ancestor(j: int, mapping: dict[int, int]) -> int:
    a = SMPL_PARENTS[j]
    while a not in mapping:
        a = SMPL_PARENTS[a]
    return a


def retarget(
    clip: BvhClip,
    joint_map: JointMap | None = None,
    *,
    height_m: float | None = None,
    unit: str = "auto",
) -> Motion:
    """The clip as a ``Motion`` on an SMPL-like skeleton with the source's bone lengths.

    ``height_m`` rescales skeleton and translation to that stature (sole to crown).
    """
    joint_map = detect_joint_map(clip) if joint_map is None else joint_map
    mapping = _validate_map(clip, joint_map)
    src_pos, src_rot = clip.global_transforms(unit)
    below = _mapped_descendants(mapping)
    template = smpl_like_skeleton().rest_positions()

    # Each mapped child seen from its mapped parent, in the parent's frame; constant over
    # time unless unmapped source joints in between move, so the median is robust.
    local_vec: dict[int, np.ndarray] = {}
    for j, kids in below.items():
        for d in kids:
            rel = src_pos[:, mapping[d]] - src_pos[:, mapping[j]]
            local_vec[d] = np.median(np.einsum("tji,tj->ti", src_rot[:, mapping[j]], rel), axis=0)

    tpose = _tpose_orientations(mapping, below, local_vec, template)
    offsets = _fitted_offsets(mapping, below, local_vec, tpose, template)
    skeleton = Skeleton(SMPL_JOINTS, SMPL_PARENTS, offsets)

    frames = clip.num_frames
    world = np.empty((frames, len(SMPL_JOINTS), 3, 3))
    for j in range(len(SMPL_JOINTS)):
        if j in mapping:
            world[:, j] = src_rot[:, mapping[j]] @ tpose[j].T
        else:
            world[:, j] = world[:, SMPL_PARENTS[j]]
    local = world.copy()
    for j, p in enumerate(SMPL_PARENTS):
        if p >= 0:
            local[:, j] = np.swapaxes(world[:, p], -1, -2) @ world[:, j]
    quats = rot.quat_continuous(rot.matrix_to_quat(local))
    motion = Motion(skeleton, clip.fps, src_pos[:, mapping[0]], quats)
    if height_m is not None:
        motion = scale_motion(motion, height_m / skeleton.stature())
    return motion


def _tpose_orientations(mapping, below, local_vec, template) -> dict[int, np.ndarray]:
    """World orientation each mapped source joint would have in our T-pose.

    Joints with several mapped children (pelvis, chest) are fixed by all of them at once;
    a joint with one child is swung from its parent's orientation onto the T-pose bone,
    which adds no twist, as an animator would pose it; a leaf keeps its parent's.
    """
    tpose: dict[int, np.ndarray] = {}
    for j in sorted(mapping):
        kids = [d for d in below[j] if np.linalg.norm(local_vec[d]) > 1e-6]
        inherited = np.eye(3) if j == 0 else tpose[_mapped_ancestor(j, mapping)]
        if len(kids) >= 2:
            src = np.array([local_vec[d] / np.linalg.norm(local_vec[d]) for d in kids])
            dst = np.array([(template[d] - template[j]) / np.linalg.norm(template[d] - template[j]) for d in kids])
            tpose[j] = rot.kabsch(src, dst)
        elif kids:
            d = kids[0]
            tpose[j] = rot.rotation_between(inherited @ local_vec[d], template[d] - template[j]) @ inherited
        else:
            tpose[j] = inherited
    return tpose


def _fitted_offsets(mapping, below, local_vec, tpose, template) -> np.ndarray:
    """Rest offsets of the SMPL-like skeleton that reproduce the source's bone vectors."""
    n = len(SMPL_JOINTS)
    offsets = np.full((n, 3), np.nan)
    for j, kids in below.items():
        for d in kids:
            total = tpose[j] @ local_vec[d]
            chain = [d]
            while SMPL_PARENTS[chain[-1]] != j:
                chain.append(SMPL_PARENTS[chain[-1]])
            # Unmapped joints in between (spine2) divide the bone as the template does.
            lengths = np.array([np.linalg.norm(template[c] - template[SMPL_PARENTS[c]]) for c in chain])
            for c, length in zip(chain, lengths, strict=True):
                offsets[c] = total * length / lengths.sum()
    offsets[0] = 0.0
    partial = Skeleton(SMPL_JOINTS, SMPL_PARENTS, np.nan_to_num(offsets))
    scale = partial.stature() / smpl_like_skeleton().stature()
    standard = smpl_like_skeleton(partial.stature()).offsets
    missing = np.isnan(offsets[:, 0])
    offsets[missing] = standard[missing]
    # Rest pose with the ankles at the template's height above the floor.
    rest = Skeleton(SMPL_JOINTS, SMPL_PARENTS, offsets).rest_positions()
    ankle_z = template[SMPL_JOINTS.index("left_ankle"), 2] * scale
    offsets[0] = (0.0, 0.0, ankle_z - rest[[7, 8], 2].mean())
    return offsets


def scale_motion(motion: Motion, factor: float) -> Motion:
    """The same motion performed by a body ``factor`` times the size (translations too)."""
    return Motion(motion.skeleton.scaled(factor), motion.fps, motion.root_translation * factor, motion.local_rotations)
