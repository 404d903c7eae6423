"""The performer's stature comes from the frames in which they stand with the camera on the head."""

from __future__ import annotations

import numpy as np
import pytest

from mee_addon.artefacts import CalibrationSummary
from mee_addon.estimation.frame_rate import model_clock
from mee_addon.estimation.infer import Estimator
from mee_addon.stages.estimate import standing_frames

SEGMENTS = {"tpose": (6.0, 9.5), "mark_1": (12.0, 14.0), "still": (24.5, 34.5)}
PERFORMANCE_S = 40.8


def _calibration(names: tuple[str, ...]) -> CalibrationSummary:
    return CalibrationSummary.from_json({
        "segments": {name: {"start_s": SEGMENTS[name][0], "end_s": SEGMENTS[name][1], "confidence": 1.0,
                            "source": "detected"} for name in names},
        "performance_start": 0})


def test_the_stature_is_measured_standing_still_not_with_the_camera_on_the_board():
    """Head heights of a protocol whose start SLAM lost and carried at the board's height: 0.69 m
    there and on the marks, 1.47 m in the stillness, the performance after it."""
    times = np.arange(int(45 * 30)) / 30.0
    head_z = np.full(len(times), 0.69)
    head_z[(times >= 24.5) & (times <= 34.5)] = 1.47
    start = int(PERFORMANCE_S * 30)
    frames = standing_frames(_calibration(("tpose", "mark_1", "still")), times, start)
    assert np.array_equal(frames, np.flatnonzero((times >= 24.5) & (times <= 34.5)))
    estimator = Estimator()
    standing_height = estimator.performer(np.full(10, 1.47)).stature()
    assert np.isclose(estimator.performer(head_z[frames]).stature(), standing_height)
    assert estimator.performer(head_z[:start]).stature() < 0.6 * standing_height  # every frame before it


@pytest.mark.parametrize("fps", [30.0, 59.94])
def test_without_the_stillness_the_t_pose_counts_on_the_model_clock(fps):
    """The segments are in video seconds, and so are the model clock's times at any frame rate."""
    times = model_clock(np.arange(int(45 * fps)) / fps)
    start = int(np.searchsorted(times, PERFORMANCE_S))
    frames = standing_frames(_calibration(("tpose", "mark_1")), times, start)
    assert np.array_equal(frames, np.flatnonzero((times >= 6.0) & (times <= 9.5)))
    assert 3.4 * 30 <= len(frames) <= 3.6 * 30


def test_without_segments_every_frame_before_the_performance_counts():
    times = np.arange(300) / 30.0
    assert np.array_equal(standing_frames(None, times, 120), np.arange(120))
    assert np.array_equal(standing_frames(_calibration(("mark_1",)), times, 120), np.arange(120))
    assert np.array_equal(standing_frames(None, times, 0), np.arange(1))
