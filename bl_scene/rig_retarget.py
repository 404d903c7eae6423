"""The performer's motion baked into the user's own character rig, as that rig's own action.

The engine works out the rotations (``mee_addon.retarget_rig``); here the rig's rest pose is
read, the performer's motion is taken as Blender shows it (edits included) and put into the
rig's armature space (a Mixamo rig imported from FBX is often turned and scaled), and the
result is keyed on every frame. The bone map used is kept on the rig, so the next retarget
onto it needs no choosing.
"""

from __future__ import annotations

import json
from collections.abc import Generator

import bpy
import numpy as np
from mathutils import Matrix

from ..mee_addon import rotations as rot
from ..mee_addon.motion import Motion
from ..mee_addon.retarget_rig import BONE_MAPS, CONTROLS, RigRest, detect_bone_map, mapped_poses, retarget_to_rig
from ..mee_addon.skeleton import SMPL_JOINTS, SMPL_PARENTS, Skeleton
from .action import write_curves
from .armature_motion import armature_motion

#: Custom property on a target rig: the bone map (JSON, engine joint -> bone) last used on it.
BONE_MAP_PROP = "mee_bone_map"


class RigRemoved(Exception):
    """The rig being baked frame by frame was deleted in the meantime (the interface stays live during a bake)."""


def is_removed(obj: bpy.types.ID) -> bool:
    """Whether a Blender object this code holds has been deleted since (its Python wrapper then refuses every access)."""
    try:
        obj.as_pointer()
    except ReferenceError:
        return True
    return False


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
                       "name its bones with Edit Bone Map (the MEE tab, or Object > MEE Mocap)")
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
    steps = retarget_steps(source, target, preset)
    while True:
        try:
            next(steps)
        except StopIteration as done:
            return done.value


def retarget_steps(source: bpy.types.Object, target: bpy.types.Object, preset: str | None = None
                   ) -> Generator[float, None, bpy.types.Action]:
    """``retarget_onto`` a frame at a time, for an operator that keeps Blender responsive: yields
    the fraction baked and returns the action. A control rig is posed frame by frame, seconds
    for a long take; closing the steps early leaves the rig as it was."""
    bone_map = bone_map_for(target, preset)
    motion = _in_target_space(armature_motion(source), source, target)
    rig = rig_rest(target)
    if any(pb.constraints for pb in target.pose.bones):
        curves = yield from _through_constraints(target, motion, rig, bone_map)
    else:
        curves = _from_rest(target, motion, rig, bone_map)
    action = write_curves(target, f"{target.name}_MEE", curves, bpy.context.scene.frame_start)
    target[BONE_MAP_PROP] = json.dumps(bone_map)
    return action


def _quaternion_curves(name: str, quats_xyzw: np.ndarray) -> list:
    wxyz = rot.quat_continuous(quats_xyzw)[:, [3, 0, 1, 2]]
    return [(f'pose.bones["{name}"].rotation_quaternion', k, name, wxyz[:, k]) for k in range(4)]


def _from_rest(target: bpy.types.Object, motion: Motion, rig: RigRest, bone_map: dict[str, str]) -> list:
    """The curves of a rig whose bones follow their parents alone, worked out from its rest pose."""
    quats, location, _scale = retarget_to_rig(motion, rig, bone_map)
    curves = []
    for name in bone_map.values():
        target.pose.bones[name].rotation_mode = "QUATERNION"
        curves += _quaternion_curves(name, quats[:, rig.names.index(name)])
    root = rig.names[rig.parents.index(-1)]
    return curves + [(f'pose.bones["{root}"].location', k, root, location[:, k]) for k in range(3)]


def _waves(target: bpy.types.Object, joint_of: dict[str, str]) -> list[list[str]]:
    """The controls in the order Blender can pose them, as few evaluations as that allows:
    each after every control it hangs from (``PoseBone.matrix`` needs its parent evaluated) and
    after the controls of its joint's ancestors (a control rig links many of its controls
    through constraints, not parents: Rigify's arm follows the shoulder so)."""
    skeleton_ancestors = {}
    for joint in set(joint_of.values()):
        chain, p = set(), SMPL_PARENTS[SMPL_JOINTS.index(joint)]
        while p >= 0:
            chain.add(SMPL_JOINTS[p])
            p = SMPL_PARENTS[p]
        skeleton_ancestors[joint] = chain
    hangs_from = {c: {b.name for b in target.data.bones[c].parent_recursive if b.name in joint_of} for c in joint_of}
    # The rig's parents win where the two disagree: Rigify's lower spine hangs from the spine above it.
    after = {c: hangs_from[c] | {o for o, j in joint_of.items() if j in skeleton_ancestors[joint_of[c]] and c not in hangs_from[o]}
             for c in joint_of}
    wave: dict[str, int] = {}

    def wave_of(control: str) -> int:
        if control not in wave:
            wave[control] = 1 + max((wave_of(a) for a in after[control]), default=-1)
        return wave[control]

    for control in joint_of:
        wave_of(control)
    return [[c for c in joint_of if wave[c] == w] for w in range(max(wave.values()) + 1)]


def _through_constraints(target: bpy.types.Object, motion: Motion, rig: RigRest, bone_map: dict[str, str]
                         ) -> Generator[float, None, list]:
    """The curves of a control rig (Rigify): its controls follow their parents through
    constraints, so the rest pose cannot say where a parent ends up. Frame by frame, each wave
    of controls is set to its bone's pose (``PoseBone.matrix`` allows for the parent as Blender
    last evaluated it) and the rig evaluated before the next. IK/FK switches go to FK, keyed.
    Yields the fraction of frames done; closed early, it puts the rig's pose and action back."""
    poses = mapped_poses(motion, rig, bone_map)
    kept = _RigPose(target)
    if target.animation_data is not None:
        target.animation_data.action = None  # an action would pose the rig at each evaluation
    switches = [pb.name for pb in target.pose.bones if "IK_FK" in pb]
    for name in switches:
        target.pose.bones[name]["IK_FK"] = 1.0
    for pb in target.pose.bones:
        pb.location, pb.rotation_quaternion, pb.rotation_euler = (0, 0, 0), (1, 0, 0, 0), (0, 0, 0)
    joint_of = {control: joint for joint, bone in bone_map.items() for control in CONTROLS.get(bone, (bone,))}
    # A control's rest pose in its mapped bone's frame: the two move as one.
    offset = {c: np.linalg.inv(rig.rest[rig.names.index(bone_map[j])]) @ rig.rest[rig.names.index(c)]
              for c, j in joint_of.items()}
    for control in joint_of:
        target.pose.bones[control].rotation_mode = "QUATERNION"
    waves = _waves(target, joint_of)
    frames = motion.num_frames
    quats = {c: np.empty((frames, 4)) for c in joint_of}
    locations = {c: np.empty((frames, 3)) for c in joint_of}
    name = target.name
    try:
        for t in range(frames):
            for wave in waves:
                for control in wave:
                    target.pose.bones[control].matrix = Matrix((poses[joint_of[control]][t] @ offset[control]).tolist())
                bpy.context.view_layer.update()
            for control in joint_of:
                pb = target.pose.bones[control]
                w, x, y, z = pb.rotation_quaternion
                quats[control][t], locations[control][t] = (x, y, z, w), pb.location
            yield (t + 1) / frames
            if is_removed(target):
                raise RigRemoved(f"The rig {name} was deleted while it was being retargeted (after frame {t + 1} of "
                                 f"{frames}): nothing was written; undo the deletion or pick another rig, then retarget again")
    except GeneratorExit:
        if not is_removed(target):
            kept.restore()
        raise
    curves = []
    for control in joint_of:
        curves += _quaternion_curves(control, quats[control])
        if np.abs(locations[control]).max() > 1e-6:
            curves += [(f'pose.bones["{control}"].location', k, control, locations[control][:, k]) for k in range(3)]
    return curves + [(f'pose.bones["{name}"]["IK_FK"]', 0, name, np.ones(frames)) for name in switches]


class _RigPose:
    """A rig's action, pose and IK/FK switches as they were, to put back when a bake is cancelled."""

    def __init__(self, target: bpy.types.Object) -> None:
        self.target = target
        self.action = target.animation_data.action if target.animation_data else None
        self.bones = {pb.name: (pb.rotation_mode, pb.location.copy(), pb.rotation_quaternion.copy(), pb.rotation_euler.copy(),
                                pb.get("IK_FK")) for pb in target.pose.bones}

    def restore(self) -> None:
        if self.target.animation_data is not None:
            self.target.animation_data.action = self.action
        for name, (mode, location, quaternion, euler, switch) in self.bones.items():
            pb = self.target.pose.bones[name]
            pb.rotation_mode, pb.location, pb.rotation_quaternion, pb.rotation_euler = mode, location, quaternion, euler
            if switch is not None:
                pb["IK_FK"] = switch
        bpy.context.view_layer.update()
