"""Importing a take in Blender, and the background jobs that run the engine for the panel."""

import json
import shutil
import time

import bpy
import pytest
from conftest import DEMO_BVH


@pytest.fixture(scope="module")
def jobs(extension):
    return extension.operators.jobs


@pytest.fixture(scope="module")
def import_take(extension):
    return extension.operators.import_take


def test_job_runs_the_engine_in_a_child_and_returns_its_result(jobs):
    job = jobs.Job(["inspect", str(DEMO_BVH)], "Inspect")
    job.wait(timeout_s=60)
    assert job.error is None
    assert job.result["frames"] == 165 and job.result["kind"] == "bvh"


def test_job_reports_progress_then_the_stage_result(jobs, short_take, tmp_path):
    take = tmp_path / "take"
    shutil.copytree(short_take["dir"], take)
    job = jobs.Job(["run", str(take), "--stage", "import"], "Import")
    job.wait(timeout_s=120)
    assert job.error is None and job.progress == 1.0
    assert job.result["import"]["video"]["frames"] == short_take["summary"]["frames"]


def test_job_error_is_the_engine_message_not_a_traceback(jobs, tmp_path):
    job = jobs.Job(["run", str(tmp_path)], "Run")
    job.wait(timeout_s=60)
    assert job.result is None
    assert "not a take folder" in job.error and str(tmp_path) in job.error
    assert "Traceback" not in job.error


def test_cancelled_job_leaves_nothing_behind(jobs, tmp_path):
    out = tmp_path / "cancelled_take"
    job = jobs.Job(["synth", "--bvh", str(DEMO_BVH), "--out", str(out)], "Synthesise")
    while job.progress == 0.0 and not job.poll():
        time.sleep(0.05)  # until it is rendering
    job.cancel()
    job.wait(timeout_s=60)
    assert job.error == "cancelled"
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_import_take_operator_loads_the_video_and_the_timeline(import_take, short_take, tmp_path):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    take = tmp_path / "take"
    shutil.copytree(short_take["dir"], take)
    assert bpy.ops.mee.import_take(directory=str(take)) == {"FINISHED"}
    scene = bpy.context.scene
    frames = short_take["summary"]["frames"]
    assert scene[import_take.TAKE_PROP] == str(take)
    assert scene.active_clip is not None and scene.active_clip.frame_duration == frames
    assert (scene.frame_start, scene.frame_end) == (1, frames)
    summary = json.loads((take / "import.json").read_text())
    assert set(summary["watches"]) == {"left", "right"}


def test_import_take_from_three_files_makes_a_take_beside_the_video(import_take, short_take, tmp_path):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    for name in ("watch_left.csv", "watch_right.csv", "head.mp4"):
        shutil.copy(short_take["dir"] / name, tmp_path / name)
    meta = json.loads((short_take["dir"] / "take.json").read_text())
    # An MP4 from OpenCV has no creation time and no shutter time was given: the operator says so.
    with pytest.raises(RuntimeError, match="no camera start time.*Add camera_start_wall_time"):
        bpy.ops.mee.import_take(
            watch_left=str(tmp_path / "watch_left.csv"), watch_right=str(tmp_path / "watch_right.csv"), video=str(tmp_path / "head.mp4")
        )
    folder = tmp_path / "head_take"
    take = json.loads((folder / "take.json").read_text())
    take["camera_start_wall_time"] = meta["camera_start_wall_time"]
    (folder / "take.json").write_text(json.dumps(take))
    assert bpy.ops.mee.import_take(directory=str(folder)) == {"FINISHED"}
    assert (folder / "imu_left.npz").exists() and bpy.context.scene.active_clip is not None
