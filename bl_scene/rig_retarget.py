"""The performer's motion baked into the user's own character rig, as that rig's own action.

The engine works out the rotations (``mee_addon.retarget_rig``); here the rig's rest pose is
read, the performer's motion is taken as Blender shows it (edits included) and put into the
rig's armature space (a Mixamo rig imported from FBX is often turned and scaled), and the
result is keyed on every frame. The bone map used is kept on the rig, so the next retarget
onto it needs no choosing.
"""

from __future__ import annotations

import json

import bpy
import numpy as np

from ..mee_addon import rotations as rot
from ..mee_addon.motion import Motion
from ..mee_addon.retarget_rig import BONE_MAPS, RigRest, detect_bone_map, retarget_to_rig
from ..mee_addon.skeleton import Skeleton
from .action import write_curves
from .armature_motion import armature_motion

#: Custom property on a target rig: the bone map (JSON, engine joint -> bone) last used on it.
BONE_MAP_PROP = "mee_bone_map"


def rig_rest(armature: bpy.types.Object) -> RigRest:
    """The rig's bones, parents first, with their armature-space rest matrices."""
    def depth(bone):
        return 0 if bone.parent is None else 1 + depth(bone.parent)

    bones = sorted(armature.data.bones, key=depth)
    names = tuple(b.name for b in bones)
    parents = tuple(names.index(b.parent.name) if b.parent else -1 for b in bones)
    return RigRest(names, parents, np.array([np.array(b.matrix_local) for b in bones]))


def bone_map_for(target: bpy.types.Object, preset: str | None = None) -> dict[str, str]:
    """The map a retarget onto ``target`` uses: the preset named, else the one saved on the rig,
    else the preset whose bone names the rig has. KeyError naming what to do when none fits."""
    names = [b.name for b in target.data.bones]
    if preset:
        if preset not in BONE_MAPS:
            raise KeyError(f"no bone map preset '{preset}': choose {', '.join(BONE_MAPS)}")
        return {j: b for j, b in BONE_MAPS[preset].items() if b in names}
    if BONE_MAP_PROP in target:
        return json.loads(target[BONE_MAP_PROP])
    found = detect_bone_map(names)
    if found is None:
        raise KeyError(f"'{target.name}' has none of the bone names of the presets ({', '.join(BONE_MAPS)}): "
                       f"save a bone map on it as the custom property '{BONE_MAP_PROP}'")
    return found[1]


def _in_target_space(motion: Motion, source: bpy.types.Object, target: bpy.types.Object) -> Motion:
    """The source armature's motion expressed in the target armature's space (turned, moved, scaled)."""
    change = np.array(target.matrix_world.inverted() @ source.matrix_world)
    scale = float(np.cbrt(abs(np.linalg.det(change[:3, :3]))))
    turn = change[:3, :3] / scale
    local = motion.local_rotations.copy()
    local[:, 0] = rot.quat_multiply(np.broadcast_to(rot.matrix_to_quat(turn), local[:, 0].shape), local[:, 0])
    offsets = motion.skeleton.offsets * scale
    offsets[0] = change[:3, :3] @ motion.skeleton.offsets[0] + change[:3, 3]
    root = motion.root_translation @ change[:3, :3].T + change[:3, 3]
    skeleton = Skeleton(motion.skeleton.names, motion.skeleton.parents, offsets)
    return Motion(skeleton, motion.fps, root, local)


def retarget_onto(source: bpy.types.Object, target: bpy.types.Object, preset: str | None = None) -> bpy.types.Action:
    """Bake the source performer's motion into a new action on ``target``; returns the action."""
    bone_map = bone_map_for(target, preset)
    motion = _in_target_space(armature_motion(source), source, target)
    rig = rig_rest(target)
    quats, location, _scale = retarget_to_rig(motion, rig, bone_map)
    mapped = [rig.names.index(b) for b in bone_map.values()]
    root = rig.names[rig.parents.index(-1)]
    curves = []
    for b in mapped:
        name = rig.names[b]
        target.pose.bones[name].rotation_mode = "QUATERNION"
        wxyz = rot.quat_continuous(quats[:, b])[:, [3, 0, 1, 2]]
        curves += [(f'pose.bones["{name}"].rotation_quaternion', k, name, wxyz[:, k]) for k in range(4)]
    curves += [(f'pose.bones["{root}"].location', k, root, location[:, k]) for k in range(3)]
    action = write_curves(target, f"{target.name}_MEE", curves, bpy.context.scene.frame_start)
    target[BONE_MAP_PROP] = json.dumps(bone_map)
    return action
