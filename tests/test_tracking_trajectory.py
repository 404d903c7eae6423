"""Gap filling and loss reporting of the trajectory, on hand-made registrations."""

from __future__ import annotations

import numpy as np
import pytest

from mee_addon import rotations as rot
from mee_addon.tracking.register import Registration
from mee_addon.tracking.trajectory import INTERPOLATED, LOST, SOLVED, build_trajectory, runs


def _registration(n: int) -> Registration:
    """A camera turning 1 degree a frame about its y axis while moving along x."""
    R_wc = rot.axis_rotation_matrix("Y", np.radians(np.arange(n)))
    p_wc = np.column_stack([np.arange(n) * 0.01, np.zeros(n), np.zeros(n)])
    R_cw = np.swapaxes(R_wc, 1, 2)
    t_cw = -np.einsum("nij,nj->ni", R_cw, p_wc)
    return Registration(R_cw, t_cw, np.zeros(n, int), np.ones(n, bool), np.full(n, 100))


def test_short_gaps_are_interpolated_exactly_for_steady_motion():
    reg = _registration(40)
    reg.solved[10:14] = False
    traj = build_trajectory(reg, fps=30.0)
    assert traj.spans(INTERPOLATED) == [(10, 13)]
    assert np.all(traj.status[:10] == SOLVED)
    assert np.allclose(traj.p_wc[12], [0.12, 0, 0])
    assert np.degrees(rot.matrix_angle(traj.R_wc[12], rot.axis_rotation_matrix("Y", np.radians(12.0)))) < 1e-6


def test_long_gaps_ends_and_segment_changes_stay_lost():
    reg = _registration(80)
    reg.solved[:3] = False  # before the first pose
    reg.solved[20:40] = False  # longer than the interpolation limit
    reg.solved[60:62] = False
    reg.segment[62:] = 1  # the pose after the gap is in another model
    traj = build_trajectory(reg, fps=30.0)
    assert traj.spans(LOST) == [(0, 2), (20, 39), (60, 61)]
    assert np.all(traj.segment[traj.status == LOST] == -1)
    assert [(s["segment"], s["first_frame"], s["last_frame"]) for s in traj.segments()] == [(0, 3, 59), (1, 62, 79)]


def test_runs():
    assert runs(np.array([1, 1, 0, 1, 0, 0, 1], bool)) == [(0, 1), (3, 3), (6, 6)]
    assert runs(np.zeros(3, bool)) == []


def test_orientation_errors_ignore_the_world_frame_and_the_positions():
    from mee_addon.tracking.accuracy import orientation_errors

    rng = np.random.default_rng(4)
    truth = rot.quat_to_matrix(rot.axis_angle_to_quat(rng.normal(scale=1.0, size=(200, 3))))
    noise = rot.quat_to_matrix(rot.axis_angle_to_quat(rng.normal(scale=np.radians(0.2), size=(200, 3))))
    world = rot.axis_rotation_matrix("Z", 2.0) @ rot.axis_rotation_matrix("X", 0.4)
    solved = world.T @ truth @ noise
    errors = orientation_errors(solved, truth, np.ones(200, bool))
    assert np.median(errors) == pytest.approx(np.median(np.degrees(rot.matrix_angle(noise, np.eye(3)))), abs=0.03)
    turned = solved.copy()
    turned[100:] = turned[100:] @ rot.axis_rotation_matrix("Y", np.radians(3.0))  # half the take turned 3 degrees
    assert np.median(orientation_errors(turned, truth, np.ones(200, bool))[100:]) > 1.0
