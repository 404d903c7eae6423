"""Reading samples of one clock at the times of another."""

import numpy as np
import pytest

from mee_addon import rotations as rot
from mee_addon.interpolation import Interpolation


def test_linear_values_lie_on_the_line_and_hold_outside_the_span():
    source = np.array([0.0, 0.5, 1.5, 2.0])
    values = np.stack([3.0 * source + 1.0, -source], axis=1)
    at = Interpolation.between(source, [-1.0, 0.0, 0.25, 1.0, 2.0, 9.0])
    got = at.linear(values)
    assert got[:, 0] == pytest.approx([1.0, 1.0, 1.75, 4.0, 7.0, 7.0])
    assert got[:, 1] == pytest.approx([0.0, 0.0, -0.25, -1.0, -2.0, -2.0])


def test_rotations_turn_at_a_constant_rate_between_samples():
    angles = np.radians([0.0, 40.0, 100.0])
    matrices = rot.axis_rotation_matrix("Z", angles)[:, None]  # one joint
    at = Interpolation.between([0.0, 1.0, 2.0], [0.25, 1.5, 2.0])
    got = at.slerp_matrices(matrices)[:, 0]
    turned = np.degrees(rot.matrix_to_euler(got, "ZYX")[:, 0])
    assert turned == pytest.approx([10.0, 70.0, 100.0])


def test_a_sample_time_gives_the_sample_itself():
    rng = np.random.default_rng(0)
    quats = rot.quat_normalize(rng.normal(size=(5, 3, 4)))
    got = Interpolation.between(np.arange(5) / 30.0, np.arange(5) / 30.0).slerp(quats)
    assert np.allclose(np.abs(np.sum(got * quats, axis=-1)), 1.0)
