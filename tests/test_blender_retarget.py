"""The performer retargeted onto a user's rig: a Mixamo-named character built here, in an A pose,
with its own rolls, proportions and an FBX import's turned and scaled object."""

import importlib
import json
import math

import bpy
import numpy as np
import pytest
from mathutils import Matrix, Vector

from mee_addon.retarget import retarget
from mee_addon.retarget_rig import MIXAMO, RIGIFY

SCALE = 1.15  # the character is taller than the performer
FRAMES = [1, 30, 81, 140]


def _a_pose(rest: np.ndarray, names: tuple[str, ...]) -> np.ndarray:
    """The arms turned 35 degrees down about each shoulder (forward is -Y)."""
    posed = rest.copy()
    for side, sign in (("left", 1.0), ("right", -1.0)):
        shoulder = rest[names.index(f"{side}_shoulder")]
        angle = math.radians(-35.0 * sign)
        turn = np.array(Matrix.Rotation(angle, 3, "Y"))
        for joint in ("elbow", "wrist", "hand"):
            j = names.index(f"{side}_{joint}")
            posed[j] = shoulder + turn @ (rest[j] - shoulder)
    return posed


def _mixamo_character(skeleton) -> bpy.types.Object:
    """A rig named as Mixamo names it, built from the engine's body scaled up, in an A pose,
    with random rolls and an end bone the map leaves out; its object turned and scaled as an
    FBX import from Mixamo is (90 degrees about X, 0.01)."""
    return _character(skeleton, {joint: f"mixamorig:{bone}" for joint, bone in MIXAMO.items()}, "mixamorig:HeadTop_End")


def _character(skeleton, bone_of: dict[str, str], end_bone: str) -> bpy.types.Object:
    """The character of ``_mixamo_character`` with the bone names ``bone_of`` (joint -> bone)."""
    names = skeleton.names
    rest = _a_pose(skeleton.rest_positions() * SCALE, names)
    data = bpy.data.armatures.new("Character")
    rig = bpy.data.objects.new("Character", data)
    bpy.context.scene.collection.objects.link(rig)
    rig.matrix_world = Matrix.Rotation(math.pi / 2, 4, "X") @ Matrix.Scale(0.01, 4)
    to_local = np.array(rig.matrix_world.inverted())
    local = rest @ to_local[:3, :3].T + to_local[:3, 3]
    bpy.context.view_layer.objects.active = rig
    bpy.ops.object.mode_set(mode="EDIT")
    rng = np.random.default_rng(4)
    bones = {}
    for j, joint in enumerate(names):
        if joint not in bone_of:
            continue
        bone = data.edit_bones.new(bone_of[joint])
        kids = [c for c in skeleton.children(j) if names[c] in bone_of]
        up = next((c for c in kids if not names[c].startswith(("left", "right"))), kids[0] if kids else None)
        bone.head = Vector(local[j])
        bone.tail = Vector(local[up]) if up is not None else Vector(local[j] + (local[j] - local[skeleton.parents[j]]) * 0.5)
        bone.roll = float(rng.uniform(-math.pi, math.pi))
        parent = skeleton.parents[j]
        while parent >= 0 and names[parent] not in bone_of:
            parent = skeleton.parents[parent]
        if parent >= 0:
            bone.parent = bones[names[parent]]
        bones[joint] = bone
    end = data.edit_bones.new(end_bone)
    end.head, end.tail, end.parent = bones["head"].tail, bones["head"].tail + Vector((0, 10, 0)), bones["head"]
    bpy.ops.object.mode_set(mode="OBJECT")
    return rig


@pytest.fixture()
def scene(blender, demo_clip):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    motion = retarget(demo_clip)
    performer = blender("performer").add_performer(motion, name="Walker")
    return motion, performer, _mixamo_character(motion.skeleton)


def _bone_heads(rig, frames, bones):
    scene = bpy.context.scene
    out = []
    for f in frames:
        scene.frame_set(f)
        world = rig.matrix_world
        out.append([np.array(world @ rig.pose.bones[b].head) for b in bones])
    return np.array(out)


def _worst_joint_error(motion, rig, bone_of: dict[str, str]) -> tuple[float, dict]:
    """The largest distance (m) over FRAMES between a mapped bone's head and its joint, scaled."""
    joints = [j for j in motion.skeleton.names if j in bone_of]
    got = _bone_heads(rig, FRAMES, [bone_of[j] for j in joints])
    truth = motion.joint_positions()[[f - 1 for f in FRAMES]][:, [motion.skeleton.index(j) for j in joints]] * SCALE
    error = np.linalg.norm(got - truth, axis=-1)
    return float(error.max()), dict(zip(joints, error.max(0).round(3), strict=True))


def test_mapped_joints_land_within_2cm_of_the_performers_scaled(blender, scene):
    motion, performer, rig = scene
    action = blender("rig_retarget").retarget_onto(performer, rig)
    assert rig.animation_data.action == action and action.name == "Character_MEE"
    worst, per_joint = _worst_joint_error(motion, rig, {joint: f"mixamorig:{bone}" for joint, bone in MIXAMO.items()})
    assert worst < 0.02, per_joint
    hips = motion.joint_positions()[[f - 1 for f in FRAMES], 0] * SCALE
    assert np.linalg.norm(hips[-1, :2] - hips[0, :2]) > 0.5  # the hips travel, and the rig with them
    assert json.loads(rig["mee_bone_map"])["left_wrist"] == "mixamorig:LeftHand"  # kept for the next time


def test_the_operator_retargets_onto_the_active_rig_and_names_a_rig_it_cannot_map(extension, scene):
    motion, performer, rig = scene
    for obj in bpy.context.view_layer.objects:
        obj.select_set(obj in (performer, rig))
    bpy.context.view_layer.objects.active = rig
    panel = importlib.import_module(f"{extension.__name__}.panels.take_panel")
    assert panel.delivery_lines(bpy.context.scene)[0][1] == "PLAY"  # the performer moves: Retarget is next
    assert bpy.ops.mee.retarget("INVOKE_DEFAULT") == {"FINISHED"}  # as a click does; no window here, so at once
    assert rig.animation_data.action.name == "Character_MEE"
    assert panel.delivery_lines(bpy.context.scene)[0] == ("Retarget: done onto Character", "CHECKMARK")
    stranger = bpy.data.objects.new("Robot", bpy.data.armatures.new("Robot"))
    bpy.context.scene.collection.objects.link(stranger)
    bpy.context.view_layer.objects.active = stranger
    bpy.ops.object.mode_set(mode="EDIT")
    stranger.data.edit_bones.new("torso").tail = Vector((0, 0, 1))
    bpy.ops.object.mode_set(mode="OBJECT")
    with pytest.raises(RuntimeError, match="has none of the bone names of the presets"):
        bpy.ops.mee.retarget()


#: Rigify's human metarig bone -> the performer's joints at its head and tail.
METARIG_FIT = {
    "spine": ("pelvis", "spine1"), "spine.001": ("spine1", "spine2"), "spine.002": ("spine2", "spine3"),
    "spine.003": ("spine3", "neck"), "spine.004": ("neck", "neck-head"), "spine.005": ("neck-head", "head"),
    "spine.006": ("head", "head-top"),
    **{f"{bone}.{side[0].upper()}": (f"{side}_{a}", f"{side}_{b}") for side in ("left", "right") for bone, a, b in (
        ("shoulder", "collar", "shoulder"), ("upper_arm", "shoulder", "elbow"), ("forearm", "elbow", "wrist"),
        ("hand", "wrist", "hand"), ("thigh", "hip", "knee"), ("shin", "knee", "ankle"), ("foot", "ankle", "foot"),
        ("toe", "foot", "toe-tip"))},
}


def _rigify_character(skeleton) -> bpy.types.Object:
    """A rig generated by Rigify (shipped with Blender) from its basic human metarig, the metarig
    first fitted to the performer's body scaled up, as a user fits it to their character."""
    import addon_utils

    addon_utils.enable("rigify", default_set=True)
    rest = skeleton.rest_positions() * SCALE
    at = {name: rest[i] for i, name in enumerate(skeleton.names)}
    at["neck-head"] = (at["neck"] + at["head"]) / 2
    at["head-top"] = at["head"] + np.array([0.0, 0.0, 0.2 * SCALE])
    for side in ("left", "right"):
        at[f"{side}_toe-tip"] = at[f"{side}_foot"] + np.array([0.0, -0.06 * SCALE, 0.0])
        # Rigify needs a bend to aim the IK poles: 2 cm, elbows back and knees forward.
        at[f"{side}_elbow"] = at[f"{side}_elbow"] + np.array([0.0, 0.02, 0.0])
        at[f"{side}_knee"] = at[f"{side}_knee"] + np.array([0.0, -0.02, 0.0])
    bpy.ops.object.armature_basic_human_metarig_add()
    metarig = bpy.context.active_object
    bpy.ops.object.mode_set(mode="EDIT")
    for bone in metarig.data.edit_bones:
        if bone.name in METARIG_FIT:
            head, tail = METARIG_FIT[bone.name]
            bone.head, bone.tail = Vector(at[head]), Vector(at[tail])
    bpy.ops.object.mode_set(mode="OBJECT")
    bpy.ops.pose.rigify_generate()
    rig = bpy.context.active_object
    rig.name = "Hero"
    return rig


def test_a_rigify_rig_is_driven_through_its_fk_controls_and_its_deform_bones_follow(extension, blender, demo_clip):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    motion = retarget(demo_clip)
    performer = blender("performer").add_performer(motion, name="Walker")
    rig = _rigify_character(motion.skeleton)
    for obj in bpy.context.view_layer.objects:
        obj.select_set(obj in (performer, rig))
    bpy.context.view_layer.objects.active = rig
    # From the interface the bake runs a frame per step; cancelled part-way, the rig is as it was.
    idle = bpy.data.actions.new("Idle")
    rig.animation_data_create().action = idle
    rig.pose.bones["hand_fk.L"].rotation_mode = "XYZ"
    rig.pose.bones["hand_fk.L"].rotation_euler = (0.3, 0.0, 0.0)
    switches = {pb.name: pb["IK_FK"] for pb in rig.pose.bones if "IK_FK" in pb}
    steps = blender("rig_retarget").retarget_steps(performer, rig)
    done = [next(steps) for _ in range(5)]
    assert done == pytest.approx([(k + 1) / motion.num_frames for k in range(5)])
    steps.close()
    assert rig.animation_data.action == idle and f"{rig.name}_MEE" not in bpy.data.actions
    assert rig.pose.bones["hand_fk.L"].rotation_mode == "XYZ" and rig.pose.bones["hand_fk.L"].rotation_euler[0] == pytest.approx(0.3)
    assert {name: rig.pose.bones[name]["IK_FK"] for name in switches} == switches
    assert bpy.ops.mee.retarget() == {"FINISHED"}
    action = rig.animation_data.action
    layered = hasattr(action, "layers") and action.layers
    fcurves = action.layers[0].strips[0].channelbag(action.slots[0]).fcurves if layered else action.fcurves
    keyed = {c.data_path.split('"')[1] for c in fcurves}
    assert {"torso", "upper_arm_fk.L", "thigh_fk.R", "spine_fk.002"} <= keyed and not any(n.startswith("DEF-") for n in keyed)
    assert rig.pose.bones["upper_arm_parent.L"]["IK_FK"] == 1.0  # FK, keyed
    joints = [j for j in motion.skeleton.names if j in RIGIFY]
    got = _bone_heads(rig, FRAMES, [RIGIFY[j].replace("ORG-", "DEF-") for j in joints])
    # The body is the performer's scaled; its travel is scaled by its legs, which the bends lengthen a little.
    legs = [rig.data.bones[f"DEF-{b}.L"].head_local for b in ("thigh", "shin", "foot")]
    rest = motion.skeleton.rest_positions()[[motion.skeleton.index(j) for j in ("left_hip", "left_knee", "left_ankle")]]
    travel_scale = sum((b - a).length for a, b in zip(legs, legs[1:], strict=False)) / np.linalg.norm(np.diff(rest, axis=0), axis=1).sum()
    positions = motion.joint_positions()[[f - 1 for f in FRAMES]][:, [motion.skeleton.index(j) for j in joints]]
    truth = (positions - positions[:, :1]) * SCALE + positions[:, :1] * travel_scale
    error = np.linalg.norm(got - truth, axis=-1)
    assert error.max() < 0.02, str(dict(zip(joints, error.max(0).round(3).tolist(), strict=True)))  # 3 mm measured
    assert json.loads(rig["mee_bone_map"])["left_wrist"] == "ORG-hand.L"
    # The interface stays live while it bakes: a rig deleted part-way is named, and nothing is written.
    module = blender("rig_retarget")
    steps = module.retarget_steps(performer, rig)
    next(steps), next(steps)
    actions = len(bpy.data.actions)
    bpy.data.objects.remove(rig)
    with pytest.raises(module.RigRemoved, match=rf"The rig Hero was deleted while .*after frame 2 of {motion.num_frames}\)"):
        next(steps)
    steps.close()
    assert len(bpy.data.actions) == actions


#: A studio's own naming (3ds Max's Biped): no preset knows it, so the map is made in the form.
BIPED = {"pelvis": "Bip01 Pelvis", "spine1": "Bip01 Spine", "spine2": "Bip01 Spine1", "spine3": "Bip01 Spine2",
         "neck": "Bip01 Neck", "head": "Bip01 Head", **{
             f"{side}_{joint}": f"Bip01 {side[0].upper()} {bone}" for side in ("left", "right") for joint, bone in (
                 ("collar", "Clavicle"), ("shoulder", "UpperArm"), ("elbow", "Forearm"), ("wrist", "Hand"),
                 ("hip", "Thigh"), ("knee", "Calf"), ("ankle", "Foot"), ("foot", "Toe0"))}}


def test_a_rig_with_its_own_bone_names_is_mapped_in_the_form_then_retargeted(extension, blender, demo_clip):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    motion = retarget(demo_clip)
    performer = blender("performer").add_performer(motion, name="Walker")
    rig = _character(motion.skeleton, BIPED, "Bip01 HeadNub")
    for obj in bpy.context.view_layer.objects:
        obj.select_set(obj in (performer, rig))
    bpy.context.view_layer.objects.active = rig
    form = importlib.import_module(f"{extension.__name__}.operators.bone_map")
    assert form.prefilled(rig) == {}  # the form opens empty: no preset has these names
    with pytest.raises(RuntimeError, match="has none of the bone names of the presets .*Edit Bone Map"):
        bpy.ops.mee.retarget()
    wrong = {joint: bone for joint, bone in {**BIPED, "right_wrist": BIPED["left_wrist"]}.items() if joint != "left_knee"}
    with pytest.raises(RuntimeError, match="'Bip01 L Hand' is given to Left Wrist and Right Wrist; name a bone for Left Knee"):
        bpy.ops.mee.edit_bone_map(**wrong)
    assert "mee_bone_map" not in rig  # nothing saved from a map that cannot work
    assert bpy.ops.mee.edit_bone_map(**BIPED) == {"FINISHED"}
    assert form.prefilled(rig) == BIPED  # kept on the rig: the form and Retarget start from it
    assert bpy.ops.mee.retarget() == {"FINISHED"}
    worst, per_joint = _worst_joint_error(motion, rig, BIPED)
    assert worst < 0.02, per_joint
