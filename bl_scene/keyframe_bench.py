"""How fast a motion becomes keyframes: the bulk writer against one ``keyframe_insert`` a key."""

from __future__ import annotations

import statistics
import time

import bpy
import numpy as np

from ..mee_addon.motion import Motion
from .action import write_motion
from .armature import bone_rest_quats, build_armature, engine_to_bone_quats


def _clear() -> None:
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    for action in list(bpy.data.actions):
        bpy.data.actions.remove(action)
    for arm in list(bpy.data.armatures):
        bpy.data.armatures.remove(arm)


def _insert_one_by_one(obj: bpy.types.Object, motion: Motion) -> None:
    """What a naive add-on does: set each bone, key it, frame after frame."""
    names = motion.skeleton.names
    quats = engine_to_bone_quats(motion.local_rotations, bone_rest_quats(obj, names))
    root = obj.pose.bones[names[0]]
    rest_root = np.array(obj.data.bones[names[0]].matrix_local)
    location = (motion.root_translation - rest_root[:3, 3]) @ rest_root[:3, :3]
    bones = [obj.pose.bones[n] for n in names]
    for f in range(motion.num_frames):
        for j, bone in enumerate(bones):
            bone.rotation_quaternion = quats[f, j]
            bone.keyframe_insert("rotation_quaternion", frame=f + 1, group=bone.name)
        root.location = location[f]
        root.keyframe_insert("location", frame=f + 1, group=root.name)


def _timed(fn, motion: Motion) -> float:
    _clear()
    obj = build_armature(motion.skeleton, "MEE_Bench")
    start = time.perf_counter()
    fn(obj, motion)
    return time.perf_counter() - start


def measure(motion: Motion, repeat: int = 5, naive_repeat: int = 1) -> dict:
    bulk = [_timed(write_motion, motion) for _ in range(repeat)]
    naive = [_timed(_insert_one_by_one, motion) for _ in range(naive_repeat)]
    _clear()
    bulk_s, naive_s = statistics.median(bulk), statistics.median(naive)
    return {
        "frames": motion.num_frames,
        "bones": motion.skeleton.num_joints,
        "bulk_s": round(bulk_s, 4),
        "keyframe_insert_s": round(naive_s, 3),
        "speedup": round(naive_s / bulk_s, 1),
        "runs": {"bulk": repeat, "keyframe_insert": naive_repeat},
    }
