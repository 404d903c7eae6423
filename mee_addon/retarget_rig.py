"""The performer's motion onto a user's own rig: bone maps and the per-frame bone rotations.

A character's rig has its own bone names, rest pose (T or A pose), bone rolls and proportions.
Each mapped target bone is given the source joint's world rotation since rest, after a fixed
alignment that turns the source's rest bone direction onto the target's (both rest poses
stand the same way, so the alignment is the smallest rotation between them; the hips, which
branch, align on two directions: up the spine and across the hips). The bone then points
where the performer's does whatever its roll, and the root bone carries the performer's
travel scaled by the ratio of hip heights. Bones the map leaves out keep their rest pose
relative to their parent.

Presets name the bones of common rigs. Mixamo's ``mixamorig:`` skeleton is driven directly;
a Rigify rig is driven through its FK controls (``RIGIFY`` says why), and because its controls
follow their parents through constraints, Blender evaluates the rig while the rotations
computed here are put onto it.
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
#: Engine joint -> the ORG- bone of a rig Rigify generated from its human metarigs: the
#: metarig's own bones, so the rest alignment and the segment lengths are the character's.
RIGIFY = {
    "pelvis": "ORG-spine", "spine1": "ORG-spine.001", "spine2": "ORG-spine.002", "spine3": "ORG-spine.003",
    "neck": "ORG-spine.004", "head": "ORG-spine.006",
    **{f"{side}_{joint}": f"ORG-{bone}.{side[0].upper()}" for side in ("left", "right") for joint, bone in (
        ("collar", "shoulder"), ("shoulder", "upper_arm"), ("elbow", "forearm"), ("wrist", "hand"),
        ("hip", "thigh"), ("knee", "shin"), ("ankle", "foot"), ("foot", "toe"))},
}
#: ORG- bone -> the Rigify controls keyed to pose it. The FK controls are driven, not the DEF-
#: bones: those copy the ORG- bones by constraints, so keys on them would be overridden, and
#: the controls are what an animator goes on to edit. The limbs are switched to FK. The torso
#: control carries the travel and turns with the pelvis; the lower spine's FK controls hang
#: down from it (Rigify's hips side is a reversed chain), so the pelvis's own turn goes on
#: spine_fk after the torso; the hips and chest controls stay at rest.
RIGIFY_CONTROLS = {
    "ORG-spine": ("torso", "spine_fk"), "ORG-spine.001": ("spine_fk.001",), "ORG-spine.002": ("spine_fk.002",),
    "ORG-spine.003": ("spine_fk.003",), "ORG-spine.004": ("neck",), "ORG-spine.006": ("head",),
    **{f"ORG-{bone}.{s}": (f"{control}.{s}",) for s in ("L", "R") for bone, control in (
        ("shoulder", "shoulder"), ("upper_arm", "upper_arm_fk"), ("forearm", "forearm_fk"), ("hand", "hand_fk"),
        ("thigh", "thigh_fk"), ("shin", "shin_fk"), ("foot", "foot_fk"), ("toe", "toe_fk"))},
}
BONE_MAPS = {"mixamo": {joint: f"mixamorig:{bone}" for joint, bone in MIXAMO.items()}, "rigify": RIGIFY}
#: Mapped bone -> the bones keyed to pose it, in order, where those are others (a control rig's controls).
CONTROLS = RIGIFY_CONTROLS


@dataclass(frozen=True)
class RigRest:
    """A target rig at rest: bones with parents before children, armature-space rest matrices
    (4x4, the bone's head at the translation), Z up as Blender armatures are."""

    names: tuple[str, ...]
    parents: tuple[int, ...]
    rest: np.ndarray  # (B, 4, 4)


#: The joints a bone map must name: without them the travel, a limb or the spine would stand still.
REQUIRED_JOINTS: tuple[str, ...] = ("pelvis", "spine1", *(f"{side}_{joint}" for side in ("left", "right") for joint in (
    "hip", "knee", "ankle", "shoulder", "elbow", "wrist")))
#: The joints as a bone map lists them for a person to fill in: down the body, then each limb.
MAP_ORDER: tuple[str, ...] = ("pelvis", "spine1", "spine2", "spine3", "neck", "head", *(
    f"{side}_{joint}" for side in ("left", "right") for joint in ("collar", "shoulder", "elbow", "wrist", "hand")), *(
    f"{side}_{joint}" for side in ("left", "right") for joint in ("hip", "knee", "ankle", "foot")))


def bone_map_problems(bone_map: dict[str, str], bone_names: list[str]) -> list[str]:
    """What is wrong with a bone map a person wrote for a rig with ``bone_names``, a sentence
    each; empty when Retarget can use it."""
    problems = [f"no joint '{joint}'" for joint in bone_map if joint not in SMPL_JOINTS]
    problems += [f"{joint_label(joint)}: the rig has no bone '{bone}'" for joint, bone in bone_map.items() if bone not in bone_names]
    users: dict[str, list[str]] = {}
    for joint, bone in bone_map.items():
        users.setdefault(bone, []).append(joint_label(joint))
    problems += [f"'{bone}' is given to {' and '.join(joints)}" for bone, joints in users.items() if len(joints) > 1]
    missing = [joint_label(joint) for joint in REQUIRED_JOINTS if not bone_map.get(joint)]
    return problems + ([f"name a bone for {', '.join(missing)}"] if missing else [])


def joint_label(joint: str) -> str:
    """A joint as the bone map's form names it ("Left Wrist")."""
    return joint.replace("_", " ").title()


def detect_bone_map(bone_names: list[str]) -> tuple[str, dict[str, str]] | None:
    """The preset whose bones the rig has (at least the hips, spine, arms and legs), if any."""
    for name, bone_map in BONE_MAPS.items():
        if sum(b in bone_names for b in bone_map.values()) >= len(bone_map) - 2:
            return name, {j: b for j, b in bone_map.items() if b in bone_names}
    return None


def _mapped_ancestors(motion: Motion, bone_map: dict[str, str]) -> dict[str, str | None]:
    """Per mapped joint, its nearest ancestor joint that is mapped too (None for the top). The
    performer's skeleton says who hangs from whom, not the rig: a control rig (Rigify) rewires
    its bones' parents through its mechanism bones."""
    skel = motion.skeleton
    out: dict[str, str | None] = {}
    for joint in bone_map:
        p = skel.parents[skel.index(joint)]
        while p >= 0 and skel.names[p] not in bone_map:
            p = skel.parents[p]
        out[joint] = skel.names[p] if p >= 0 else None
    return out


def _alignments(motion: Motion, rig: RigRest, bone_map: dict[str, str]) -> dict[str, np.ndarray]:
    """Per mapped joint, the rotation from the source's rest directions to the target bone's."""
    skel = motion.skeleton
    src_rest = skel.rest_positions()
    heads = {j: rig.rest[rig.names.index(b), :3, 3] for j, b in bone_map.items()}
    ancestors = _mapped_ancestors(motion, bone_map)
    align: dict[str, np.ndarray] = {}
    for joint in sorted(bone_map, key=skel.index):
        s = skel.index(joint)
        kids = [k for k in sorted(bone_map, key=skel.index) if ancestors[k] == joint]
        src_dirs = [src_rest[skel.index(k)] - src_rest[s] for k in kids]
        dst_dirs = [heads[k] - heads[joint] for k in kids]
        sides = {k.split("_")[0]: n for n, k in enumerate(kids)}
        if {"left", "right"} <= set(sides) and len(kids) >= 3:
            # A branching bone (hips, chest): up the middle child, and across from right to left.
            middle = next(n for n, k in enumerate(kids) if not k.startswith(("left", "right")))
            across = [src_dirs[sides["left"]] - src_dirs[sides["right"]], dst_dirs[sides["left"]] - dst_dirs[sides["right"]]]
            align[joint] = rot.kabsch(np.array([src_dirs[middle], across[0]]) / _norms([src_dirs[middle], across[0]]),
                                      np.array([dst_dirs[middle], across[1]]) / _norms([dst_dirs[middle], across[1]]))
        elif kids:
            align[joint] = rot.rotation_between(src_dirs[0], dst_dirs[0])
        else:  # an end bone turns as its parent was turned
            align[joint] = align.get(ancestors[joint], np.eye(3))
    return align


def _norms(vectors: list[np.ndarray]) -> np.ndarray:
    return np.linalg.norm(np.array(vectors), axis=1, keepdims=True)


def _check(motion: Motion, rig: RigRest, bone_map: dict[str, str]) -> None:
    unknown = sorted(set(bone_map) - set(SMPL_JOINTS)) + sorted(b for b in bone_map.values() if b not in rig.names)
    if unknown:
        raise KeyError(f"the bone map names what neither body has: {', '.join(unknown)}")


def posed_rotations(motion: Motion, rig: RigRest, bone_map: dict[str, str]) -> np.ndarray:
    """Every rig bone's armature-space rotation per frame (T, B, 3, 3): a mapped bone turned as
    its performer joint is, after the rest alignment; the others at rest relative to their parent."""
    _check(motion, rig, bone_map)
    skel = motion.skeleton
    _, world = motion.global_transforms()
    align = _alignments(motion, rig, bone_map)
    joint_of = {rig.names.index(b): j for j, b in bone_map.items()}
    rest_rot = rig.rest[:, :3, :3]
    posed = np.empty((motion.num_frames, len(rig.names), 3, 3))
    for b, p in enumerate(rig.parents):
        if b in joint_of:
            posed[:, b] = world[:, skel.index(joint_of[b])] @ align[joint_of[b]].T @ rest_rot[b]
        else:
            posed[:, b] = rest_rot[b] if p < 0 else posed[:, p] @ (rest_rot[p].T @ rest_rot[b])
    return posed


def mapped_poses(motion: Motion, rig: RigRest, bone_map: dict[str, str]) -> dict[str, np.ndarray]:
    """Each mapped bone's armature-space pose per frame (T, 4, 4): turned as its joint is, with
    its head carried down the performer's chain from the pelvis (whose head travels), each
    segment as long as the rig's own. What a control rig's controls are set to."""
    posed = posed_rotations(motion, rig, bone_map)
    travel, _ = pelvis_travel(motion, rig, bone_map)
    ancestors = _mapped_ancestors(motion, bone_map)
    poses: dict[str, np.ndarray] = {}
    for joint in sorted(bone_map, key=motion.skeleton.index):
        b = rig.names.index(bone_map[joint])
        pose = np.zeros((motion.num_frames, 4, 4))
        pose[:, :3, :3], pose[:, 3, 3] = posed[:, b], 1.0
        parent = ancestors[joint]
        if parent is None:
            pose[:, :3, 3] = travel
        else:
            p = rig.names.index(bone_map[parent])
            offset = rig.rest[p, :3, :3].T @ (rig.rest[b, :3, 3] - rig.rest[p, :3, 3])
            pose[:, :3, 3] = poses[parent][:, :3, 3] + poses[parent][:, :3, :3] @ offset
        poses[joint] = pose
    return poses


def pelvis_travel(motion: Motion, rig: RigRest, bone_map: dict[str, str]) -> tuple[np.ndarray, float]:
    """Where the rig's pelvis bone goes per frame (T, 3, armature space): the performer's pelvis
    path scaled by the ratio of leg lengths; and that ratio."""
    scale = _leg_ratio(motion, rig, bone_map)
    positions, _ = motion.global_transforms()
    return positions[:, motion.skeleton.index("pelvis")] * scale, scale


def retarget_to_rig(motion: Motion, rig: RigRest, bone_map: dict[str, str]) -> tuple[np.ndarray, np.ndarray, float]:
    """Each bone's pose rotation in its own rest frame per frame (T, B, 4, scalar last; identity
    for unmapped bones), the root bone's pose location in its rest frame (T, 3), and the scale
    from the performer to the rig (their leg lengths). For rigs whose bones follow their
    parents alone; a control rig's constraints need the rig itself (``bl_scene.rig_retarget``)."""
    posed = posed_rotations(motion, rig, bone_map)
    rest_rot = rig.rest[:, :3, :3]
    basis = np.empty_like(posed)
    for b, p in enumerate(rig.parents):
        relative = rest_rot[b] if p < 0 else rest_rot[p].T @ rest_rot[b]
        parent_pose = np.eye(3) if p < 0 else posed[:, p]
        basis[:, b] = relative.T @ np.swapaxes(parent_pose, -1, -2) @ posed[:, b]
    root = rig.parents.index(-1)
    if _joint_of(bone_map, rig.names[root]) != "pelvis":
        raise KeyError(f"the rig's root bone '{rig.names[root]}' is not mapped to the pelvis")
    travel, scale = pelvis_travel(motion, rig, bone_map)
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
