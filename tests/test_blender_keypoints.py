"""The correction loop in Blender: keypoints as Movie Clip tracks, one marker dragged 40 pixels,
Optimise Motion run again through the operator, and the wrist following the marker; the
estimate kept beside the optimised motion and a switch between them."""

import shutil

import bpy
import numpy as np
import pytest

from mee_addon.keypoints.head_view import read_head_view
from mee_addon.keypoints.schema import SOURCES, read_keypoints
from mee_addon.motion_io import load_motion
from mee_addon.skeleton import SMPL_JOINTS

RIGHT_WRIST = SMPL_JOINTS.index("right_wrist")


def _projected_wrist(take, frame):
    view = read_head_view(take)
    wrist = load_motion(take / "motion_opt.npz").joint_positions()[:, RIGHT_WRIST]
    return view.project(wrist[:, None])[frame, 0]


@pytest.fixture()
def take_in_blender(take_at_60, extension, operators_engine, tmp_path):
    take = tmp_path / "take"
    shutil.copytree(take_at_60, take)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    assert bpy.ops.mee.import_take(directory=str(take)) == {"FINISHED"}
    for stage in ("slam", "estimate", "keypoints", "optimise"):
        extension.bl_scene.take_scene.STAGE_RESULTS[stage](take)
    return take


def test_keypoints_become_tracks_with_a_marker_a_frame_disabled_where_there_is_none(take_in_blender, extension):
    keypoints = read_keypoints(take_in_blender / "keypoints.json")
    clip = extension.bl_scene.keypoint_tracks.find_clip(take_in_blender)
    width, height = keypoints.image_size
    hand = keypoints.hands["right"]
    track = clip.tracking.tracks["MEE Right Wrist"]
    assert len(track.markers) == keypoints.frames
    seen = np.flatnonzero(hand.present)
    assert len(seen) > 10
    for frame in (seen[0], seen[len(seen) // 2]):
        marker = track.markers.find_frame(int(frame) + 1, exact=True)
        assert not marker.mute
        assert marker.co[0] * width == pytest.approx(hand.wrist[frame, 0], abs=0.01)
        assert (1 - marker.co[1]) * height == pytest.approx(hand.wrist[frame, 1], abs=0.01)
    absent = np.flatnonzero(~hand.present)[0]
    assert track.markers.find_frame(int(absent) + 1, exact=True).mute
    assert {"MEE Left Wrist", "MEE Left Centre", "MEE Right Centre"} <= {t.name for t in clip.tracking.tracks}


def test_a_marker_dragged_40_pixels_pulls_the_optimised_wrist_at_least_halfway(take_in_blender, extension):
    take = take_in_blender
    keypoints = read_keypoints(take / "keypoints.json")
    view = read_head_view(take)
    hand = keypoints.hands["right"]
    # A detected right-wrist keypoint with a solved camera, well inside the picture.
    width, height = keypoints.image_size
    inside = (hand.wrist[:, 0] > 80) & (hand.wrist[:, 0] < width - 80)
    candidates = np.flatnonzero((hand.source == SOURCES.index("detected")) & view.seen[: keypoints.frames] & inside)
    frame = int(candidates[len(candidates) // 2])
    before = _projected_wrist(take, frame)
    clip = extension.bl_scene.keypoint_tracks.find_clip(take)
    marker = clip.tracking.tracks["MEE Right Wrist"].markers.find_frame(frame + 1, exact=True)
    marker.co = (marker.co[0] + 40.0 / width, marker.co[1])  # what dragging it in the Clip Editor does
    target = hand.wrist[frame] + [40.0, 0.0]

    assert bpy.ops.mee.run_stage(stage="optimise") == {"FINISHED"}

    corrected = read_keypoints(take / "keypoints.json")
    assert SOURCES[corrected.hands["right"].source[frame]] == "user"
    assert corrected.hands["right"].wrist[frame] == pytest.approx(target, abs=0.01)
    after = _projected_wrist(take, frame)
    assert np.linalg.norm(after - target) <= 0.5 * np.linalg.norm(before - target), (before, after, target)


def test_the_estimate_stays_beside_the_optimised_motion_and_a_switch_shows_either(take_in_blender, extension):
    performer = bpy.data.objects["MEE_Estimated"]
    assert performer.animation_data.action.name == "MEE_Optimised"
    assert bpy.data.actions["MEE_Estimated_Action"].use_fake_user
    assert bpy.ops.mee.use_motion(which="estimated") == {"FINISHED"}
    assert performer.animation_data.action.name == "MEE_Estimated_Action"
    estimate = load_motion(take_in_blender / "motion_est.npz")
    frame = estimate.num_frames // 2
    got = extension.bl_scene.armature.joint_positions(performer, [frame + 1])[0]
    assert np.abs(got - estimate.joint_positions()[frame]).max() < 1e-3
    assert bpy.ops.mee.use_motion(which="optimised") == {"FINISHED"}
    optimised = load_motion(take_in_blender / "motion_opt.npz")
    got = extension.bl_scene.armature.joint_positions(performer, [frame + 1])[0]
    assert np.abs(got - optimised.joint_positions()[frame]).max() < 1e-3


def test_the_overlay_shows_the_shown_motions_wrists_and_the_keypoints_of_the_current_frame(take_in_blender, extension):
    overlay = extension.panels.keypoint_overlay
    keypoints = read_keypoints(take_in_blender / "keypoints.json")
    frame = int(np.flatnonzero(keypoints.hands["right"].present)[0])
    scene = bpy.context.scene
    scene.frame_set(frame + 1)
    points = overlay.points_now(scene)
    kinds = {p.label: p.kind for p in points}
    assert kinds["right wrist"] == "motion" and kinds["right wrist keypoint"] == SOURCES[keypoints.hands["right"].source[frame]]
    optimised = load_motion(take_in_blender / "motion_opt.npz").joint_positions()[frame, RIGHT_WRIST]
    assert next(p for p in points if p.label == "right wrist").position == pytest.approx(optimised)
    view = read_head_view(take_in_blender)
    keypoint = next(p for p in points if p.label == "right wrist keypoint").position
    at = np.tile(keypoint, (len(view.seen), 1, 1))
    assert view.project(at)[frame, 0] == pytest.approx(keypoints.hands["right"].wrist[frame], abs=1e-3)
    assert bpy.ops.mee.use_motion(which="estimated") == {"FINISHED"}
    estimated = load_motion(take_in_blender / "motion_est.npz").joint_positions()[frame, RIGHT_WRIST]
    assert next(p for p in overlay.points_now(scene) if p.label == "right wrist").position == pytest.approx(estimated)
    assert overlay._handle is None  # nothing is drawn in background Blender
