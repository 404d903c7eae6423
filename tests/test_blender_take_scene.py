"""The head camera and point cloud in Blender agree with the engine's OpenCV cameras."""

import bpy
import numpy as np
import pytest
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector

from mee_addon import rotations as rot
from mee_addon.similarity import Similarity
from mee_addon.tracking.ply import write_ply


def _project_opencv(K, R_wc, p_wc, point):
    x = R_wc.T @ (point - p_wc)
    return (K @ x / x[2])[:2]


def test_blender_camera_sees_points_where_the_opencv_camera_does(blender, short_take):
    gt = short_take["gt"]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    w, h = (int(v) for v in gt["image_size"])
    K = gt["K"].copy()
    K[0, 2] += 7.0  # an off-centre principal point must survive the conversion too
    # The same trajectory in some SLAM frame, and the similarity that brings it back.
    R_slam = rot.quat_to_matrix(rot.axis_angle_to_quat(np.array([0.3, -0.2, 1.1])))
    scale, t = 2.5, np.array([1.0, -2.0, 0.5])
    R_wc_slam = R_slam.T @ gt["camera_R_wc"]
    p_slam = (gt["camera_p_wc"] - t) @ R_slam / scale
    cam = blender("take_scene").add_head_camera(R_wc_slam, p_slam, K, (w, h), to_world=Similarity(scale, R_slam, t))
    scene = bpy.context.scene
    point = gt["head_pos"][0] + np.array([0.4, -1.5, 0.2])
    for frame in (0, 400, len(gt["time_s"]) - 1):
        scene.frame_set(frame + 1)
        u, v = _project_opencv(K, gt["camera_R_wc"][frame], gt["camera_p_wc"][frame], point)
        ndc = world_to_camera_view(scene, cam, Vector(point))
        # Blender's view coordinates run from the bottom-left corner, OpenCV's from the top-left.
        assert abs(ndc.x * w - u) < 0.05 and abs((1 - ndc.y) * h - v) < 0.05


def test_point_cloud_lands_in_the_world(blender, tmp_path):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    xyz = np.random.default_rng(0).normal(size=(50, 3))
    write_ply(tmp_path / "points.ply", xyz, np.full((50, 3), 200), np.zeros(50, dtype=np.int16))
    R = rot.axis_rotation_matrix("Z", 0.7)
    obj = blender("take_scene").add_point_cloud(tmp_path / "points.ply", to_world=Similarity(2.0, R, np.array([0.0, 0.0, 1.0])))
    got = np.array([v.co for v in obj.data.vertices])
    np.testing.assert_allclose(got, 2.0 * xyz @ R.T + [0, 0, 1.0], atol=1e-5)
    assert len(obj.data.color_attributes) == 1


def test_run_stage_operator_runs_a_stage_and_refuses_unknown_ones(extension, short_take, tmp_path):
    import shutil

    bpy.ops.wm.read_factory_settings(use_empty=True)
    take = tmp_path / "take"
    shutil.copytree(short_take["dir"], take)
    bpy.context.scene[extension.operators.import_take.TAKE_PROP] = str(take)
    assert bpy.ops.mee.run_stage(stage="import") == {"FINISHED"}
    assert (take / "stage_import.json").exists()
    with pytest.raises(RuntimeError, match="unknown stage 'dance'"):
        bpy.ops.mee.run_stage(stage="dance")


def _imported_take_with_true_camera(short_take, tmp_path, **extra):
    """An empty scene and an imported copy of the short take whose camera.npz is the truth."""
    import shutil

    from mee_addon.atomic import write_npz
    from mee_addon.stages import run_stage

    bpy.ops.wm.read_factory_settings(use_empty=True)
    gt = short_take["gt"]
    take = tmp_path / "take"
    shutil.copytree(short_take["dir"], take)
    run_stage(take, "import", lambda f, m: None)
    frames = len(gt["time_s"])
    write_npz(take / "camera.npz", time_s=gt["time_s"], R_wc=gt["camera_R_wc"], p_wc=gt["camera_p_wc"],
              status=np.full(frames, 2, dtype=np.int8), K=gt["K"], **extra)
    return take


def test_solved_camera_appears_over_its_video(blender, short_take, tmp_path):
    take = _imported_take_with_true_camera(short_take, tmp_path)
    write_ply(take / "points.ply", np.zeros((3, 3)), np.zeros((3, 3)), np.zeros(3, dtype=np.int16))
    bpy.data.movieclips.load(str(take / "head.mp4"))
    scene_results = blender("take_scene")
    scene_results.STAGE_RESULTS["slam"](take)
    scene_results.STAGE_RESULTS["slam"](take)  # re-running replaces, never stacks
    cams = [o for o in bpy.data.objects if o.type == "CAMERA"]
    assert len(cams) == 1 and bpy.context.scene.camera == cams[0]
    assert cams[0].data.background_images[0].clip.frame_duration == len(short_take["gt"]["time_s"])
    assert len(bpy.data.objects["MEE_Points"].data.vertices) == 3


def test_a_stabilised_take_shows_the_camera_turned_as_its_picture(blender, short_take, tmp_path):
    """camera.npz's R_wc is the body's; the video lines up with the picture's, R_wc_image."""
    gt = short_take["gt"]
    turn = rot.axis_rotation_matrix("X", np.radians(6.0))  # what HyperSmooth turned the picture by
    take = _imported_take_with_true_camera(short_take, tmp_path, R_wc_image=gt["camera_R_wc"] @ turn)
    scene_results = blender("take_scene")
    scene_results.STAGE_RESULTS["slam"](take)
    camera = bpy.data.objects["MEE_HeadCamera"]
    for frame in (0, 500):
        bpy.context.scene.frame_set(frame + 1)
        shown = np.array(camera.matrix_world.to_3x3()) @ scene_results.OPENCV_TO_BLENDER_CAMERA
        assert np.degrees(rot.matrix_angle(shown, gt["camera_R_wc"][frame] @ turn)) < 0.01


def test_calibrated_take_puts_the_camera_into_the_world_and_loads_the_plots(blender, extension, short_take, tmp_path):
    import json
    import shutil

    from mee_addon.calibration.simulated_slam import write_camera_from_ground_truth
    from mee_addon.stages import run_stage

    bpy.ops.wm.read_factory_settings(use_empty=True)
    gt = short_take["gt"]
    take = tmp_path / "take"
    shutil.copytree(short_take["dir"], take)
    run_stage(take, "import", lambda f, m: None)
    write_camera_from_ground_truth(take, seed=5)
    run_stage(take, "calibrate", lambda f, m: None)
    bpy.data.movieclips.load(str(take / "head.mp4"))
    blender("take_scene").STAGE_RESULTS["calibrate"](take)
    plots = json.loads((take / "calibration.json").read_text())["plots"]
    assert plots and all(bpy.data.images.get(name) is not None for name in plots)
    cam = bpy.data.objects["MEE_HeadCamera"]
    for frame in (100, len(gt["time_s"]) - 1):
        bpy.context.scene.frame_set(frame + 1)
        assert np.linalg.norm(np.array(cam.matrix_world.translation) - gt["camera_p_wc"][frame]) < 0.03

    # Overrides from the panel land in take.json for the next run.
    bpy.context.scene[extension.operators.import_take.TAKE_PROP] = str(take)
    assert bpy.ops.mee.set_segment(segment="tpose", start=6.2, end=9.1) == {"FINISHED"}
    assert bpy.ops.mee.swap_watches() == {"FINISHED"}
    stored = json.loads((take / "take.json").read_text())
    assert stored["segments"]["tpose"] == pytest.approx([6.2, 9.1], abs=1e-5) and stored["swap_watches"] is True
    with pytest.raises(RuntimeError, match="must come after the start"):
        bpy.ops.mee.set_segment(segment="still", start=30.0, end=20.0)


def test_estimated_motion_becomes_the_performer_with_contact_curves(blender, short_take, tmp_path):
    from mee_addon.atomic import write_npz
    from mee_addon.motion_io import load_motion, save_motion

    bpy.ops.wm.read_factory_settings(use_empty=True)
    motion = load_motion(short_take["dir"] / "gt.npz")
    save_motion(tmp_path / "motion_est.npz", motion)
    contacts = np.zeros((motion.num_frames, 2))
    contacts[::2, 0] = 1.0
    write_npz(tmp_path / "contacts_est.npz", time_s=np.arange(motion.num_frames) / 30.0, contact_prob=contacts,
              floor_m=np.zeros(motion.num_frames))
    blender("take_scene").STAGE_RESULTS["estimate"](tmp_path)
    performer = bpy.data.objects["MEE_Estimated"]
    scene = bpy.context.scene
    for frame in (10, 11):
        scene.frame_set(frame + 1)
        assert performer["mee_contact_left"] == pytest.approx(contacts[frame, 0])
    got = blender("armature").joint_positions(performer, [500])
    assert np.abs(got[0] - motion.joint_positions()[499]).max() < 1e-3


def test_lost_frames_hold_the_nearest_tracked_pose(blender):
    R = np.tile(np.eye(3), (6, 1, 1))
    p = np.arange(18, dtype=float).reshape(6, 3)
    tracked = np.array([False, True, True, False, False, True])
    _, held = blender("take_scene").hold_untracked(R, p, tracked)
    np.testing.assert_array_equal(held[:, 0], [3.0, 3.0, 6.0, 6.0, 15.0, 15.0])


def test_run_all_resumes_from_the_first_stage_that_is_out_of_date(extension, take_at_60, operators_engine, tmp_path):
    import os
    import shutil

    from mee_addon.artefacts import read_stage_record
    from mee_addon.stages.status import stage_states, stages_to_run

    take = tmp_path / "take"
    shutil.copytree(take_at_60, take)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    assert bpy.ops.mee.import_take(directory=str(take)) == {"FINISHED"}  # runs the import stage again
    panel = extension.panels.take_panel
    lines = dict(panel.stage_line(s) for s in stage_states(take))
    assert lines["Solve Camera: done in " + f"{read_stage_record(take, 'slam').seconds:.1f} s"] == "CHECKMARK"
    assert lines["Calibrate: import.json changed since it ran"] == "FILE_REFRESH"
    assert stages_to_run(take) == ["calibrate", "estimate", "keypoints", "optimise"]
    slam_finished = read_stage_record(take, "slam").finished
    assert bpy.ops.mee.run_all() == {"FINISHED"}
    states = {s.stage: s for s in stage_states(take)}
    assert [s.state for s in states.values()] == ["done"] * 6 and stages_to_run(take) == []
    # Under each done step: its time, what it found, and what it read.
    slam_lines = [text for text, _ in panel.stage_detail_lines(states["slam"])]
    assert slam_lines[0].startswith("done in ") and slam_lines[2] == "reads take.json, head.mp4"
    assert slam_lines[1].startswith("100% of frames tracked, lens from self-calibration (")
    optimised = states["optimise"].result
    assert optimised.startswith("wrists ") and " px from the keypoints, " in optimised, optimised
    assert states["estimate"].result.endswith(" m tall") and states["keypoints"].result.startswith("a keypoint in ")
    assert read_stage_record(take, "slam").finished == slam_finished  # up to date, so not run again
    performer = next(o for o in bpy.data.objects if o.type == "ARMATURE")
    assert performer.animation_data.action is not None
    os.utime(take / "keypoints.json", (os.path.getmtime(take / "keypoints.json") + 5,) * 2)  # a correction saved
    assert stages_to_run(take) == ["optimise"]
