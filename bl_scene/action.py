"""Writing a ``Motion`` as one action, with the bulk keyframe API of each Blender generation.

Blender 4.4 moved F-curves into layered actions (layers, strips, channel bags) and 5.0
removed ``Action.fcurves``; one function per generation keeps the rest of the add-on
unaware of which Blender it runs in. Keys are written a whole curve at a time with
``foreach_set``: one ``keyframe_insert`` a key is a hundred times slower.
"""

from __future__ import annotations

import bpy
import numpy as np

from ..mee_addon.motion import Motion
from .armature import bone_rest_quats, engine_to_bone_quats


def _fcurves_slotted(obj, action):
    """Blender 5.0 and later: the action creates layer, strip, slot and group itself."""
    return lambda path, index, group: action.fcurve_ensure_for_datablock(obj, path, index=index, group_name=group)


def _fcurves_layered(obj, action):
    """Blender 4.4 and 4.5: layered actions, built by hand down to the channel bag."""
    slot = action.slots.new(id_type="OBJECT", name=obj.name)
    obj.animation_data.action_slot = slot
    strip = action.layers.new("Layer").strips.new(type="KEYFRAME")
    bag = strip.channelbag(slot, ensure=True)

    return lambda path, index, group: _grouped(bag, bag.fcurves.new(path, index=index), group)


def _grouped(bag, fcurve: bpy.types.FCurve, group: str) -> bpy.types.FCurve:
    """``fcurve`` in the channel bag's group ``group``, made if new: the Dope Sheet lists each
    bone's curves under it, as the other APIs' curves are."""
    fcurve.group = bag.groups.get(group) or bag.groups.new(group)
    return fcurve


def _fcurves_legacy(obj, action):
    """Blender 4.2 and 4.3: F-curves directly on the action."""
    return lambda path, index, group: action.fcurves.new(path, index=index, action_group=group)


ACTION_APIS = {"slotted": _fcurves_slotted, "layered": _fcurves_layered, "legacy": _fcurves_legacy}


def _ensures_grouped_fcurves() -> bool:
    """Whether ``Action.fcurve_ensure_for_datablock`` takes a group: 5.0's does; 4.5's, which
    has the function, does not, and takes the layered path instead."""
    ensure = bpy.types.Action.bl_rna.functions.get("fcurve_ensure_for_datablock")
    return ensure is not None and "group_name" in ensure.parameters.keys()


def available_action_apis() -> list[str]:
    """The action APIs this Blender has, newest first."""
    rna = bpy.types.Action.bl_rna
    has = {
        "slotted": _ensures_grouped_fcurves(),
        "layered": "layers" in rna.properties and "slots" in rna.properties,
        # 4.4 and 4.5 keep ``Action.fcurves`` for old scripts, but curves made through it leave
        # the object without a slot, so nothing moves: legacy is 4.2's and 4.3's only.
        "legacy": "fcurves" in rna.properties and "layers" not in rna.properties,
    }
    return [api for api in ACTION_APIS if has[api]]


def set_keys(fcurve: bpy.types.FCurve, frames: np.ndarray, values: np.ndarray) -> None:
    points = fcurve.keyframe_points
    points.add(len(frames))
    co = np.empty(2 * len(frames), dtype=np.float32)
    co[0::2] = frames
    co[1::2] = values
    points.foreach_set("co", co)
    # LINEAR between per-frame samples: Bezier handles would overshoot fast motion.
    points.foreach_set("interpolation", np.full(len(frames), 1, dtype=np.int32))
    fcurve.update()


def curve_for(obj: bpy.types.Object, path: str, index: int, group: str) -> bpy.types.FCurve:
    """The F-curve animating ``path[index]`` of ``obj`` in its action, made if it has none."""
    action = obj.animation_data.action
    if _ensures_grouped_fcurves():
        return action.fcurve_ensure_for_datablock(obj, path, index=index, group_name=group)
    if hasattr(action, "layers") and action.layers:
        bag = action.layers[0].strips[0].channelbag(obj.animation_data.action_slot, ensure=True)
        fcurves, new = bag.fcurves, lambda: _grouped(bag, bag.fcurves.new(path, index=index), group)
    else:
        fcurves, new = action.fcurves, lambda: action.fcurves.new(path, index=index, action_group=group)
    return fcurves.find(path, index=index) or new()


def set_scene_timing(scene: bpy.types.Scene, fps: float, frame_start: int, frames: int) -> None:
    """Scene rate (29.97 becomes 30 / 1.001) and range covering the motion."""
    rounded = max(1, round(fps))
    scene.render.fps = rounded
    scene.render.fps_base = rounded / fps
    scene.frame_start = frame_start
    scene.frame_end = frame_start + frames - 1


Curve = tuple[str, int, str, np.ndarray]  # data path, array index, group, one value a frame


def write_curves(
    obj: bpy.types.ID, name: str, curves: list[Curve], frame_start: int = 1, api: str | None = None
) -> bpy.types.Action:
    """One new action on ``obj`` holding ``curves``, a key on every frame from ``frame_start``.

    ``api`` forces one of ``ACTION_APIS`` (5.0 still runs the 4.4 one, so both are tested);
    by default the newest this Blender has.
    """
    obj.animation_data_create()
    action = bpy.data.actions.new(name)
    obj.animation_data.action = action
    new_fcurve = ACTION_APIS[api or available_action_apis()[0]](obj, action)
    for path, index, group, values in curves:
        frames = np.arange(frame_start, frame_start + len(values), dtype=np.float64)
        set_keys(new_fcurve(path, index, group), frames, values)
    return action


def write_motion(
    obj: bpy.types.Object, motion: Motion, name: str = "MEE_Motion", frame_start: int = 1, api: str | None = None,
    extra: list[Curve] = (),
) -> bpy.types.Action:
    """Key every joint's rotation and the root's location on every frame of ``motion``,
    plus any ``extra`` curves (foot contacts, say) in the same action."""
    names = motion.skeleton.names
    quats = engine_to_bone_quats(motion.local_rotations, bone_rest_quats(obj, names))
    rest_root = np.array(obj.data.bones[names[0]].matrix_local)
    # The root bone moves in its own rest frame, from its rest head.
    location = (motion.root_translation - rest_root[:3, 3]) @ rest_root[:3, :3]
    curves = [(f'pose.bones["{joint}"].rotation_quaternion', k, joint, quats[:, j, k]) for j, joint in enumerate(names) for k in range(4)]
    curves += [(f'pose.bones["{names[0]}"].location', k, names[0], location[:, k]) for k in range(3)]
    action = write_curves(obj, name, [*curves, *extra], frame_start, api)
    set_scene_timing(bpy.context.scene, motion.fps, frame_start, motion.num_frames)
    return action


def write_object_motion(obj: bpy.types.Object, location: np.ndarray, quat_xyzw: np.ndarray, name: str) -> bpy.types.Action:
    """Key an object's location (T, 3) and rotation (T, 4) on every frame, from frame 1."""
    obj.rotation_mode = "QUATERNION"
    wxyz = np.concatenate([quat_xyzw[:, 3:], quat_xyzw[:, :3]], axis=1)
    curves = [("location", k, "Object Transforms", location[:, k]) for k in range(3)]
    curves += [("rotation_quaternion", k, "Object Transforms", wxyz[:, k]) for k in range(4)]
    return write_curves(obj, name, curves)
