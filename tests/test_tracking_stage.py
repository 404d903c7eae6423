"""The ``slam`` stage on a short synthetic head-camera take: coverage, accuracy, artefacts.

The clip is the bundled walk seen from the head in a textured room, four seconds long, with
true poses to score against after a Sim(3) fit. One thread, so the test does not compete
with whatever else the machine runs.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from mee_addon.lens import Lens
from mee_addon.stages import STAGES, run_stage
from mee_addon.stages import slam as slam_stage
from mee_addon.synth.demo_clip import render_demo_clip
from mee_addon.take import TakeSpec, write_take
from mee_addon.tracking.accuracy import fit_sim3, slam_metrics
from mee_addon.tracking.ply import read_ply
from mee_addon.tracking.trajectory import LOST, SOLVED

SECONDS = 4.0


@pytest.fixture(scope="module")
def solved_take(tmp_path_factory):
    folder = tmp_path_factory.mktemp("slam_take")
    truth = render_demo_clip(folder / "head.mp4", SECONDS, seed=3)
    write_take(folder, TakeSpec(watch_left="left.csv", watch_right="right.csv", video="head.mp4"))
    progress: list[tuple[float, str]] = []
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(slam_stage, "OPTIONS", dataclasses.replace(slam_stage.OPTIONS, threads=1))
        summary = run_stage(folder, "slam", lambda f, m: progress.append((f, m)))
    with np.load(folder / "camera.npz") as data:
        camera = dict(data)
    return folder, truth, summary, camera, progress


def test_stage_registered_after_import():
    names = list(STAGES)
    assert names.index("slam") == names.index("import") + 1


def test_every_frame_has_a_pose_in_the_documented_layout(solved_take):
    _, truth, summary, camera, _ = solved_take
    n = len(truth.R_wc)
    assert summary["frames"] == n
    assert camera["time_s"].shape == (n,) and camera["R_wc"].shape == (n, 3, 3) and camera["p_wc"].shape == (n, 3)
    assert camera["status"].dtype == np.int8 and camera["K"].shape == (3, 3)
    assert np.isclose(camera["time_s"][1], 1 / 30)
    assert np.mean(camera["status"] == SOLVED) >= 0.95
    assert not np.any(camera["status"] == LOST) and summary["lost_spans"] == []
    assert len(summary["segments"]) == 1
    det = np.linalg.det(camera["R_wc"])
    assert np.allclose(det, 1.0, atol=1e-6)


def test_trajectory_matches_ground_truth_after_sim3(solved_take):
    _, truth, _, camera, _ = solved_take
    metrics = slam_metrics(camera, truth.R_wc, truth.p_wc, performance_start=0)
    assert metrics["slam_registered_fraction"] == 1.0
    assert metrics["slam_rot_err_deg"] < 0.75
    assert metrics["slam_pos_err_cm"] < 1.5
    assert metrics["slam_rot_err_p90_deg"] < 1.5


def test_intrinsics_are_estimated_from_a_wrong_prior(solved_take):
    _, truth, summary, camera, _ = solved_take
    assert summary["camera"]["estimated"] is True
    # No board in view and no GoPro telemetry: self-calibration, recorded with its prior and result.
    lens = summary["lens"]
    assert lens["source"] == "self-calibration" and lens["fixed"] is False and lens["prior"]["hfov_deg"] == 90.0
    pinhole, fisheye = lens["tried"]  # a pinhole picture: the SIMPLE_RADIAL map reprojects better
    assert pinhole["model"] == "pinhole" and pinhole["error_px"] < fisheye["error_px"]
    assert lens["board"] == {"views": 0, "seconds": lens["board"]["seconds"]} and "model" not in lens["device"]
    # The prior assumes 90 degrees; the renderer used 92.
    assert camera["K"][0, 0] == pytest.approx(truth.K[0, 0], rel=0.01)
    assert summary["camera"]["hfov_deg"] == pytest.approx(92.0, abs=0.5) and lens["hfov_deg"] == pytest.approx(92.0, abs=0.5)
    solved = Lens.from_json(json.loads(str(camera["lens_json"])))
    assert solved.model == "opencv" and np.allclose(solved.K, camera["K"])


def test_point_cloud_lies_on_the_room_walls(solved_take):
    folder, truth, _, camera, _ = solved_take
    points = read_ply(folder / "points.ply")
    assert len(points) > 200
    assert set(np.unique(points["segment"])) == {0}
    posed = camera["status"] != LOST
    s, R, t = fit_sim3(camera["p_wc"][posed], truth.p_wc[posed])
    xyz = s * np.column_stack([points["x"], points["y"], points["z"]]).astype(float) @ R.T + t
    # Seen from a walking head, mapped points are metres away, never at the camera.
    distance = np.linalg.norm(xyz[:, None] - truth.p_wc[None, ::10], axis=2).min(axis=1)
    assert np.median(distance) > 0.5


def test_stage_records_what_it_did_and_reports_progress(solved_take):
    folder, _, summary, _, progress = solved_take
    record = json.loads((folder / "stage_slam.json").read_text())
    assert record["outputs"] == ["camera.npz", "points.ply"]
    assert record["summary"]["registered_fraction"] == summary["registered_fraction"]
    assert record["summary"]["keyframes"] < summary["frames"] / 3  # most frames are registered, not mapped
    assert record["warnings"] == summary["warnings"] == []
    fractions = [f for f, _ in progress]
    assert fractions[-1] == 1.0 and min(fractions) >= 0.0
    assert any("keyframes" in m for _, m in progress) and any("registering" in m for _, m in progress)
