"""The performer's stature comes from the frames in which they stand with the camera on the head."""

from __future__ import annotations

import numpy as np

from mee_addon.artefacts import CalibrationSummary
from mee_addon.estimation.infer import Estimator
from mee_addon.protocol import NOMINAL_S
from mee_addon.stages.estimate import standing_frames

FPS = 30.0


def _protocol_heads() -> tuple[np.ndarray, np.ndarray, dict]:
    """Head heights through a protocol whose start SLAM lost and carried at the board's height:
    0.69 m there and on the marks, 1.47 m in the stillness, then a performance at 1.40 m."""
    times = np.arange(int(45 * FPS)) / FPS
    head_z = np.full(len(times), 0.69)
    head_z[(times >= 24.5) & (times < 34.5)] = 1.47  # still
    head_z[times >= 34.5] = 1.40  # the swing and the performance
    segments = {"tpose": (6.0, 9.5), "still": (24.5, 34.5), "mark_1": (12.0, 14.0)}
    calibration = CalibrationSummary.from_json({
        "segments": {name: {"start_s": a, "end_s": b, "confidence": 1.0, "source": "detected"}
                     for name, (a, b) in segments.items()},
        "performance_start": int(40.8 * FPS)})
    return times, head_z, calibration


def test_the_stature_is_measured_standing_not_with_the_camera_on_the_board():
    times, head_z, calibration = _protocol_heads()
    start = int(40.8 * FPS)
    estimator = Estimator()
    frames = standing_frames(calibration, times, start)
    assert np.all(times[frames] >= 6.0) and np.all(times[frames] <= 34.5)
    assert len(frames) >= (NOMINAL_S["still"] + NOMINAL_S["tpose"]) * FPS - 2
    skeleton, _ = estimator.performer(head_z[frames])
    everything, _ = estimator.performer(head_z[:start])  # what the stage measured before
    standing_height = estimator.performer(np.full(10, 1.47))[0].stature()
    assert np.isclose(skeleton.stature(), standing_height)  # the stillness outnumbers the lost T-pose
    assert everything.stature() < 0.6 * standing_height


def test_without_segments_every_frame_before_the_performance_counts():
    times = np.arange(300) / FPS
    assert np.array_equal(standing_frames(None, times, 120), np.arange(120))
    assert np.array_equal(standing_frames(None, times, 0), np.arange(1))
