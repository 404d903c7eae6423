"""A take filmed at 60 fps, as GoPros often are, through every stage; and videos too slow to use.

F_est runs at 30 fps; everything before it (tracking, segments, sync, alignment) works on the
video's own frames, and the estimate comes back on them, so Blender keys every frame.
"""

import shutil

import cv2
import numpy as np
import pytest

from mee_addon.artefacts import read_stage_record
from mee_addon.errors import InputError
from mee_addon.evaluation import evaluate_take
from mee_addon.motion_io import load_motion
from mee_addon.stages import run_stage

QUIET = lambda fraction, message: None  # noqa: E731


def test_a_60_fps_take_is_tracked_calibrated_and_estimated_on_its_frames(take_at_60):
    imported = read_stage_record(take_at_60, "import")
    assert imported is not None
    with np.load(take_at_60 / "gt.npz") as gt:
        frames = len(gt["camera_R_wc"])
    motion = load_motion(take_at_60 / "motion_est.npz")
    assert motion.fps == pytest.approx(60.0) and motion.num_frames == frames
    assert read_stage_record(take_at_60, "estimate").summary["estimated_at_fps"] == 30.0
    slam = read_stage_record(take_at_60, "slam").summary
    # Keyframes are due by time, not frame count: 57 at 60 fps as at 30 (twice as many before).
    assert slam["keyframes"] / (frames / 60.0) < 1.6
    # PnP places every other frame; the rest are interpolated, and the head error stays that of 30 fps.
    assert slam["registration_stride"] == 2 and 0.4 < slam["interpolated_fraction"] < 0.6
    metrics = evaluate_take(take_at_60)
    assert metrics["slam_registered_fraction"] == 1.0
    assert metrics["sync_err_ms"] < 5.0 and metrics["wrist_rot_err_deg"] < 2.0
    # In the furnished room textured like a real one (painted walls, few features): 0.53 degrees,
    # 6.4 cm and MPJPE 7.0 cm measured; the confetti rooms gave under 2 cm and 3.9 cm.
    assert metrics["head_rot_err_deg"] < 1.0 and metrics["head_pos_err_cm"] < 8.0
    assert metrics["mpjpe_cm"] < 9.0


def test_a_video_below_20_fps_is_refused_at_import(short_take, tmp_path):
    take = tmp_path / "take"
    shutil.copytree(short_take["dir"], take)
    video = take / "head.mp4"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"mp4v"), 12.0, (64, 48))
    for value in range(24):
        writer.write(np.full((48, 64, 3), value * 10, np.uint8))
    writer.release()
    before = (take / "import.json").read_bytes() if (take / "import.json").exists() else None
    with pytest.raises(InputError) as refused:
        run_stage(take, "import", QUIET)
    message = str(refused.value)
    assert "head.mp4" in message and "12.00 frames a second" in message and "Record at 20 fps or more" in message
    assert ((take / "import.json").read_bytes() if (take / "import.json").exists() else None) == before


def test_blender_plays_a_60_fps_take_at_60_and_keys_every_frame(take_at_60, blender, extension):
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    assert bpy.ops.mee.import_take(directory=str(take_at_60)) == {"FINISHED"}
    scene = bpy.context.scene
    motion = load_motion(take_at_60 / "motion_est.npz")
    assert scene.render.fps / scene.render.fps_base == pytest.approx(60.0)
    assert (scene.frame_start, scene.frame_end) == (1, motion.num_frames)
    blender("take_scene").STAGE_RESULTS["estimate"](take_at_60)
    performer = bpy.data.objects["MEE_Estimated"]
    frames = [motion.num_frames - 1, motion.num_frames - 2]  # the last two: at 30 fps they would not exist
    got = blender("armature").joint_positions(performer, [f + 1 for f in frames])
    assert np.abs(got - motion.joint_positions()[frames]).max() < 1e-3
