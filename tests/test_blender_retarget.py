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
        if joint not in MIXAMO:
            continue
        bone = data.edit_bones.new(f"mixamorig:{MIXAMO[joint]}")
        kids = [c for c in skeleton.children(j) if names[c] in MIXAMO]
        up = next((c for c in kids if not names[c].startswith(("left", "right"))), kids[0] if kids else None)
        bone.head = Vector(local[j])
        bone.tail = Vector(local[up]) if up is not None else Vector(local[j] + (local[j] - local[skeleton.parents[j]]) * 0.5)
        bone.roll = float(rng.uniform(-math.pi, math.pi))
        parent = skeleton.parents[j]
        while parent >= 0 and names[parent] not in MIXAMO:
            parent = skeleton.parents[parent]
        if parent >= 0:
            bone.parent = bones[names[parent]]
        bones[joint] = bone
    end = data.edit_bones.new("mixamorig:HeadTop_End")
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


def test_mapped_joints_land_within_2cm_of_the_performers_scaled(blender, scene):
    motion, performer, rig = scene
    action = blender("rig_retarget").retarget_onto(performer, rig)
    assert rig.animation_data.action == action and action.name == "Character_MEE"
    joints = [j for j in motion.skeleton.names if j in MIXAMO]
    got = _bone_heads(rig, FRAMES, [f"mixamorig:{MIXAMO[j]}" for j in joints])
    truth = motion.joint_positions()[[f - 1 for f in FRAMES]][:, [motion.skeleton.index(j) for j in joints]] * SCALE
    error = np.linalg.norm(got - truth, axis=-1)
    assert error.max() < 0.02, dict(zip(joints, error.max(0).round(3), strict=True))
    assert np.linalg.norm(truth[-1, 0, :2] - truth[0, 0, :2]) > 0.5  # the hips travel, and the rig with them
    assert json.loads(rig["mee_bone_map"])["left_wrist"] == "mixamorig:LeftHand"  # kept for the next time


def test_the_operator_retargets_onto_the_active_rig_and_names_a_rig_it_cannot_map(extension, scene):
    motion, performer, rig = scene
    for obj in bpy.context.view_layer.objects:
        obj.select_set(obj in (performer, rig))
    bpy.context.view_layer.objects.active = rig
    panel = importlib.import_module(f"{extension.__name__}.panels.take_panel")
    assert panel.delivery_lines(bpy.context.scene)[0][1] == "PLAY"  # the performer moves: Retarget is next
    assert bpy.ops.mee.retarget() == {"FINISHED"}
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
