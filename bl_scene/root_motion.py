"""Where a performer's travel goes in an exported file, without touching the animator's rig.

Game engines want one of three things: the travel on the hips as captured, no travel at all
(an animation played in place, the engine moving the character), or the travel on a separate
``root`` bone at the floor, from which Unreal extracts root motion. Re-rooting changes bones
and keys, so it happens on a throwaway copy of the armature that takes the original's name
for the export and is deleted afterwards, whatever the exporter did.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import bpy
import numpy as np
from mathutils import Vector

from .action import curve_for, set_keys

ROOT_BONE = "root"
#: The root bone's length, metres: long enough to pick in the viewport, along +Y so its rest frame is the armature's.
ROOT_BONE_LENGTH = 0.25


@contextmanager
def export_copy(armature: bpy.types.Object) -> Iterator[tuple[bpy.types.Object, list[bpy.types.Object]]]:
    """The armature and its children copied (the copy under the original's name), removed on exit."""
    name = armature.name
    scene = bpy.context.scene
    rig = armature.copy()
    rig.data = armature.data.copy()
    action = armature.animation_data.action if armature.animation_data else None
    if action is not None:
        rig.animation_data.action = action.copy()
        if hasattr(rig.animation_data, "action_slot") and rig.animation_data.action_slot is None:
            rig.animation_data.action_slot = rig.animation_data.action.slots[0]
    scene.collection.objects.link(rig)
    children = []
    for child in armature.children:
        twin = child.copy()
        twin.parent = rig
        for modifier in twin.modifiers:
            if modifier.type == "ARMATURE" and modifier.object == armature:
                modifier.object = rig
        scene.collection.objects.link(twin)
        children.append(twin)
    armature.name = f"{name}.mee-export-original"
    rig.name = name
    try:
        yield rig, children
    finally:
        copied_action = rig.animation_data.action if rig.animation_data else None
        data = rig.data
        for obj in (*children, rig):
            bpy.data.objects.remove(obj)
        bpy.data.armatures.remove(data)
        if copied_action is not None and copied_action is not action:
            bpy.data.actions.remove(copied_action)
        armature.name = name


def move_travel(rig: bpy.types.Object, mode: str) -> None:
    """Move the top bone's horizontal travel: ``in_place`` removes it (the first frame stays
    where it was), ``root_bone`` puts it on a new ``root`` bone at the floor, parent of the
    top bone. Keys are baked on every frame of the scene's range."""
    top = next(b for b in rig.data.bones if b.parent is None)
    scene = bpy.context.scene
    frames = np.arange(scene.frame_start, scene.frame_end + 1, dtype=np.float64)
    path = f'pose.bones["{top.name}"].location'
    curves = [curve_for(rig, path, k, top.name) for k in range(3)]
    location = np.array([[c.evaluate(f) for c in curves] for f in frames])
    rest = np.array(top.matrix_local)
    hips = rest[:3, 3] + location @ rest[:3, :3].T  # armature space: the bone's location is in its rest frame
    travel = hips * [1.0, 1.0, 0.0]
    if mode == "in_place":
        shift = travel - travel[0]
    elif mode == "root_bone":
        shift = travel
        _add_root_bone(rig, top.name)
        for k, fcurve in enumerate(curve_for(rig, f'pose.bones["{ROOT_BONE}"].location', i, ROOT_BONE) for i in range(3)):
            set_keys(fcurve, frames, travel[:, k])
    else:
        raise ValueError(f"unknown root motion '{mode}'")
    for k, fcurve in enumerate(curves):
        fcurve.keyframe_points.clear()
        set_keys(fcurve, frames, (location - shift @ rest[:3, :3])[:, k])


def _add_root_bone(rig: bpy.types.Object, top: str) -> None:
    view_layer = bpy.context.view_layer
    for obj in view_layer.objects:
        obj.select_set(obj == rig)
    view_layer.objects.active = rig
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        root = rig.data.edit_bones.new(ROOT_BONE)
        root.head, root.tail, root.roll = Vector((0.0, 0.0, 0.0)), Vector((0.0, ROOT_BONE_LENGTH, 0.0)), 0.0
        rig.data.edit_bones[top].parent = root
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
    rig.pose.bones[ROOT_BONE].rotation_mode = "QUATERNION"
