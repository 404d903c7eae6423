"""The head camera's orientation turned by its own gyro where tracking's drifts in a turn
(``calibration.camera_turns``): a walk turning left through 90°, tracked with the drift a map
builds up in such a turn, and the camera's gyro with a GoPro's bias, noise and lag."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mee_addon.calibration.camera_turns import gyro_turned
from mee_addon.capture.video import TelemetryStream
from mee_addon.rotations import matrix_angle

FPS = 30.0
SECONDS = 40.0
GYRO_HZ = 200.0
BIAS = np.radians([0.3, -0.6, 0.4])  # rad/s, a GoPro's


def true_orientation(t: np.ndarray) -> np.ndarray:
    """Standing, then from 30 s a 90° turn to the left over 4 s, the head nodding with the steps."""
    level = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])  # looking along +y, upright
    turn = np.radians(90.0) * np.clip((t - 30.0) / 4.0, 0.0, 1.0)
    yaw = Rotation.from_euler("z", turn[:, None]).as_matrix()
    nod = Rotation.from_euler("x", np.radians(3.0) * np.sin(2 * np.pi * 1.8 * t)[:, None]).as_matrix()
    return yaw @ level @ nod


def tracked(t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """What a map gives: 2.5° of yaw lost through the turn, and 0.1° of noise a frame."""
    lost = np.radians(-2.5) * np.clip((t - 30.0) / 4.0, 0.0, 1.0)
    drift = Rotation.from_euler("z", lost[:, None]).as_matrix()
    noise = Rotation.from_rotvec(rng.normal(0.0, np.radians(0.1), (len(t), 3))).as_matrix()
    return drift @ true_orientation(t) @ noise


def camera_gyro(rng: np.random.Generator, lag_s: float = 0.0, extra_yaw_deg_s: float = 0.0) -> TelemetryStream:
    """The camera's gyro (rad/s, camera axes): its bias and noise, read ``lag_s`` late; with
    ``extra_yaw_deg_s``, a camera turning under a picture held still by a gimbal."""
    t = np.arange(-0.5, SECONDS + 0.5, 1 / GYRO_HZ)
    R = true_orientation(t)
    rates = Rotation.from_matrix(np.einsum("tji,tjk->tik", R[:-1], R[1:])).as_rotvec() * GYRO_HZ
    rates += BIAS + rng.normal(0.0, 0.005, rates.shape)
    rates[:, 1] += np.radians(extra_yaw_deg_s)
    return TelemetryStream("GYRO", 0.5 * (t[1:] + t[:-1]) + lag_s, rates, "rad/s", None, "ZXY", "camera")


@pytest.fixture()
def walk():
    rng = np.random.default_rng(3)
    t = np.arange(int(SECONDS * FPS)) / FPS
    return t, true_orientation(t), tracked(t, rng), rng


def _errors_deg(R: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Each frame's angle from the truth after the one rotation that best aligns the two (the
    world alignment calibration does), as the head's error is measured."""
    offset = Rotation.from_matrix(truth @ np.swapaxes(R, 1, 2)).mean().as_matrix()
    return np.degrees(matrix_angle(offset @ R, truth))


def test_the_gyro_carries_the_turn_the_map_lost(walk):
    t, truth, slam, rng = walk
    turned, record = gyro_turned(t, slam, np.ones(len(t), bool), camera_gyro(rng))
    assert record["used"] is True and record["lag_ms"] == 0.0
    assert np.allclose(np.radians(record["bias_deg_s"]), BIAS, atol=np.radians(0.03))
    after = t >= 34.0
    # Tracking is 2.5° off in yaw after the turn (less the alignment's share of it); the gyro's is not.
    assert np.median(_errors_deg(slam, truth)[after]) > 1.5
    assert np.median(_errors_deg(turned, truth)[after]) < 0.4 and _errors_deg(turned, truth).max() < 0.8


def test_frames_tracking_lost_get_the_gyro_s_turn(walk):
    t, truth, slam, rng = walk
    lost = (t > 31.0) & (t < 32.5)  # in the middle of the turn
    held = slam.copy()
    held[lost] = slam[np.flatnonzero(lost)[0] - 1]  # what a track holds over frames it lost
    turned, record = gyro_turned(t, held, ~lost, camera_gyro(rng))
    assert record["used"] is True and _errors_deg(turned, truth)[lost].max() < 0.8


def test_a_late_gyro_is_read_on_the_picture_s_clock(walk):
    t, truth, slam, rng = walk
    turned, record = gyro_turned(t, slam, np.ones(len(t), bool), camera_gyro(rng, lag_s=0.015))
    assert record["used"] is True and record["lag_ms"] == pytest.approx(15.0, abs=2.0)
    assert np.median(_errors_deg(turned, truth)[t >= 34.0]) < 0.4


def test_a_gyro_that_does_not_turn_with_the_picture_leaves_the_track_as_it_is(walk):
    """A gimbal holds the picture while the camera body under it yaws 4°/s (the Karma clip)."""
    t, _, slam, rng = walk
    turned, record = gyro_turned(t, slam, np.ones(len(t), bool), camera_gyro(rng, extra_yaw_deg_s=4.0))
    assert record["used"] is False and "does not turn with the picture" in record["why"]
    assert turned is slam
    unchanged, record = gyro_turned(t, slam, np.ones(len(t), bool), None)
    assert unchanged is slam and record == {"used": False, "why": "the video has no camera gyro in known axes"}
