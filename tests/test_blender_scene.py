"""The performer in real Blender (the bpy module): armature, keys, body mesh and exports."""

import json
import os
import shutil
import subprocess
import sys

import bpy
import numpy as np
import pytest
from conftest import DEMO_BVH, ROOT

from mee_addon.errors import OutputError
from mee_addon.retarget import retarget

SAMPLE_FRAMES = [1, 2, 40, 81, 120, 165]
NODE_MODULES = os.environ.get("MEE_NODE_MODULES", os.path.expanduser("~/.cache/mee-node/node_modules"))


@pytest.fixture(scope="module")
def motion(demo_clip):
    return retarget(demo_clip)


@pytest.fixture()
def performer(blender, motion):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    return blender("performer").add_performer(motion)


@pytest.fixture(scope="module")
def exported(blender, motion, tmp_path_factory):
    """The demo performer exported once in every format."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    obj = blender("performer").add_performer(motion)
    folder = tmp_path_factory.mktemp("exports")
    return {fmt: blender("export").export_performer(obj, folder / f"demo.{fmt}") for fmt in ("fbx", "glb", "usd")}


def _engine_positions(motion, frames, frame_start=1):
    return motion.joint_positions()[[f - frame_start for f in frames]]


def test_posed_joints_match_engine_forward_kinematics_within_1mm(blender, performer, motion):
    frames = list(range(1, motion.num_frames + 1))
    got = blender("armature").joint_positions(performer, frames)
    assert np.abs(got - _engine_positions(motion, frames)).max() < 1e-3


def _action_apis():
    from mee_addon.extension import blender_layer

    return blender_layer("action").available_action_apis()


def test_this_blender_has_the_action_api_we_expect():
    version = bpy.app.version[:2]
    expected = ["slotted", "layered"] if version >= (5, 0) else ["layered"] if version >= (4, 4) else ["legacy"]
    assert _action_apis() == expected


@pytest.mark.parametrize("api", _action_apis())
def test_each_action_api_gives_the_same_pose(blender, motion, api):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    obj = blender("armature").build_armature(motion.skeleton)
    blender("action").write_motion(obj, motion, api=api)
    got = blender("armature").joint_positions(obj, SAMPLE_FRAMES)
    assert np.abs(got - _engine_positions(motion, SAMPLE_FRAMES)).max() < 1e-3


def test_one_action_with_a_key_on_every_frame_and_scene_timing(performer, motion):
    scene = bpy.context.scene
    assert (scene.frame_start, scene.frame_end) == (1, motion.num_frames)
    assert scene.render.fps / scene.render.fps_base == pytest.approx(30.0)
    action = performer.animation_data.action
    assert len(bpy.data.actions) == 1
    if hasattr(action, "layers") and action.layers:
        fcurves = action.layers[0].strips[0].channelbag(action.slots[0]).fcurves
    else:
        fcurves = action.fcurves
    assert len(fcurves) == 24 * 4 + 3
    assert {len(fc.keyframe_points) for fc in fcurves} == {motion.num_frames}


def test_bone_rolls_point_z_forward_or_up(performer):
    bones = performer.data.bones
    def z_axis(name):
        return np.array(bones[name].matrix_local)[:3, 2]
    for name in ("left_knee", "spine2", "left_elbow", "right_shoulder", "head"):
        assert z_axis(name) @ [0, -1, 0] > 0.9, name
    assert z_axis("left_ankle") @ [0, 0, 1] > 0.9
    assert bones["left_elbow"].parent.name == "left_shoulder"


def test_body_mesh_follows_the_bones(blender, performer, motion):
    body = next(o for o in bpy.data.objects if o.type == "MESH")
    assert body.parent == performer and len(body.vertex_groups) == 24
    assert body.modifiers[0].type == "ARMATURE" and body.modifiers[0].object == performer
    group = body.vertex_groups["left_wrist"].index
    indices = [v.index for v in body.data.vertices if any(g.group == group for g in v.groups)]
    bpy.context.scene.frame_set(81)
    evaluated = body.evaluated_get(bpy.context.evaluated_depsgraph_get()).to_mesh()
    centre = np.mean([np.array(evaluated.vertices[i].co) for i in indices], axis=0)
    wrist = motion.joint_positions()[80, motion.skeleton.index("left_wrist")]
    hand = motion.joint_positions()[80, motion.skeleton.index("left_hand")]
    assert np.linalg.norm(centre - (wrist + hand) / 2) < 0.03


def _reimport(path, fmt):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.scene.render.fps = 30
    {"fbx": bpy.ops.import_scene.fbx, "glb": bpy.ops.import_scene.gltf, "usd": bpy.ops.wm.usd_import}[fmt](filepath=str(path))
    body = next(o for o in bpy.data.objects if o.name.endswith("_Body"))
    deform = next(m for m in body.modifiers if m.type == "ARMATURE")
    return deform.object


# Blender's FBX importer puts FBX time t at frame t*fps + 1, so a key exported from frame
# f comes back on frame f + 1; the other two importers keep the frame.
IMPORT_FRAME_SHIFT = {"fbx": 1, "glb": 0, "usd": 0}


@pytest.mark.parametrize("fmt", ["fbx", "glb", "usd"])
def test_reimported_exports_keep_joint_positions_within_1cm(blender, exported, motion, fmt):
    armature = _reimport(exported[fmt], fmt)
    shift = IMPORT_FRAME_SHIFT[fmt]
    frames = [f for f in SAMPLE_FRAMES if f + shift <= motion.num_frames]
    got = blender("armature").joint_positions(armature, [f + shift for f in frames], motion.skeleton.names)
    assert np.abs(got - _engine_positions(motion, frames)).max() < 0.01


def test_glb_passes_khronos_validator_with_no_errors(exported):
    node = shutil.which("node")
    assert node, "node is needed for the glTF validator (make setup installs the validator with npm)"
    assert os.path.isdir(os.path.join(NODE_MODULES, "gltf-validator")), "run make setup: gltf-validator is not installed"
    out = subprocess.run(
        [node, str(ROOT / "tests" / "tools" / "validate_gltf.js"), str(exported["glb"])],
        capture_output=True, text=True, env={**os.environ, "NODE_PATH": NODE_MODULES}, check=True,
    )
    report = json.loads(out.stdout)
    assert report["issues"]["numErrors"] == 0, report["issues"]["messages"]
    assert report["info"]["animationCount"] == 1 and report["info"]["hasSkins"]


def test_usd_has_the_skeleton_and_a_sample_per_frame(exported, motion):
    from pxr import Usd, UsdSkel

    stage = Usd.Stage.Open(str(exported["usd"]))
    assert stage.GetMetadata("upAxis") == "Z" and stage.GetMetadata("metersPerUnit") == 1.0
    assert stage.GetTimeCodesPerSecond() == pytest.approx(30.0)
    skel_prim = next(p for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton))
    joints = [str(j).rsplit("/", 1)[-1] for j in UsdSkel.Skeleton(skel_prim).GetJointsAttr().Get()]
    assert sorted(joints) == sorted(motion.skeleton.names)
    order = [joints.index(n) for n in motion.skeleton.names]
    anim = UsdSkel.Animation(next(p for p in stage.Traverse() if p.IsA(UsdSkel.Animation)))
    assert len(anim.GetRotationsAttr().GetTimeSamples()) == motion.num_frames
    cache = UsdSkel.Cache()
    root = UsdSkel.Root(next(p for p in stage.Traverse() if p.IsA(UsdSkel.Root)))
    cache.Populate(root, Usd.TraverseInstanceProxies())
    query = cache.GetSkelQuery(UsdSkel.Skeleton(skel_prim))
    for f in (1, 81, 165):
        xforms = query.ComputeJointSkelTransforms(Usd.TimeCode(f))
        got = np.array([x.ExtractTranslation() for x in xforms])[order]
        assert np.abs(got - motion.joint_positions()[f - 1]).max() < 0.01


def test_export_to_an_unwritable_place_is_refused_cleanly(blender, performer, tmp_path):
    blocker = tmp_path / "not_a_folder"
    blocker.write_text("a file where a folder should be")
    with pytest.raises(OutputError, match="cannot create folder"):
        blender("export").export_performer(performer, blocker / "out.fbx")
    with pytest.raises(OutputError, match="choose .fbx, .glb, .usd or .bvh"):
        blender("export").export_performer(performer, tmp_path / "out.obj")


def test_failed_export_keeps_the_previous_file_and_leaves_no_partial(blender, performer, tmp_path, monkeypatch):
    export = blender("export")
    target = export.export_performer(performer, tmp_path / "take.fbx")
    before = target.read_bytes()

    def exporter_dies_halfway(fmt, path, armature, preset):
        path.write_bytes(b"half an FBX")
        raise RuntimeError("disk full")

    monkeypatch.setattr(export, "_run_exporter", exporter_dies_halfway)
    with pytest.raises(OutputError, match="disk full"):
        export.export_performer(performer, target)
    assert target.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["take.fbx"]


def test_cli_export_writes_the_file_and_reports_errors_without_traceback(tmp_path):
    python = sys.executable
    out = tmp_path / "clip.glb"
    done = subprocess.run(
        [python, "-m", "mee_addon", "export", str(DEMO_BVH), "--format", "glb", "--out", str(out), "--json"],
        cwd=ROOT, capture_output=True, text=True,
    )
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout.strip().splitlines()[-1])["out"] == str(out)
    assert out.stat().st_size > 10_000
    bad = subprocess.run(
        [python, "-m", "mee_addon", "export", str(tmp_path / "missing.bvh"), "--format", "fbx", "--out", str(tmp_path / "x.fbx")],
        cwd=ROOT, capture_output=True, text=True,
    )
    assert bad.returncode == 2
    assert "missing.bvh" in bad.stderr and "Traceback" not in bad.stderr


def test_keyframe_benchmark_measures_both_ways_on_the_same_motion(blender):
    from mee_addon.data import looped_demo_motion

    motion = looped_demo_motion(2.0)
    assert motion.num_frames == 60
    # Played back and forth, the loop never jumps: neighbouring frames stay close.
    assert np.linalg.norm(np.diff(motion.root_translation, axis=0), axis=-1).max() < 0.1
    figures = blender("keyframe_bench").measure(motion, repeat=1)
    assert (figures["frames"], figures["bones"]) == (60, 24)
    assert figures["bulk_s"] > 0 and figures["keyframe_insert_s"] > 0
    assert figures["speedup"] == pytest.approx(figures["keyframe_insert_s"] / figures["bulk_s"], rel=0.05)
    assert len(bpy.data.objects) == 0  # it cleans up after itself
