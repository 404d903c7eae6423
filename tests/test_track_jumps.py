"""A camera track that jumps further between frames than a head can move (``calibration.track_jumps``):
the jump's frames are lost, and a track that went on elsewhere is joined back by the gyro and the walk,
or kept as it was where it cannot be."""

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from test_model_bridge import FPS, camera_gyro, walk_orientation, walk_position

from mee_addon.calibration import checks
from mee_addon.calibration.camera_alignment import CameraTrack
from mee_addon.calibration.model_bridge import join_models
from mee_addon.calibration.track_jumps import made_by_jumps, settle_jumps, split_at_jumps

FRAMES = 300
JUMP = slice(200, 218)  # 0.6 s of frames that wander off
BOARD = (np.arange(FRAMES) >= 30) & (np.arange(FRAMES) < 60)  # where the placements are
#: The map's units: a metre is 4 of them, as an aligned map's scale of 0.25 says.
METRES_PER_UNIT = 0.25
#: The first 20 frames are a model COLMAP started on its own (number 1), so new parts are 2 on.
OWN_START = 20


def jumped_walk(ghost: bool) -> tuple[CameraTrack, np.ndarray]:
    """A walk's track (in map units) whose frames in JUMP fly metres off; with ``ghost`` the rest
    of the walk follows 12 m away and turned 20° (COLMAP's second copy of the street), else it
    comes back. Its first OWN_START frames are in a model of their own."""
    t = np.arange(FRAMES) / FPS
    p_true = walk_position(t)
    p_wc, R_wc = p_true.copy(), walk_orientation(t)
    p_wc[JUMP] += np.random.default_rng(5).normal(0.0, 3.0, size=(JUMP.stop - JUMP.start, 3))
    if ghost:
        turn = Rotation.from_euler("z", 20.0, degrees=True).as_matrix()
        p_wc[JUMP.stop:] = (p_true[JUMP.stop:] - p_true[JUMP.stop]) @ turn.T + p_true[JUMP.stop] + [2.0, -12.0, 0.3]
        R_wc[JUMP.stop:] = turn @ R_wc[JUMP.stop:]
    segment = np.where(np.arange(FRAMES) < OWN_START, 1, 0)
    track = CameraTrack(t, R_wc, p_wc / METRES_PER_UNIT, np.full(FRAMES, 2), np.eye(3), segment)
    return track, p_true / METRES_PER_UNIT


def test_a_jump_that_comes_back_only_loses_its_frames():
    track, _ = jumped_walk(ghost=False)
    cut, jumps = split_at_jumps(track, 0, METRES_PER_UNIT, BOARD)
    assert [(j.outcome, j.moved_model) for j in jumps] == [("interpolated", None)]
    assert jumps[0].fastest_ms > 50
    assert (jumps[0].from_s, jumps[0].to_s) == ((JUMP.start - 1) / FPS, JUMP.stop / FPS)
    assert not cut.tracked[JUMP].any()
    assert (cut.segment[OWN_START:JUMP.start] == 0).all() and (cut.segment[JUMP.stop:] == 0).all()
    assert (cut.segment[:OWN_START] == 1).all()  # COLMAP's own other model is left alone


def test_a_track_that_went_on_elsewhere_becomes_a_model_joined_back_where_the_walk_went():
    track, p_true = jumped_walk(ghost=True)
    cut, jumps = split_at_jumps(track, 0, METRES_PER_UNIT, BOARD)
    assert [(j.outcome, j.moved_side, j.moved_model) for j in jumps] == [("kept", "after", 2)]
    after = np.arange(JUMP.stop, FRAMES)
    assert not cut.tracked[JUMP].any() and (cut.segment[after] == 2).all() and (cut.segment[OWN_START:JUMP.start] == 0).all()
    joined, bridges = join_models(cut, 0, camera_gyro(FRAMES / FPS), METRES_PER_UNIT)
    joined, jumps = settle_jumps(joined, 0, jumps, bridges)
    assert jumps[0].outcome == "joined" and made_by_jumps(jumps) == {2}
    before = np.linalg.norm(track.p_wc[after] - p_true[after], axis=1) * METRES_PER_UNIT
    error = np.linalg.norm(joined.p_wc[after] - p_true[after], axis=1) * METRES_PER_UNIT
    assert (joined.segment[after] == 0).all()
    assert before.min() > 10.0 and error.max() < 0.1  # 12 m off before, centimetres after


def test_the_part_with_the_board_keeps_the_aligned_models_number_and_the_part_before_joins_backwards():
    track, p_true = jumped_walk(ghost=True)
    board_late = np.arange(FRAMES) >= 240
    cut, jumps = split_at_jumps(track, 0, METRES_PER_UNIT, board_late)
    assert [(j.outcome, j.moved_side, j.moved_model) for j in jumps] == [("kept", "before", 2)]
    assert (cut.segment[JUMP.stop:] == 0).all() and (cut.segment[OWN_START:JUMP.start] == 2).all()
    joined, bridges = join_models(cut, 0, camera_gyro(FRAMES / FPS), METRES_PER_UNIT)
    joined, jumps = settle_jumps(joined, 0, jumps, bridges)
    assert jumps[0].outcome == "joined"
    # The aligned part is the ghost: the part before lands where the ghost walk came from.
    ghost_start = track.p_wc[JUMP.stop]
    assert np.linalg.norm(joined.p_wc[JUMP.start - 1] - ghost_start) * METRES_PER_UNIT < 2.0


def test_a_second_jump_that_lands_back_on_the_map_drops_the_excursion_and_goes_on_in_the_boards_model():
    track, p_true = jumped_walk(ghost=True)
    home = slice(255, 263)  # 0.27 s of wandering, then the map takes over again where the walk is
    p_wc = track.p_wc.copy()
    p_wc[home] += np.random.default_rng(6).normal(0.0, 3.0, size=(home.stop - home.start, 3)) / METRES_PER_UNIT
    p_wc[home.stop:] = p_true[home.stop:]
    cut, jumps = split_at_jumps(dataclasses.replace(track, p_wc=p_wc), 0, METRES_PER_UNIT, BOARD)
    assert [(j.outcome, j.moved_side, j.moved_model) for j in jumps] == [("dropped", "after", None), ("returned", "", None)]
    assert (jumps[1].from_s, jumps[1].to_s) == ((home.start - 1) / FPS, home.stop / FPS)
    assert not cut.tracked[JUMP.start:home.stop].any() and cut.tracked[JUMP.start - 1]
    assert (cut.segment[home.stop:] == 0).all() and (cut.segment[OWN_START:JUMP.start] == 0).all()
    np.testing.assert_array_equal(cut.p_wc[home.stop:], p_true[home.stop:])
    joined, bridges = join_models(cut, 0, camera_gyro(FRAMES / FPS), METRES_PER_UNIT)
    assert [b.model for b in bridges] == [1]  # only COLMAP's own other model is left to join
    away, back = checks.track_jumps([j.to_json() for j in jumps])
    assert f"came back where the walk was at {(JUMP.start - 1) / FPS:.2f} s, before an earlier jump" in back.message
    assert "the frames after it were dropped with it (the track came back from them)" in away.message


def test_a_return_past_the_board_is_not_taken_the_board_keeps_its_part():
    track, p_true = jumped_walk(ghost=True)
    home = slice(255, 263)
    p_wc = track.p_wc.copy()
    p_wc[home] += np.random.default_rng(6).normal(0.0, 3.0, size=(home.stop - home.start, 3)) / METRES_PER_UNIT
    p_wc[home.stop:] = p_true[home.stop:]
    board = (np.arange(FRAMES) >= 225) & (np.arange(FRAMES) < 250)  # the placements seen during the "excursion"
    cut, jumps = split_at_jumps(dataclasses.replace(track, p_wc=p_wc), 0, METRES_PER_UNIT, board)
    assert [j.outcome for j in jumps] == ["kept", "kept"]
    assert cut.tracked[board].all() and (cut.segment[board] == 0).all()


def test_without_a_gyro_the_part_across_a_jump_is_kept_as_tracked_and_the_finding_says_so():
    track, _ = jumped_walk(ghost=True)
    cut, jumps = split_at_jumps(track, 0, METRES_PER_UNIT, BOARD)
    joined, bridges = join_models(cut, 0, None, METRES_PER_UNIT)
    joined, jumps = settle_jumps(joined, 0, jumps, bridges)
    assert [(j.outcome, j.reason) for j in jumps] == [("kept", "the video has no camera gyro")]
    np.testing.assert_array_equal(joined.p_wc[JUMP.stop:], track.p_wc[JUMP.stop:])
    assert (joined.segment[JUMP.stop:] == 0).all() and not joined.tracked[JUMP].any()
    finding, = checks.track_jumps([j.to_json() for j in jumps])
    assert "could not be joined back (the video has no camera gyro)" in finding.message
    assert f"between {(JUMP.start - 1) / FPS:.2f} and {JUMP.stop / FPS:.2f} s" in finding.message


def test_a_jog_at_four_metres_a_second_with_slams_jitter_and_one_7_m_s_step_is_left_alone():
    track, _ = jumped_walk(ghost=False)
    t = track.time_s
    rng = np.random.default_rng(2)
    run = np.column_stack([4.0 * t, np.zeros_like(t), 1.6 + 0.05 * np.sin(2 * np.pi * 2.8 * t)]) + rng.normal(0, 0.02, (FRAMES, 3))
    run[150:] += [0.1, 0.0, 0.0]  # 7.3 m/s for one step: the fastest SLAM did on a take that tracked well
    cut, jumps = split_at_jumps(dataclasses.replace(track, p_wc=run / METRES_PER_UNIT), 0, METRES_PER_UNIT, BOARD)
    assert jumps == []
    np.testing.assert_array_equal(cut.status, track.status)


def test_a_frame_alone_past_a_jump_at_the_end_is_dropped_with_it():
    track, _ = jumped_walk(ghost=False)
    p_wc = track.p_wc.copy()
    p_wc[-1] += np.array([0.0, 5.0, 0.0]) / METRES_PER_UNIT
    cut, jumps = split_at_jumps(dataclasses.replace(track, p_wc=p_wc), 0, METRES_PER_UNIT, BOARD)
    assert [j.outcome for j in jumps] == ["interpolated", "dropped"]
    assert not cut.tracked[-1] and cut.tracked[-2]


@pytest.mark.parametrize("outcome", ["interpolated", "returned", "joined", "dropped"])
def test_each_outcome_is_worded(outcome):
    jump = {"from_s": 6.6, "to_s": 7.3, "fastest_ms": 135.5, "outcome": outcome, "moved_side": "after",
            "reason": "too few to join back", "back_to_s": 5.1}
    finding, = checks.track_jumps([jump])
    assert finding.code == "camera_track_jumped" and "136 m/s" in finding.message and "between 6.60 and 7.30 s" in finding.message
