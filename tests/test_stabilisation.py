"""GoPro stabilisation: detection from IORI, the reading and axes chosen by the data, the warning."""

import numpy as np
import pytest

from mee_addon import rotations as rot
from mee_addon.capture import gpmf
from mee_addon.capture.stabilisation import (
    AXES_CANDIDATES,
    CONVENTIONS,
    check_convention,
    comparison_pairs,
    image_from_body,
    image_orientation,
    stabilisation_warning,
)

FRAMES = 300
FPS = 30.0


def _wandering(rng: np.random.Generator, amplitude_deg: float) -> np.ndarray:
    """A head-like wandering orientation: a few slow sinusoids on each rotation axis."""
    t = np.arange(FRAMES) / FPS
    rotvec = np.zeros((FRAMES, 3))
    for axis in range(3):
        for _ in range(3):
            rotvec[:, axis] += np.sin(2 * np.pi * rng.uniform(0.1, 0.8) * t + rng.uniform(0, 2 * np.pi))
    return rot.axis_angle_to_quat(rotvec * np.radians(amplitude_deg) / 3.0)


def _in_axes(q: np.ndarray, axes: np.ndarray) -> np.ndarray:
    return rot.matrix_to_quat(axes @ rot.quat_to_matrix(q) @ axes.T)


def _solved(image_q: np.ndarray, axes: np.ndarray, rng: np.random.Generator, noise_deg: float = 0.1) -> np.ndarray:
    """What SLAM would give: the image orientations in OpenCV axes, in its own world, with noise."""
    noise = rot.axis_angle_to_quat(rng.normal(scale=np.radians(noise_deg), size=(FRAMES, 3)))
    world = rot.axis_angle_to_quat(np.array([0.4, 0.1, -2.0]))
    return rot.quat_multiply(world, rot.quat_multiply(_in_axes(image_q, axes), noise))


def _pairs() -> np.ndarray:
    return comparison_pairs(np.ones(FRAMES, bool), np.zeros(FRAMES, int), FPS)


@pytest.mark.parametrize("truth", list(CONVENTIONS))
@pytest.mark.parametrize("axes_index", [0, 7, 19])
def test_the_reading_and_axes_are_read_off_the_data(truth, axes_index):
    rng = np.random.default_rng(11 + axes_index)
    body, turn = _wandering(rng, 40.0), _wandering(rng, 8.0)  # CORI: a looking-around head; IORI: HyperSmooth's turn
    axes = AXES_CANDIDATES[axes_index]
    solved = _solved(image_orientation(body, turn, truth), axes, rng)
    check = check_convention(solved, body, turn, _pairs())
    assert check.best == truth
    np.testing.assert_array_equal(check.axes, axes)
    assert check.decisive and check.error_deg < 0.4  # the 0.1° per-axis noise on two frames
    assert check.angle_error_deg["cori alone"] > 3 * check.angle_error_deg[truth]
    # The body from the image: R_body = R_image @ turn.T, equal to CORI in OpenCV axes up to the world.
    turned = image_from_body(body, turn, truth, check.axes)
    exact = _solved(image_orientation(body, turn, truth), axes, rng, noise_deg=0.0)
    R_body = rot.quat_to_matrix(exact) @ np.swapaxes(turned, 1, 2)
    invert = CONVENTIONS[truth][0]
    true_body = rot.quat_to_matrix(_in_axes(rot.quat_conjugate(body) if invert else body, axes))
    offsets = R_body @ np.swapaxes(true_body, 1, 2)  # world from world: one constant rotation
    spread = np.degrees(rot.matrix_angle(offsets, offsets[:1]))
    assert spread.max() < 1e-3


def test_a_head_that_hardly_turns_is_not_decisive():
    rng = np.random.default_rng(5)
    body, turn = _wandering(rng, 0.3), _wandering(rng, 0.2)
    solved = _solved(image_orientation(body, turn, "cori*iori"), AXES_CANDIDATES[0], rng)
    assert not check_convention(solved, body, turn, _pairs()).decisive


def test_with_stabilisation_off_the_axes_are_still_found_and_the_readings_tie():
    rng = np.random.default_rng(8)
    body = _wandering(rng, 40.0)
    still = np.tile([0.0, 0.0, 0.0, 1.0], (FRAMES, 1))  # IORI of a GoPro with HyperSmooth off
    solved = _solved(body, AXES_CANDIDATES[5], rng)
    check = check_convention(solved, body, still, _pairs())
    np.testing.assert_array_equal(check.axes, AXES_CANDIDATES[5])
    assert check.axes_decisive and not check.decisive  # cori*iori and cori*iori^-1 undo the same nothing


def test_pairs_stay_inside_one_set_of_coordinates():
    usable = np.ones(90, bool)
    usable[40] = False
    segment = np.where(np.arange(90) < 60, 0, 1)
    pairs = comparison_pairs(usable, segment, FPS)
    assert np.all(pairs[:, 1] - pairs[:, 0] == 30)
    assert not np.isin(40, pairs) and np.all(segment[pairs[:, 0]] == segment[pairs[:, 1]])
    assert len(pairs) == 29  # starts 0..29 but 10 (ends on 40); later starts end in segment 1


def test_iori_decides_stabilisation_when_the_settings_do_not():
    identity = np.tile([0.0, 0.0, 0.0, 1.0], (50, 1))
    turned = identity.copy()
    turned[20] = rot.axis_angle_to_quat(np.radians([0.0, 2.0, 0.0]))
    assert gpmf.stabilisation({}, identity) is False
    assert gpmf.stabilisation({}, turned) is True
    assert gpmf.stabilisation({}) is None
    assert gpmf.stabilisation({"EISE": "N"}, turned) is False  # the camera's own word wins


def test_stabilised_video_without_iori_gets_a_warning():
    message = stabilisation_warning(True, {"ACCL": {}, "GYRO": {}})
    assert "stabilisation" in message and "off" in message and "several degrees" in message
    assert stabilisation_warning(True, {"IORI": {}}) is None
    assert stabilisation_warning(None, {}) is None
