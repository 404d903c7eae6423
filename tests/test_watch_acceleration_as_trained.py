"""A real watch reports its true acceleration; F_est learned from equation 3's, derived from
positions. The calibration stage turns the one into the other, at the take's frame rate."""

import dataclasses
from datetime import UTC, datetime

import numpy as np
import pytest

from mee_addon.calibration.wrists import _unmeasured
from mee_addon.capture.imu_stream import ImuStream, smooth_acceleration
from mee_addon.estimation import dataset
from mee_addon.imu_acceleration import ACCEL_STEP, as_equation_3, box_average, finite_difference_acceleration
from mee_addon.synth.true_acceleration import acceleration_at


def _swing(hz: float, fps: float, seconds: float = 8.0) -> tuple[np.ndarray, np.ndarray]:
    """A wrist swinging 10 cm at ``hz`` (positions (T, 22, 3), every joint alike) and its true acceleration (T, 3)."""
    t = np.arange(int(seconds * fps)) / fps
    x = 0.1 * np.sin(2 * np.pi * hz * t)
    positions = np.zeros((len(t), 22, 3))
    positions[..., 0] = x[:, None]
    true = np.zeros((len(t), 3))
    true[:, 0] = -((2 * np.pi * hz) ** 2) * x
    return positions, true


def _amplitude(acc: np.ndarray, hz: float, fps: float) -> float:
    """The swing's amplitude in the x acceleration (T, ...), fitted by least squares over its middle
    half, so it does not depend on where the frames fall on the swing's peaks."""
    t = np.arange(len(acc)) / fps
    inner = slice(len(acc) // 4, -len(acc) // 4)
    basis = np.stack([np.sin(2 * np.pi * hz * t), np.cos(2 * np.pi * hz * t)], axis=1)[inner]
    coefficients = np.linalg.lstsq(basis, acc[inner, 0], rcond=None)[0]
    return float(np.hypot(*coefficients))


def test_equation_3_is_the_one_frame_differences_weighted_by_a_triangle():
    rng = np.random.default_rng(3)
    path = np.cumsum(rng.normal(size=(200, 3)), axis=0)
    one_frame = finite_difference_acceleration(path, 30.0, n=1)
    step = finite_difference_acceleration(path, 30.0)
    inner = slice(ACCEL_STEP, -ACCEL_STEP)
    np.testing.assert_allclose(as_equation_3(one_frame)[inner], step[inner], atol=1e-9)


@pytest.mark.parametrize("hz", [2.0, 3.0])
@pytest.mark.parametrize("fps", [24.0, 25.0, 30.0, 60.0])
def test_a_real_watch_s_swing_reads_as_training_derived_it(hz, fps):
    """Training keeps 0.54 of a 2 Hz swing's acceleration and 0.21 of a 3 Hz one (equation 3, then
    the moving average); a watch's true acceleration smoothed alone would keep 0.68 and 0.36 at
    30 fps (1.27 and 1.75 times training's; 1.34-2.41 at the other rates). Measured, calibrated
    against training's: 2 Hz 0.97-1.02 at every rate; 3 Hz 1.03 at 30 fps (a one-frame difference
    keeps a little less of a swing than its true acceleration), 0.96 at 24, 0.94 at 25 (the
    average's part-frames at its ends, sampled) and 0.98 at 60."""
    positions, true = _swing(hz, fps)
    trained = _amplitude(dataset.wrist_acceleration(_swing(hz, dataset.FPS)[0], dataset.FPS)[:, 0], hz, dataset.FPS)
    calibrated = _amplitude(dataset.measured_acceleration_as_trained(true, fps), hz, fps)
    assert calibrated == pytest.approx(trained, rel=0.07)
    smoothed_alone = _amplitude(smooth_acceleration(true, dataset.acceleration_window(fps)), hz, fps)
    assert smoothed_alone > 1.2 * trained


def test_the_moving_average_covers_training_s_time_at_any_rate():
    ramp_and_step = np.concatenate([np.linspace(0.0, 1.0, 50), np.ones(50)])[:, None]
    np.testing.assert_allclose(box_average(ramp_and_step, 7.0)[3:-3, 0],
                               np.convolve(ramp_and_step[:, 0], np.ones(7) / 7, mode="same")[3:-3])
    impulse = np.zeros((41, 1))
    impulse[20] = 1.0
    spread = box_average(impulse, 5.6)[:, 0]  # 24 fps: training's 7 frames at 30
    assert spread.sum() == pytest.approx(1.0) and np.count_nonzero(spread) == 7
    assert spread[17] == pytest.approx(0.3 / 5.6) and spread[20] == pytest.approx(1 / 5.6)


def test_the_synthetic_accelerometer_reads_the_path_s_true_acceleration():
    _, true = _swing(2.0, 30.0)
    positions = _swing(2.0, 30.0)[0][:, 0]
    times = np.arange(60, 180) / 30.0 + 0.013  # between frames, as a watch samples
    read = acceleration_at(positions, 30.0, times)
    expected = -((2 * np.pi * 2.0) ** 2) * 0.1 * np.sin(2 * np.pi * 2.0 * times)
    np.testing.assert_allclose(read[:, 0], expected, atol=0.02 * np.abs(expected).max())


def test_a_watch_sampling_a_clip_resampled_to_60_fps_reads_no_acceleration_that_is_not_there():
    """A 30 fps clip put on 60 fps frames bends at every one of its own frames. Sampled instantly at
    a watch's 30 Hz those bends alias into an acceleration that is not there (a take's wrists read
    10 m/s² rms against 6); averaged over the sample, as a sensor filters what it reports, they do
    not (measured: 0.18 of the swing's rms off, against 1.0 instantly)."""
    hz, amplitude = np.array([1.3, 2.1, 2.9]), np.array([0.08, 0.05, 0.03])
    at_30 = (amplitude * np.sin(2 * np.pi * hz * (np.arange(120) / 30.0)[:, None])).sum(axis=1, keepdims=True)
    at_60 = np.repeat(at_30, 2, axis=0)[:-1]
    at_60[1::2] = (at_30[:-1] + at_30[1:]) / 2  # linear between the clip's frames
    times = np.arange(10, 110) / 30.0 + 0.011  # a watch's samples, off the frames
    truth = (-((2 * np.pi * hz) ** 2) * amplitude * np.sin(2 * np.pi * hz * times[:, None])).sum(axis=1, keepdims=True)
    scale = np.sqrt(np.mean(truth**2))
    averaged = acceleration_at(at_60, 60.0, times, averaged_over_s=1 / 30)
    assert np.sqrt(np.mean((averaged - truth) ** 2)) < 0.3 * scale
    assert np.sqrt(np.mean((acceleration_at(at_60, 60.0, times) - truth) ** 2)) > 0.8 * scale


def _stream(time_s: np.ndarray) -> ImuStream:
    rng = np.random.default_rng(5)
    n = len(time_s)
    return ImuStream(time_s, datetime(2026, 5, 1, tzinfo=UTC), np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)),
                     rng.normal(0.0, 0.3, (n, 3)), np.tile([0.0, 0.0, -1.0], (n, 1)), np.zeros((n, 3)))


@pytest.mark.parametrize("rate_hz, skipped", [(100.0, 0.1), (100.0, 0.2), (30.0, 0.03)])
def test_a_watch_that_skips_a_tick_here_and_there_is_measured_everywhere(rate_hz, skipped):
    """Loggers drop single ticks (a 20 ms step in a 100 Hz stream): the samples either side still
    say what the wrist did within a frame, so no frame of the recording may be left unmeasured."""
    ticks = np.arange(int(20 * rate_hz)) / rate_hz
    keep = np.random.default_rng(1).random(len(ticks)) > skipped
    keep[[0, -1]] = True
    video = np.arange(30, 570) / 30.0  # inside the recording
    assert not _unmeasured(_stream(ticks[keep]), video, 30.0).any()


def test_a_gap_and_a_run_of_repeated_samples_are_unmeasured_as_far_as_they_reach():
    ticks = np.arange(2000) / 100.0
    gap = (ticks > 5.0) & (ticks < 5.4)
    stream = _stream(ticks[~gap])
    video = np.arange(30, 570) / 30.0
    marked = _unmeasured(stream, video, 30.0)
    assert 4.75 < video[marked].min() and video[marked].max() < 5.65  # no further than the filter reaches
    assert marked[(video > 5.1) & (video < 5.3)].all()
    repeated = _stream(ticks)
    accel = repeated.accel_ms2.copy()
    held = np.flatnonzero((ticks > 12.0) & (ticks < 12.4))
    accel[held] = accel[held[0] - 1]
    again = video[_unmeasured(dataclasses.replace(repeated, accel_ms2=accel), video, 30.0)]
    assert again.min() > 11.75 and again.max() < 12.65 and len(again) >= 8
