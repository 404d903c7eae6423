"""The performer's armature: bones placed on the skeleton's rest pose, and engine poses in bone space."""

from __future__ import annotations

import bpy
import numpy as np
from mathutils import Vector

from ..mee_addon import rotations as rot
from ..mee_addon.skeleton import Skeleton

#: Custom property marking armatures this add-on built, with the skeleton's joint order.
JOINTS_PROP = "mee_joints"


def _bone_tail(skeleton: Skeleton, rest: np.ndarray, j: int) -> np.ndarray:
    """Where bone ``j`` points: its child, the spine for a branching joint, or on along its parent."""
    kids = skeleton.children(j)
    long_kids = [c for c in kids if np.linalg.norm(skeleton.offsets[c]) > 1e-4]
    if len(long_kids) == 1:
        return rest[long_kids[0]]
    if long_kids:
        # Branching joints (pelvis, chest) point at the child most nearly above them.
        up = max(long_kids, key=lambda c: skeleton.offsets[c][2] / np.linalg.norm(skeleton.offsets[c]))
        return rest[up]
    parent = skeleton.parents[j]
    incoming = skeleton.offsets[j] if parent >= 0 else np.array([0.0, 0.0, 0.1])
    length = max(np.linalg.norm(incoming) * 0.5, 0.03)
    direction = incoming / max(np.linalg.norm(incoming), 1e-9)
    return rest[j] + direction * length


def build_armature(skeleton: Skeleton, name: str = "MEE_Performer") -> bpy.types.Object:
    """An armature object in the active scene whose bones are the skeleton's joints.

    Bone Z axes point forward (-Y), or up for bones that themselves point forward (feet),
    so rotating any bone about its local X bends it the way an animator expects.
    """
    data = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, data)
    bpy.context.scene.collection.objects.link(obj)
    obj[JOINTS_PROP] = list(skeleton.names)
    view_layer = bpy.context.view_layer
    view_layer.objects.active = obj
    obj.select_set(True)
    rest = skeleton.rest_positions()
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        bones = []
        for j, joint in enumerate(skeleton.names):
            bone = data.edit_bones.new(joint)
            bone.head = Vector(rest[j])
            bone.tail = Vector(_bone_tail(skeleton, rest, j))
            along = (bone.tail - bone.head).normalized()
            bone.align_roll(Vector((0.0, 0.0, 1.0)) if abs(along.y) > 0.8 else Vector((0.0, -1.0, 0.0)))
            if skeleton.parents[j] >= 0:
                bone.parent = bones[skeleton.parents[j]]
            bones.append(bone)
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
    for pose_bone in obj.pose.bones:
        pose_bone.rotation_mode = "QUATERNION"
    return obj


def bone_rest_quats(obj: bpy.types.Object, names: tuple[str, ...]) -> np.ndarray:
    """Rest orientation of each bone in armature space, as (J, 4) scalar-last quaternions."""
    mats = np.array([np.array(obj.data.bones[n].matrix_local)[:3, :3] for n in names])
    return rot.matrix_to_quat(mats)


def engine_to_bone_quats(local_quats: np.ndarray, rest_quats: np.ndarray) -> np.ndarray:
    """Engine local rotations (world-aligned rest frames) to Blender pose-bone rotations.

    A pose bone rotates in its own rest frame B, so the engine's L becomes B^-1 L B.
    Returned scalar-first (w, x, y, z), as Blender stores them, and sign-continuous.
    """
    rest = np.broadcast_to(rest_quats, local_quats.shape)
    bone = rot.quat_multiply(rot.quat_conjugate(rest), rot.quat_multiply(local_quats, rest))
    bone = rot.quat_continuous(bone)
    return np.concatenate([bone[..., 3:], bone[..., :3]], axis=-1)


def joint_positions(obj: bpy.types.Object, frames: list[int], names: tuple[str, ...] | None = None) -> np.ndarray:
    """World positions of bone heads at ``frames`` (F, J, 3), as Blender evaluates them."""
    names = names or tuple(obj.get(JOINTS_PROP, [b.name for b in obj.data.bones]))
    scene = bpy.context.scene
    out = np.empty((len(frames), len(names), 3))
    for i, f in enumerate(frames):
        scene.frame_set(f)
        world = np.array(obj.matrix_world)
        heads = np.array([np.array(obj.pose.bones[n].head) for n in names])
        out[i] = heads @ world[:3, :3].T + world[:3, 3]
    return out
