"""The protocol gone wrong in the ways users get it wrong, each caught with a message saying what to redo."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from test_calibration_steps import copy_take

from mee_addon.calibration.simulated_slam import write_camera_from_ground_truth
from mee_addon.capture.imu_stream import load_imu_npz, save_imu_npz
from mee_addon.cli import main
from mee_addon.errors import InputError
from mee_addon.evaluation import evaluate_take
from mee_addon.protocol import BOARD
from mee_addon.stages import run_stage
from mee_addon.take import Board, read_take_spec, write_take


@pytest.fixture(scope="module")
def base(short_take, tmp_path_factory):
    folder = copy_take(short_take["dir"], tmp_path_factory.mktemp("mistakes") / "base")
    run_stage(folder, "import")
    write_camera_from_ground_truth(folder, seed=2)
    return folder


@pytest.fixture
def variant(base, tmp_path):
    return copy_take(base, tmp_path / "take")


def findings(folder, code: str) -> list[dict]:
    summary = json.loads((folder / "calibration.json").read_text())
    return [f for f in summary["findings"] if f["code"] == code]


def edit_stream(folder, side: str, change) -> None:
    path = folder / f"imu_{side}.npz"
    save_imu_npz(path, change(load_imu_npz(path)))


def video_time(folder, stream, side: str) -> np.ndarray:
    with np.load(folder / "gt.npz") as gt:
        return stream.time_s - float(gt[f"{side}_motion_clock_at_video_zero"])


def test_swapped_watches_are_caught_and_the_swap_fixes_them(variant, capsys):
    spec = read_take_spec(variant)
    write_take(variant, dataclasses.replace(spec, watch_left=spec.watch_right, watch_right=spec.watch_left))
    run_stage(variant, "import")
    run_stage(variant, "calibrate")
    (swapped,) = findings(variant, "watches_swapped")
    assert "--swap-watches" in swapped["message"] and "watch_right.csv looks like the right wrist's" in swapped["message"]
    assert evaluate_take(variant)["wrist_rot_err_deg"] > 20.0
    # The override the message offers, from the command line, with a T-pose range set by hand.
    assert main(["run", str(variant), "--stage", "calibrate", "--swap-watches", "--segment", "tpose=6.6:8.9"]) == 0
    capsys.readouterr()
    summary = json.loads((variant / "calibration.json").read_text())
    assert summary["swap_watches"] and not findings(variant, "watches_swapped")
    assert summary["segments"]["tpose"] == {"start_s": 6.6, "end_s": 8.9, "confidence": 1.0, "source": "manual"}
    assert summary["segments"]["board"]["source"] == "detected"
    spec = read_take_spec(variant)
    assert spec.segments == {"tpose": (6.6, 8.9)} and spec.swap_watches
    metrics = evaluate_take(variant)
    assert metrics["wrist_rot_err_deg"] < 2.0 and metrics["sync_err_ms"] < 10.0


def test_a_watch_nudged_on_the_board_is_reported(variant):
    def nudge(stream, at_s=2.3, turn_deg=10.0, over_s=0.3):
        w = np.clip((video_time(variant, stream, "left") - at_s) / over_s, 0.0, 1.0)
        turn = Rotation.from_rotvec(np.outer(w * np.radians(turn_deg), [0.0, 0.0, 1.0]))
        gyro = stream.gyro_rads.copy()
        gyro[(w > 0) & (w < 1), 2] += np.radians(turn_deg) / over_s
        return dataclasses.replace(stream, quat_xyzw=(turn * stream.rotation).as_quat(), gyro_rads=gyro)

    edit_stream(variant, "left", nudge)
    run_stage(variant, "calibrate")
    (moved,) = findings(variant, "board_moved")
    assert "left watch" in moved["message"] and "moved" in moved["message"] and "--segment board=" in moved["message"]
    assert "lay both watches face up on the board" in moved["message"]
    assert not findings(variant, "watches_swapped")


def test_a_missing_tpose_stops_the_stage_and_keeps_the_old_results(variant, capsys):
    def cut(side):
        def change(stream):
            t = video_time(variant, stream, side)
            keep = (t < 5.3) | (t > 10.3)
            gap = stream.time_s[~keep][[0, -1]]
            fields = {name: getattr(stream, name)[keep] for name in ("time_s", "quat_xyzw", "accel_ms2", "gravity", "gyro_rads")}
            return dataclasses.replace(stream, **fields, gaps=np.vstack([stream.gaps, gap]))
        return change

    for side in ("left", "right"):
        edit_stream(variant, side, cut(side))
    (variant / "calibration.json").write_text('{"previous": true}')
    with pytest.raises(InputError) as caught:
        run_stage(variant, "calibrate")
    message = str(caught.value)
    assert "watch_left.csv and watch_right.csv: no tpose segment found" in message
    assert "stand in a T-pose" in message and "--segment tpose=START:END" in message
    assert json.loads((variant / "calibration.json").read_text()) == {"previous": True}
    assert not (variant / "calibrated.npz").exists()
    assert main(["run", str(variant), "--stage", "calibrate"]) == 2
    assert "no tpose segment found" in capsys.readouterr().err


def test_camera_placements_out_of_order_are_reported_and_fitted(variant):
    spec = read_take_spec(variant)
    marks = spec.board.camera_marks_m[[1, 0, 2, 3]]  # as if mark 2 came first
    write_take(variant, dataclasses.replace(spec, board=Board(spec.board.height_m, marks)))
    run_stage(variant, "calibrate")
    (order,) = findings(variant, "placements_out_of_order")
    assert "order of marks 2, 1, 3, 4" in order["message"] and "record again" in order["message"]
    assert json.loads((variant / "calibration.json").read_text())["camera"]["placement_order"] == [2, 1, 3, 4]
    assert evaluate_take(variant)["head_pos_err_cm"] < 2.0


def _lose_camera_on(folder, marks: list[str]) -> None:
    """camera.npz as SLAM would leave it had it lost the camera while it lay on ``marks``."""
    with np.load(folder / "gt.npz") as gt:
        spans = dict(zip([str(n) for n in gt["segment_names"]], gt["segment_times"], strict=True))
    with np.load(folder / "camera.npz") as camera:
        arrays = dict(camera)
    for mark in marks:
        start, end = spans[mark]
        arrays["status"][(arrays["time_s"] >= start - 0.3) & (arrays["time_s"] <= end + 0.3)] = 0
    np.savez(folder / "camera.npz", **arrays)


def test_a_placement_slam_lost_leaves_three_marks_to_align_by(variant):
    _lose_camera_on(variant, ["mark_2"])
    run_stage(variant, "calibrate")
    (lost,) = findings(variant, "placement_untracked")
    assert "not tracked while it lay on mark 2" in lost["message"] and "--segment mark_2=START:END" in lost["message"]
    camera = json.loads((variant / "calibration.json").read_text())["camera"]
    assert camera["placement_order"] == [1, 3, 4] and len(camera["placement_errors_cm"]) == 3
    assert evaluate_take(variant)["head_pos_err_cm"] < 2.0


def test_two_placements_slam_lost_stop_the_alignment_naming_both(variant):
    _lose_camera_on(variant, ["mark_2", "mark_4"])
    with pytest.raises(InputError) as caught:
        run_stage(variant, "calibrate")
    message = str(caught.value)
    assert "has no tracked frame in camera placements 2 (" in message and "s), 4 (" in message
    assert "Set them with --segment mark_2=START:END and --segment mark_4=START:END" in message


def test_a_take_without_board_measures_is_calibrated_on_the_protocols_board(variant):
    write_take(variant, dataclasses.replace(read_take_spec(variant), board=None))
    run_stage(variant, "calibrate")
    assert json.loads((variant / "calibration.json").read_text())["camera"]["h0_m"] == BOARD.height_m
    assert evaluate_take(variant)["head_pos_err_cm"] < 2.0
