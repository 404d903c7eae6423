"""GoPro stabilisation: detection from IORI, the composition order chosen by the data, the warning."""

import numpy as np
import pytest

from mee_addon import rotations as rot
from mee_addon.capture import gpmf
from mee_addon.capture.stabilisation import (
    CONVENTIONS,
    body_from_image,
    choose_convention,
    image_orientation,
    stabilisation_warning,
)

RNG = np.random.default_rng(11)
FRAMES = 300


def _smooth_rotations(amplitude_deg: float) -> np.ndarray:
    """A head-like wandering orientation: a few slow sinusoids on each rotation axis."""
    t = np.arange(FRAMES) / 30.0
    rotvec = np.zeros((FRAMES, 3))
    for axis in range(3):
        for _ in range(3):
            rotvec[:, axis] += np.sin(2 * np.pi * RNG.uniform(0.1, 0.8) * t + RNG.uniform(0, 2 * np.pi))
    return rot.axis_angle_to_quat(rotvec * np.radians(amplitude_deg) / 3.0)


@pytest.fixture(scope="module")
def sequences():
    body = _smooth_rotations(40.0)  # CORI: a walking, looking-around head
    turn = _smooth_rotations(8.0)  # IORI: the image turned against the body, as HyperSmooth does
    return body, turn


@pytest.mark.parametrize("truth", list(CONVENTIONS))
def test_the_composition_is_read_off_the_data(sequences, truth):
    body, turn = sequences
    image = image_orientation(body, turn, truth)
    noise = rot.axis_angle_to_quat(RNG.normal(scale=np.radians(0.1), size=(FRAMES, 3)))
    solved = rot.quat_multiply(rot.axis_angle_to_quat(np.array([0.4, 0.1, -2.0])), rot.quat_multiply(image, noise))
    pairs = np.stack([np.arange(0, FRAMES - 30, 5), np.arange(30, FRAMES, 5)], axis=1)
    check = choose_convention(solved, body, turn, pairs)
    assert check.best == truth
    assert check.median_error_deg[truth] < 0.2
    assert check.median_error_deg["cori alone"] > 3 * check.median_error_deg[truth]
    recovered = body_from_image(image, turn, check.best)
    assert np.degrees(rot.quat_angle(recovered, body)).max() < 1e-6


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
