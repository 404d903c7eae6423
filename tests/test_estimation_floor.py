"""The floor level update of supplement 4.2, one test per rule."""

import numpy as np

from mee_addon.estimation import floor as fl


def _walk(frames: int, sole_z: float = 0.0) -> np.ndarray:
    """Soles (T, 2, 3) of a walk along x, feet 0.2 m apart."""
    sole = np.zeros((frames, 2, 3))
    sole[:, :, 0] = np.linspace(0.0, 3.0, frames)[:, None]
    sole[:, 0, 1], sole[:, 1, 1] = 0.1, -0.1
    sole[:, :, 2] = sole_z
    return sole


def _left_only(frames: int) -> np.ndarray:
    prob = np.zeros((frames, 2))
    prob[:, 0] = 0.9
    return prob


def _patch(centre, z: float, count: int) -> np.ndarray:
    """``count`` points within a few cm of ``centre`` at height ``z``."""
    rng = np.random.default_rng(0)
    pts = np.asarray(centre, float) + rng.uniform(-0.05, 0.05, size=(count, 3))
    pts[:, 2] = z + rng.uniform(-0.005, 0.005, size=count)
    return pts


def test_sparse_cloud_takes_the_sole_height():
    sole = _walk(40, sole_z=0.30)
    floor = fl.update_floor(sole, _left_only(40), points=_patch(sole[0, 0], 0.5, fl.MIN_POINTS - 1))
    assert np.allclose(floor, 0.30)


def test_dense_cloud_gives_the_height_of_the_points_near_the_foot():
    sole = _walk(40, sole_z=0.25)
    points = np.concatenate([_patch(sole[0, 0], 0.31, 30), _patch(sole[0, 0] + [1.0, 0, 0], 0.9, 30)])
    floor = fl.update_floor(sole, _left_only(40), points=points)
    assert abs(floor[0] - 0.31) < 0.01


def test_points_beyond_the_search_radius_do_not_count():
    sole = _walk(40, sole_z=0.25)
    far = _patch(sole[0, 0] + [0.0, 0.0, fl.SEARCH_RADIUS_M + 0.1], 0.25 + fl.SEARCH_RADIUS_M + 0.1, 50)
    floor = fl.update_floor(sole, _left_only(40), points=far)
    assert np.allclose(floor, 0.25)


def test_contact_needs_probability_above_the_threshold():
    sole = _walk(40, sole_z=0.3)
    prob = np.full((40, 2), 0.0)
    prob[:, 0] = fl.CONTACT_THRESHOLD
    assert np.allclose(fl.update_floor(sole, prob), 0.0)
    prob[:, 0] = fl.CONTACT_THRESHOLD + 0.01
    assert np.allclose(fl.update_floor(sole, prob), 0.3)


def test_rule_1_small_changes_are_ignored():
    assert np.allclose(fl.update_floor(_walk(40, sole_z=fl.MIN_CHANGE_M - 0.01), _left_only(40)), 0.0)
    assert np.allclose(fl.update_floor(_walk(40, sole_z=fl.MIN_CHANGE_M + 0.01), _left_only(40)), fl.MIN_CHANGE_M + 0.01)


def test_rule_2_no_update_while_both_feet_stay_planted():
    frames = 40
    sole = _walk(frames, sole_z=0.3)
    both = np.full((frames, 2), 0.9)
    floor = fl.update_floor(sole, both)
    # Frames 0..4 lack five frames of history, so the first one can update; afterwards the
    # performer stands on both feet throughout and nothing changes even when the soles move.
    assert np.allclose(floor, 0.3)
    sole[10:, :, 2] = 0.8
    assert np.allclose(fl.update_floor(sole, both), 0.3)
    # One foot lifting for a frame ends the steady stance: at frame 30 the floor may follow again.
    lifted = both.copy()
    lifted[30, 1] = 0.1
    updated = fl.update_floor(sole, lifted)
    assert np.allclose(updated[:25], 0.3) and np.isclose(updated[-1], 0.8)
    assert fl.both_feet_steady(both > 0.5, 10) and not fl.both_feet_steady(lifted > 0.5, 27)


def test_rule_3_at_most_one_update_every_25_frames():
    frames = 80
    sole = _walk(frames)
    sole[:, :, 2] = np.where(np.arange(frames) < 10, 0.2, 0.6)[:, None]
    floor = fl.update_floor(sole, _left_only(frames))
    first_change = np.flatnonzero(np.diff(floor))
    assert np.isclose(floor[0], 0.2)
    assert first_change[0] + 1 == fl.MIN_INTERVAL_FRAMES  # frame 25, not frame 10
    assert np.isclose(floor[-1], 0.6)


def test_initial_floor_holds_without_contacts():
    assert np.allclose(fl.update_floor(_walk(30, 0.5), np.zeros((30, 2)), initial=0.2), 0.2)


def test_the_floor_reads_the_aligned_models_points_and_those_joined_to_it(tmp_path):
    """Model 1 is the one the board aligned though model 0 mapped more points; model 2 was
    joined to it across a gap; model 3 was not, and its points would land anywhere."""
    import json

    from mee_addon.stages.estimate import world_points
    from mee_addon.tracking.ply import write_ply

    shift = {"scale": 2.0, "R": np.eye(3).tolist(), "t": [10.0, 0.0, 0.0]}
    points = {0: [[5.0, 5.0, 5.0]] * 4, 1: [[1.0, 0.0, 0.0]], 2: [[0.0, 1.0, 0.0]], 3: [[7.0, 7.0, 7.0]]}
    xyz = np.array([p for pts in points.values() for p in pts], float)
    segment = np.array([m for m, pts in points.items() for _ in pts], np.int16)
    write_ply(tmp_path / "points.ply", xyz, np.zeros((len(xyz), 3), np.uint8), segment)
    camera = {"world_from_slam": {"scale": 1.0, "R": np.eye(3).tolist(), "t": [0.0, 0.0, 1.0]}, "slam_model": 1,
              "other_models": [{"model": 2, "joined": True, "main_from_model": shift},
                               {"model": 3, "joined": False, "reason": "the gap is too long"}]}
    calibration = tmp_path / "calibration.json"
    calibration.write_text(json.dumps({"segments": {}, "performance_start": 0, "camera": camera}))
    assert world_points(tmp_path).tolist() == [[1.0, 0.0, 1.0], [10.0, 2.0, 1.0]]
    # A calibration from before it named its model held for the model that mapped the most.
    older = {"world_from_slam": camera["world_from_slam"]}
    calibration.write_text(json.dumps({"segments": {}, "performance_start": 0, "camera": older}))
    assert world_points(tmp_path).tolist() == [[5.0, 5.0, 6.0]] * 4
    # One aligned to a model that kept no points has no floor to read.
    camera["slam_model"] = 4
    calibration.write_text(json.dumps({"segments": {}, "performance_start": 0, "camera": camera}))
    assert world_points(tmp_path).tolist() == [[10.0, 2.0, 1.0]]
    camera["other_models"] = []
    calibration.write_text(json.dumps({"segments": {}, "performance_start": 0, "camera": camera}))
    assert world_points(tmp_path) is None
