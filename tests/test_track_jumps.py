"""A camera track that jumps further between frames than a head can move (``calibration.track_jumps``):
the jump's frames are lost, and a track that went on elsewhere is joined back by the gyro and the walk."""

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from test_model_bridge import FPS, camera_gyro, walk_orientation, walk_position

from mee_addon.calibration.camera_alignment import CameraTrack
from mee_addon.calibration.model_bridge import join_models
from mee_addon.calibration.track_jumps import split_at_jumps

FRAMES = 300
JUMP = slice(200, 218)  # 0.6 s of frames that wander off
BOARD = np.arange(FRAMES) < 60  # where the placements are


def jumped_walk(ghost: bool) -> tuple[CameraTrack, np.ndarray]:
    """A walk's track whose frames in JUMP fly metres off; with ``ghost`` the rest of the walk
    follows 12 m away and turned 20° (COLMAP's second copy of the street), else it comes back."""
    t = np.arange(FRAMES) / FPS
    p_true = walk_position(t)
    p_wc = p_true.copy()
    rng = np.random.default_rng(5)
    p_wc[JUMP] += rng.normal(0.0, 3.0, size=(JUMP.stop - JUMP.start, 3))
    if ghost:
        turn = Rotation.from_euler("z", 20.0, degrees=True).as_matrix()
        p_wc[JUMP.stop:] = (p_true[JUMP.stop:] - p_true[JUMP.stop]) @ turn.T + p_true[JUMP.stop] + [2.0, -12.0, 0.3]
    R_wc = walk_orientation(t)
    if ghost:
        R_wc[JUMP.stop:] = turn @ R_wc[JUMP.stop:]
    track = CameraTrack(t, R_wc, p_wc, np.full(FRAMES, 2), np.eye(3), np.zeros(FRAMES, int))
    return track, p_true


def test_a_jump_that_comes_back_only_loses_its_frames():
    track, _ = jumped_walk(ghost=False)
    cut, jumps = split_at_jumps(track, 0, 1.0, BOARD)
    assert len(jumps) == 1 and jumps[0].rejoined and jumps[0].model_after == 0 and jumps[0].fastest_ms > 50
    assert not cut.tracked[JUMP].any()
    assert cut.tracked[:JUMP.start].all() and cut.tracked[JUMP.stop:].all()
    assert (cut.segment[cut.tracked] == 0).all()


def test_a_track_that_went_on_elsewhere_becomes_a_model_joined_back_where_the_walk_went():
    track, p_true = jumped_walk(ghost=True)
    cut, jumps = split_at_jumps(track, 0, 1.0, BOARD)
    assert [(j.rejoined, j.model_after) for j in jumps] == [(False, 1)]
    assert jumps[0].from_s == pytest.approx((JUMP.start - 1) / FPS, abs=1.5 / FPS)
    assert jumps[0].to_s == pytest.approx(JUMP.stop / FPS, abs=1.5 / FPS)
    after = np.arange(JUMP.stop, FRAMES)
    assert (cut.segment[after] == 1).all() and (cut.segment[:JUMP.start] == 0).all()
    joined, bridges = join_models(cut, 0, camera_gyro(FRAMES / FPS), metres_per_unit=1.0)
    assert [b.to_json()["joined"] for b in bridges] == [True]
    before = np.linalg.norm(track.p_wc[after] - p_true[after], axis=1)
    error = np.linalg.norm(joined.p_wc[after] - p_true[after], axis=1)
    assert before.min() > 10.0 and error.max() < 0.1  # 12 m off before, centimetres after


def test_the_part_with_the_board_keeps_the_aligned_models_number():
    track, _ = jumped_walk(ghost=True)
    board_late = np.arange(FRAMES) >= 240
    cut, jumps = split_at_jumps(track, 0, 1.0, board_late)
    assert (cut.segment[JUMP.stop:] == 0).all() and (cut.segment[:JUMP.start] == 1).all()
    assert jumps[0].model_after == 0


def test_a_run_jogging_at_four_metres_a_second_with_slams_jitter_is_left_alone():
    track, _ = jumped_walk(ghost=False)
    t = track.time_s
    rng = np.random.default_rng(2)
    run = np.column_stack([4.0 * t, np.zeros_like(t), 1.6 + 0.05 * np.sin(2 * np.pi * 2.8 * t)]) + rng.normal(0, 0.02, (FRAMES, 3))
    cut, jumps = split_at_jumps(dataclasses.replace(track, p_wc=run), 0, 1.0, BOARD)
    assert jumps == [] and cut is not None and cut.tracked.all()
