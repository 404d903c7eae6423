"""Wrists on the paths their watches' accelerations say."""

import numpy as np
import pytest
from conftest import BANDAI_DIR

from mee_addon.acceleration_paths import second_difference
from mee_addon.bvh import read_bvh
from mee_addon.estimation import dataset
from mee_addon.estimation.end_effectors import reach_end_effectors
from mee_addon.estimation.watch_paths import MAX_CORRECTION_M, acceleration_operator, unmeasured, watch_paths
from mee_addon.motion import resample_motion
from mee_addon.retarget import retarget
from mee_addon.skeleton import WRISTS
from mee_addon.synth.true_acceleration import acceleration_at

FPS = dataset.FPS


def _walk():
    return resample_motion(retarget(read_bvh(BANDAI_DIR / "dataset-1_walk_happy_002.bvh")), FPS)


def _rms_velocity(path: np.ndarray, truth: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((np.diff(path, axis=0) - np.diff(truth, axis=0)) ** 2, axis=-1))) * FPS)


@pytest.mark.parametrize("fps", [24.0, 30.0, 60.0])
def test_the_operator_derives_a_path_s_acceleration_as_calibration_filters_a_watch_s(fps):
    path = np.random.default_rng(0).normal(size=(150, 3))
    one_frame = second_difference(150, fps) @ path
    np.testing.assert_allclose(acceleration_operator(150, fps) @ path,
                               dataset.measured_acceleration_as_trained(one_frame, fps), atol=1e-9)


def test_inside_a_take_the_operator_is_training_s_derivation():
    positions = np.random.default_rng(0).normal(size=(120, 22, 3))
    inner = slice(8, -8)  # at the ends training shrinks its average; calibration reads frames past them
    np.testing.assert_allclose((acceleration_operator(120, FPS) @ positions[:, WRISTS[1]])[inner],
                               dataset.wrist_acceleration(positions, FPS)[inner, 1], atol=1e-9)


def test_a_fast_wobble_is_taken_out_and_a_slow_offset_left_to_f_est():
    """Above about half a hertz the watch decides the path, below it F_est does."""
    truth = _walk().joint_positions()[:, WRISTS]
    acceleration = dataset.wrist_acceleration(_walk().joint_positions(), FPS)
    t = np.arange(len(truth))[:, None, None] / FPS
    wobble = 0.04 * np.sin(2 * np.pi * 2.0 * t) * np.array([1.0, 0.5, 0.2])
    fitted = watch_paths(truth + wobble, acceleration, FPS)
    assert _rms_velocity(fitted, truth) < 0.3 * _rms_velocity(truth + wobble, truth)
    drift = 0.05 * np.sin(2 * np.pi * 0.05 * t) * np.array([1.0, 1.0, 0.0])
    kept = watch_paths(truth + drift, acceleration, FPS) - truth
    assert np.median(np.linalg.norm(kept, axis=-1) / np.linalg.norm(drift, axis=-1).clip(1e-3)) > 0.8


def test_frames_past_a_watch_s_recording_keep_f_est_s_wrist():
    """Calibration holds a watch's last value beyond its recording; a held acceleration says nothing."""
    truth = _walk().joint_positions()[:, WRISTS]
    acceleration = dataset.wrist_acceleration(_walk().joint_positions(), FPS)
    end = len(truth) // 2
    acceleration[end:, 0] = acceleration[end - 1, 0]
    t = np.arange(len(truth))[:, None] / FPS
    estimated = truth + 0.03 * np.sin(2 * np.pi * 2.0 * t)[:, None]
    fitted = watch_paths(estimated, acceleration, FPS)
    beyond = slice(end + 15, None)
    assert np.abs(fitted[beyond, 0] - estimated[beyond, 0]).max() < 0.005
    assert _rms_velocity(fitted[beyond, 1], truth[beyond, 1]) < 0.3 * _rms_velocity(estimated[beyond, 1], truth[beyond, 1])


def test_a_dropout_calibration_marked_keeps_f_est_s_wrist_and_the_other_frames_are_fitted():
    """Over a Bluetooth dropout the app repeats a sample, and after the filter the values no longer
    repeat; calibration marks those frames (``wrist_acc_measured``), and the fit leaves them to F_est."""
    truth = _walk().joint_positions()[:, WRISTS]
    t = np.arange(len(truth))[:, None] / FPS
    held = slice(60, 75)
    frames = len(truth)
    true_acceleration = acceleration_at(truth.reshape(frames, -1), FPS, np.arange(frames) / FPS, 1.0 / FPS).reshape(frames, 2, 3)
    true_acceleration[held, 0] = true_acceleration[held.start - 1, 0]
    acceleration = dataset.measured_acceleration_as_trained(true_acceleration, FPS)
    estimated = truth + 0.03 * np.sin(2 * np.pi * 2.0 * t)[:, None]
    share = np.zeros((frames, 2))
    share[held, 0] = 1.0  # frames 60-74 hold frame 59's sample
    measured = ~unmeasured(share, FPS)
    assert measured[:, 1].all() and not measured[held.start + 2:held.stop - 2, 0].any()
    blind, marked = watch_paths(estimated, acceleration, FPS), watch_paths(estimated, acceleration, FPS, measured)
    inside = slice(held.start - 4, held.stop + 4)
    # Fitted as measured, the held value throws the wrist 19 cm off (F_est's own: 5 cm); marked, 5 cm.
    worst = {name: np.linalg.norm(p[inside, 0] - truth[inside, 0], axis=-1).max()
             for name, p in (("estimated", estimated), ("blind", blind), ("marked", marked))}
    assert worst["marked"] < 1.3 * worst["estimated"] and worst["blind"] > 2.5 * worst["estimated"], worst
    np.testing.assert_array_equal(marked[:, 1], blind[:, 1])
    outside = slice(held.stop + 30, None)
    assert _rms_velocity(marked[outside, 0], truth[outside, 0]) < 0.3 * _rms_velocity(estimated[outside, 0], truth[outside, 0])


def test_the_arms_reach_the_watches_paths_and_nothing_else_moves():
    motion = _walk()
    truth = motion.joint_positions()
    acceleration = dataset.wrist_acceleration(truth, FPS)
    followed = reach_end_effectors(motion, None, acceleration + 0.3 * np.sin(np.arange(motion.num_frames) / 3.0)[:, None, None])
    moved = np.linalg.norm(followed.joint_positions() - truth, axis=-1).max(axis=0)
    arms = {WRISTS[0], WRISTS[1], WRISTS[0] - 2, WRISTS[1] - 2}  # the wrists and the elbows
    assert all(moved[j] < 1e-9 for j in range(22) if j not in arms)
    assert moved[WRISTS[0]] > 0.005



def test_a_glitching_sample_moves_the_wrist_at_most_the_cap():
    """One sample of 100 m/s² (a watch knocked against a table) would throw the wrist half a metre."""
    truth = _walk().joint_positions()[:, WRISTS]
    acceleration = dataset.wrist_acceleration(_walk().joint_positions(), FPS)
    acceleration[60, 0] += [100.0, 0.0, 0.0]
    moved = np.linalg.norm(watch_paths(truth, acceleration, FPS) - truth, axis=-1)
    assert 0.1 < moved[:, 0].max() <= MAX_CORRECTION_M
    assert moved[:, 1].max() < 0.01
