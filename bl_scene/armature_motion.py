"""An armature's animation read back as the engine's ``Motion``, as Blender evaluates it.

What an animator exports is what they see: keys they edited, constraints they added, NLA
strips they stacked. So the pose is sampled through the depsgraph frame by frame (each
bone's evaluated armature-space matrix), not read from the F-curves, and turned back into
world-aligned joint rotations, the inverse of ``armature.engine_to_bone_quats``.
"""

from __future__ import annotations

import bpy
import numpy as np

from ..mee_addon import rotations as rot
from ..mee_addon.motion import Motion
from ..mee_addon.skeleton import Skeleton
from .armature import JOINTS_PROP


def armature_motion(obj: bpy.types.Object) -> Motion:
    """The armature's motion over the scene's frame range, in the armature's space."""
    bones = obj.data.bones
    names = tuple(obj.get(JOINTS_PROP, [b.name for b in bones]))
    parents = tuple(names.index(bones[n].parent.name) if bones[n].parent else -1 for n in names)
    rest = np.array([np.array(bones[n].matrix_local) for n in names])
    heads = rest[:, :3, 3]
    offsets = np.array([heads[j] - (heads[p] if p >= 0 else 0.0) for j, p in enumerate(parents)])
    scene = bpy.context.scene
    frames = range(scene.frame_start, scene.frame_end + 1)
    world_rot = np.empty((len(frames), len(names), 3, 3))
    root = np.empty((len(frames), 3))
    current = scene.frame_current
    try:
        for i, frame in enumerate(frames):
            scene.frame_set(frame)
            posed = np.array([np.array(obj.pose.bones[n].matrix) for n in names])
            # A posed bone is its rest frame turned by the joint's world-aligned rotation.
            world_rot[i] = posed[:, :3, :3] @ np.swapaxes(rest[:, :3, :3], -1, -2)
            root[i] = posed[0, :3, 3]
    finally:
        scene.frame_set(current)
    local = world_rot.copy()
    for j, p in enumerate(parents):
        if p >= 0:
            local[:, j] = np.swapaxes(world_rot[:, p], -1, -2) @ world_rot[:, j]
    fps = scene.render.fps / scene.render.fps_base
    return Motion(Skeleton(names, parents, offsets), fps, root, rot.matrix_to_quat(local))
