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
from mee_addon.retarget_rig import MIXAMO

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
