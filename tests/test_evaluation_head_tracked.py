"""``eval`` splits the performance's MPJPE by whether the head camera had a pose in the model
calibration aligned: a take that loses its camera facing a plain wall is read for what it is."""

import json
import shutil

import numpy as np
import pytest

from mee_addon.evaluation import evaluate_take
from mee_addon.evaluation.head_tracked import evaluate_head_tracked
from mee_addon.tracking.trajectory import LOST


def _copy(take, folder):
    for name in ("gt.npz", "camera.npz", "calibration.json", "motion_est.npz"):
        shutil.copy(take / name, folder / name)
    with np.load(folder / "gt.npz") as data:
        return dict(data)


def _rewrite_camera(folder, change):
    with np.load(folder / "camera.npz") as data:
        camera = dict(data)
    change(camera)
    np.savez(folder / "camera.npz", **camera)


def test_a_fully_tracked_performance_has_one_figure_and_a_lost_half_splits_it(take_at_60, tmp_path):
    gt = _copy(take_at_60, tmp_path)
    whole = evaluate_take(tmp_path)
    assert whole["perf_head_tracked_fraction"] == 1.0 and "mpjpe_head_lost_cm" not in whole
    assert whole["mpjpe_head_tracked_cm"] == pytest.approx(whole["mpjpe_cm"])

    start = int(gt["performance_start"])
    frames = len(gt["joint_positions"]) - start
    half = start + frames // 2

    def lose_the_second_half(camera):
        camera["status"][half:] = LOST
        camera["segment"][half:] = -1

    _rewrite_camera(tmp_path, lose_the_second_half)
    split = evaluate_head_tracked(tmp_path, gt, "est")
    tracked = split["perf_head_tracked_fraction"]
    assert tracked == pytest.approx((half - start) / frames)
    # The two parts weigh back to the whole-performance figure, which the motion alone sets.
    mixed = tracked * split["mpjpe_head_tracked_cm"] + (1 - tracked) * split["mpjpe_head_lost_cm"]
    assert mixed == pytest.approx(whole["mpjpe_cm"], rel=1e-6)

    def another_model(camera):  # posed, but in coordinates the board placements did not align
        camera["status"][half:] = 2
        camera["segment"][half:] = camera["segment"][start] + 1

    _rewrite_camera(tmp_path, another_model)
    assert evaluate_head_tracked(tmp_path, gt, "est") == split

    # Calibration joined that model to the aligned one: its frames are scored on their own too.
    calibration = json.loads((tmp_path / "calibration.json").read_text())
    calibration["camera"]["other_models"] = [{"model": int(camera_segment(tmp_path)[half]), "joined": True}]
    (tmp_path / "calibration.json").write_text(json.dumps(calibration))
    joined = evaluate_head_tracked(tmp_path, gt, "est")
    assert joined["perf_head_joined_fraction"] == pytest.approx(1 - tracked)
    assert joined["mpjpe_head_joined_cm"] == pytest.approx(split["mpjpe_head_lost_cm"])


def camera_segment(folder):
    with np.load(folder / "camera.npz") as data:
        return data["segment"]


def test_nothing_is_said_before_the_calibration(take_at_60, tmp_path):
    gt = _copy(take_at_60, tmp_path)
    (tmp_path / "calibration.json").unlink()
    assert evaluate_head_tracked(tmp_path, gt, "est") == {}
