"""Export presets for Unity, Unreal and Maya, root motion and BVH export, each file read back."""

import bpy
import numpy as np
import pytest
from conftest import DEMO_BVH

from mee_addon.bvh import read_bvh
from mee_addon.errors import OutputError
from mee_addon.export_presets import PRESETS
from mee_addon.retarget import retarget

FBX_UP_AXIS = {"X": 0, "Y": 1, "Z": 2}
FRAMES = [1, 40, 81, 120]


@pytest.fixture(scope="module")
def motion():
    return retarget(read_bvh(DEMO_BVH))


@pytest.fixture()
def performer(blender, motion):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    return blender("performer").add_performer(motion, name="Walker")


def _fbx_header(path):
    """GlobalSettings and each model's (class, properties) from Blender's own FBX parser."""
    from io_scene_fbx import parse_fbx

    def props(element):
        block = next((e for e in element.elems if e.id == b"Properties70"), None)
        return {p.props[0].decode(): p.props[4:] for p in (block.elems if block else [])}

    root, _version = parse_fbx.parse(str(path))
    settings = props(next(e for e in root.elems if e.id == b"GlobalSettings"))
    objects = next(e for e in root.elems if e.id == b"Objects")
    models = {m.props[1].split(b"\x00")[0].decode(): (m.props[2].decode(), props(m)) for m in objects.elems if m.id == b"Model"}
    return settings, models


def _reimported_armature(path, fmt):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.scene.render.fps = 30
    {"fbx": bpy.ops.import_scene.fbx, "glb": bpy.ops.import_scene.gltf}[fmt](filepath=str(path))
    return next(o for o in bpy.data.objects if o.type == "ARMATURE")


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_fbx_presets_declare_axes_and_unit_and_keep_the_pose(blender, performer, motion, tmp_path, name):
    preset = PRESETS[name]
    path = blender("export").export_performer(performer, tmp_path / "walk.fbx", preset=name)
    settings, models = _fbx_header(path)
    assert settings["UpAxis"] == [FBX_UP_AXIS[preset.up]]
    assert settings["UnitScaleFactor"] == [100.0]  # metres, declared: every tool converts on import
    assert models["Walker"][1].get("Lcl Scaling") in (None, [1.0, 1.0, 1.0])  # no 100x on the armature
    leaves = [n for n in models if n.endswith("_end")]
    assert bool(leaves) == preset.leaf_bones
    assert ("root" in models) == (preset.root_motion == "root_bone")
    # The user's rig is as it was: no root bone, no copies, one action.
    assert "root" not in performer.data.bones and performer.name == "Walker"
    assert len(bpy.data.armatures) == 1 and len(bpy.data.actions) == 1
    armature = _reimported_armature(path, "fbx")
    got = blender("armature").joint_positions(armature, [f + 1 for f in FRAMES], motion.skeleton.names)
    assert np.abs(got - motion.joint_positions()[[f - 1 for f in FRAMES]]).max() < 0.01


def test_unreal_root_bone_carries_the_travel_on_the_floor(blender, performer, motion, tmp_path):
    path = blender("export").export_performer(performer, tmp_path / "walk.fbx", preset="unreal")
    armature = _reimported_armature(path, "fbx")
    assert armature.data.bones["pelvis"].parent.name == "root"
    root = blender("armature").joint_positions(armature, [f + 1 for f in FRAMES], ("root",))[:, 0]
    pelvis = motion.joint_positions()[[f - 1 for f in FRAMES], 0]
    assert np.abs(root[:, :2] - pelvis[:, :2]).max() < 0.01 and np.abs(root[:, 2]).max() < 1e-3
    assert np.linalg.norm(pelvis[-1, :2] - pelvis[0, :2]) > 0.5  # the clip does travel


def test_in_place_keeps_the_pose_and_the_first_position(blender, performer, motion, tmp_path):
    path = blender("export").export_performer(performer, tmp_path / "walk.glb", root_motion="in_place")
    armature = _reimported_armature(path, "glb")
    got = blender("armature").joint_positions(armature, FRAMES, motion.skeleton.names)
    truth = motion.joint_positions()[[f - 1 for f in FRAMES]]
    assert np.abs(got[:, 0, :2] - truth[0, 0, :2]).max() < 0.01  # the hips stay over the first frame's spot
    assert np.abs(got[:, 0, 2] - truth[:, 0, 2]).max() < 0.01  # and keep their height
    assert np.abs((got - got[:, :1]) - (truth - truth[:, :1])).max() < 0.01  # the pose itself is untouched


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_usd_presets_set_the_stage_axis_and_unit(blender, performer, motion, tmp_path, name):
    from pxr import Usd, UsdGeom, UsdSkel

    preset = PRESETS[name]
    export = blender("export")
    if preset.centimetres and not export.usd_converts_units():  # Blender 4.2: metres only, said before writing
        with pytest.raises(OutputError, match=f"{preset.label} preset: this Blender's USD exporter writes metres only"):
            export.export_performer(performer, tmp_path / "walk.usd", preset=name)
        assert not (tmp_path / "walk.usd").exists()
        return
    path = export.export_performer(performer, tmp_path / "walk.usd", preset=name)
    stage = Usd.Stage.Open(str(path))
    metres_per_unit = 0.01 if preset.centimetres else 1.0
    assert UsdGeom.GetStageUpAxis(stage) == preset.up and UsdGeom.GetStageMetersPerUnit(stage) == metres_per_unit
    skel_root = UsdSkel.Root(next(p for p in stage.Traverse() if p.IsA(UsdSkel.Root)))
    cache = UsdSkel.Cache()
    cache.Populate(skel_root, Usd.TraverseInstanceProxies())
    skeleton = UsdSkel.Skeleton(next(p for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton)))
    joints = [str(j).rsplit("/", 1)[-1] for j in skeleton.GetJointsAttr().Get()]
    head = joints.index("head")
    to_world = np.array(UsdGeom.Xformable(skel_root.GetPrim()).ComputeLocalToWorldTransform(Usd.TimeCode(81)))
    local = np.array(cache.GetSkelQuery(skeleton).ComputeJointSkelTransforms(Usd.TimeCode(81))[head].ExtractTranslation())
    world = (np.append(local, 1.0) @ to_world)[:3] * metres_per_unit
    up = "XYZ".index(preset.up)
    assert abs(world[up] - motion.joint_positions()[80, motion.skeleton.index("head"), 2]) < 0.01


def test_bvh_export_is_what_blender_shows_edits_included(blender, performer, motion, tmp_path):
    elbow = performer.pose.bones["left_elbow"]
    bpy.context.scene.frame_set(40)
    elbow.rotation_quaternion = (0.7071, 0.7071, 0.0, 0.0)  # an animator's new key on frame 40
    elbow.keyframe_insert("rotation_quaternion", frame=40)
    shown = blender("armature").joint_positions(performer, [1, 40, 120], motion.skeleton.names)
    path = blender("export").export_performer(performer, tmp_path / "walk.bvh")
    clip = read_bvh(path)
    assert clip.fps == pytest.approx(30.0) and clip.num_frames == motion.num_frames
    order = [clip.names.index(n) for n in motion.skeleton.names]
    written = clip.global_transforms()[0][[0, 39, 119]][:, order]  # metres, Z up, as the file's Y-up cm reads
    assert np.abs(written - shown).max() < 1e-3
    wrist = motion.skeleton.index("left_wrist")
    assert np.linalg.norm(written[1, wrist] - motion.joint_positions()[39, wrist]) > 0.05  # the edit is in the file


def test_the_export_operator_applies_the_preset_and_the_root_motion(extension, blender, performer, tmp_path):
    bpy.context.view_layer.objects.active = performer
    target = tmp_path / "walk.fbx"
    done = bpy.ops.mee.export_performer(filepath=str(target), file_format="fbx", preset="unreal", root_motion="pelvis")
    assert done == {"FINISHED"}
    settings, models = _fbx_header(target)
    assert settings["UpAxis"] == [FBX_UP_AXIS["Z"]] and "root" not in models  # the preset's axes, the travel overridden
    centimetres = blender("export").usd_converts_units()  # Blender 4.2 writes USD in metres only
    preset = "maya" if centimetres else "unity"
    done = bpy.ops.mee.export_performer(filepath=str(tmp_path / "walk.usd"), file_format="usd", preset=preset)
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(tmp_path / "walk.usd"))
    assert done == {"FINISHED"} and UsdGeom.GetStageUpAxis(stage) == "Y"  # Blender's own is Z
    assert UsdGeom.GetStageMetersPerUnit(stage) == (0.01 if centimetres else 1.0)


def test_cli_export_takes_a_preset(tmp_path):
    import json
    import subprocess
    import sys

    from conftest import ROOT

    out = tmp_path / "walk.fbx"
    done = subprocess.run([sys.executable, "-m", "mee_addon", "export", str(DEMO_BVH), "--format", "fbx", "--out", str(out),
                           "--preset", "unreal", "--json"], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout.strip().splitlines()[-1])["preset"] == "unreal"
    settings, models = _fbx_header(out)
    assert settings["UpAxis"] == [2] and "root" in models
    refused = subprocess.run([sys.executable, "-m", "mee_addon", "export", str(DEMO_BVH), "--format", "fbx", "--out", str(out),
                              "--preset", "godot"], cwd=ROOT, capture_output=True, text=True)
    assert refused.returncode == 2 and "invalid choice: 'godot'" in refused.stderr and "Traceback" not in refused.stderr
