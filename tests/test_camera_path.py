"""The head camera's path with its frame-to-frame motion from its own accelerometer (ACCL)."""

import numpy as np
from scipy.spatial.transform import Rotation

from mee_addon.calibration.camera_path import GRAVITY_MS2, frame_accelerations, with_accelerometer
from mee_addon.capture.video import TelemetryStream

FPS = 30.0
RATE_HZ = 200.0


def _walk(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A head camera walking forward with a bob and a sway, turning slowly: positions, their
    accelerations and the camera's world rotations at times ``t``."""
    w_bob, w_sway = 2 * np.pi * 1.8, 2 * np.pi * 0.9
    p = np.stack([1.2 * t + 0.03 * np.sin(w_sway * t), 0.02 * np.sin(w_sway * t + 1.0), 1.6 + 0.025 * np.sin(w_bob * t)], axis=1)
    a = np.stack([-0.03 * w_sway**2 * np.sin(w_sway * t), -0.02 * w_sway**2 * np.sin(w_sway * t + 1.0),
                  -0.025 * w_bob**2 * np.sin(w_bob * t)], axis=1)
    R = Rotation.from_euler("zx", np.stack([0.3 * t, 0.1 * np.sin(t)], axis=1)).as_matrix()
    return p, a, R


def _accl(duration_s: float, rng: np.random.Generator) -> TelemetryStream:
    """What the camera's accelerometer reads: specific force in its own axes, with a little noise."""
    t = np.arange(0.0, duration_s, 1.0 / RATE_HZ)
    _, a, R = _walk(t)
    force = np.einsum("tji,tj->ti", R, a + [0.0, 0.0, GRAVITY_MS2]) + rng.normal(0.0, 0.08, (len(t), 3))
    return TelemetryStream("ACCL", t, force, "m/s²", "Accelerometer", "ZXY", "camera")


def _velocity_error(path: np.ndarray, truth: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(path - truth, axis=0), axis=-1).mean() * FPS)


def test_each_frame_s_acceleration_is_the_world_s_less_gravity():
    times = np.arange(0.0, 6.0, 1.0 / FPS)
    _, a, R = _walk(times)
    measured, covered = frame_accelerations(_accl(6.1, np.random.default_rng(0)), times, R)
    assert covered[1:-1].all() and not covered[0] and not covered[-1]  # the ends have samples on one side only
    inner = slice(3, -3)
    assert np.abs(measured[inner] - a[inner]).max() < 0.25  # against 2.6 m/s² of bob at its peak
    assert np.abs(measured[inner] - a[inner]).mean() < 0.06


def test_tracking_s_frame_to_frame_noise_is_taken_out_and_where_it_leads_is_kept():
    rng = np.random.default_rng(1)
    times = np.arange(0.0, 10.0, 1.0 / FPS)
    truth, _, R = _walk(times)
    tracked = truth + rng.normal(0.0, 0.01, truth.shape) + [0.10, -0.05, 0.04]  # noise, and an offset no IMU can see
    fused, summary = with_accelerometer(tracked, R, _accl(10.1, rng), times)
    assert summary["used"] and summary["frames_measured"] == len(times) - 2
    assert _velocity_error(fused, truth) < 0.3 * _velocity_error(tracked, truth)
    assert np.allclose(np.median(fused - truth, axis=0), [0.10, -0.05, 0.04], atol=0.005)


def test_without_an_accelerometer_the_tracked_path_stays_and_calibration_says_why():
    times = np.arange(0.0, 2.0, 1.0 / FPS)
    truth, _, R = _walk(times)
    fused, summary = with_accelerometer(truth, R, None, times)
    assert fused is truth and not summary["used"] and "ACCL" in summary["why"]


def test_a_picture_the_camera_stabilised_keeps_the_tracked_path():
    """HyperSmooth turns the picture against the body; its rotations would leak gravity into ACCL."""
    times = np.arange(0.0, 2.0, 1.0 / FPS)
    truth, _, R = _walk(times)
    fused, summary = with_accelerometer(truth, R, _accl(2.1, np.random.default_rng(2)), times, stabilised=True)
    assert fused is truth and not summary["used"] and "stabilised" in summary["why"]


def test_an_accelerometer_that_stops_halfway_moves_only_the_frames_it_measured():
    rng = np.random.default_rng(3)
    times = np.arange(0.0, 8.0, 1.0 / FPS)
    truth, _, R = _walk(times)
    tracked = truth + rng.normal(0.0, 0.01, truth.shape)
    accl = _accl(8.1, rng)
    half = accl.time_s < 4.0
    stopped = TelemetryStream("ACCL", accl.time_s[half], accl.values[half], "m/s²", "Accelerometer", "ZXY", "camera")
    fused, summary = with_accelerometer(tracked, R, stopped, times)
    assert summary["frames_measured"] < len(times) // 2 + 1
    late = times > 4.5
    assert np.abs(fused[late] - tracked[late]).max() < 0.002
    early = (times > 0.5) & (times < 3.5)
    assert _velocity_error(fused[early], truth[early]) < 0.3 * _velocity_error(tracked[early], truth[early])
