"""Each wrist's signals on the video's frames, calibrated (supplement equations 1 and 2).

What motion estimation reads: the wrist joint's world rotation and its world acceleration,
at every frame of the video, from the watch's clock by its synchronised offset. A watch reports
its true acceleration, and F_est learned from accelerations that equation 3 derived from
positions and the moving average smoothed, so the acceleration is filtered the same way
(``dataset.measured_acceleration_as_trained``). Frames outside the recording hold its end
values and are counted; frames whose filtered acceleration rests mostly on no new sample (beyond
the recording, across a gap in its times, or over samples a watch app repeated while Bluetooth
dropped them) are marked, so the wrists' paths do not fit an acceleration no watch measured.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..capture.imu_stream import ImuStream, resample
from ..estimation.dataset import filter_lengths, measured_acceleration_as_trained
from ..estimation.watch_paths import unmeasured
from .imu_calibration import WatchCalibration, calibrate_watch, world_acceleration, wrist_rotations
from .segment_ranges import Segment


@dataclass(frozen=True)
class WristSignals:
    """One wrist at the video's frames."""

    acc: np.ndarray  # (T, 3) m/s²
    rot: np.ndarray  # (T, 3, 3)


@dataclass(frozen=True)
class WristResult:
    calibration: WatchCalibration
    raw: WristSignals  # as the watch reports them: its reference frame, its attitude R_r^S
    calibrated: WristSignals  # world acceleration (filtered as training's) and wrist rotation R_g^j
    held: np.ndarray  # (T,) bool: frames beyond the recording, holding its end values
    unmeasured: np.ndarray  # (T,) bool: frames whose acceleration rests mostly on no new sample


def calibrate_wrist(stream: ImuStream, offset_s: float, board: Segment, tpose: Segment, times: np.ndarray,
                    fps: float) -> WristResult:
    """``offset_s``: the watch's motion clock at video time 0; ``times``: the video's frames."""
    calibration = calibrate_watch(stream, offset_s, board, tpose)
    watch_t = times + offset_s
    held = (watch_t < stream.time_s[0]) | (watch_t > stream.time_s[-1])
    at = resample(stream, np.clip(watch_t, stream.time_s[0], stream.time_s[-1]))
    return WristResult(
        calibration,
        raw=WristSignals(at.accel_ms2, at.rotation.as_matrix()),
        calibrated=WristSignals(_acceleration_as_trained(stream, watch_t, calibration, fps),
                                wrist_rotations(at.quat_xyzw, calibration)),
        held=held,
        unmeasured=_unmeasured(stream, watch_t, fps),
    )


#: Points per frame at which the recording's coverage is read.
_COVERAGE_POINTS = 8


def _filter_times(watch_t: np.ndarray, fps: float) -> tuple[np.ndarray, int]:
    """The watch times ``watch_t`` of the video's frames with the frames either side that the
    training filter reaches (``filter_lengths``) added, and how many were added at each end."""
    margin = sum(int(np.ceil(length)) for length in filter_lengths(fps))
    beyond = np.arange(1, margin + 1) / fps
    return np.concatenate([watch_t[0] - beyond[::-1], watch_t, watch_t[-1] + beyond]), margin


def _acceleration_as_trained(stream: ImuStream, watch_t: np.ndarray, calibration: WatchCalibration,
                             fps: float) -> np.ndarray:
    """World acceleration (T, 3) at the watch times ``watch_t`` of the video's frames, filtered as
    training's over frames past the video's first and last where the watch recorded them (a watch
    is started before the camera and stopped after), so the frames at the video's ends are filtered
    as every other; where it did not, its first or last value is held."""
    wider, margin = _filter_times(watch_t, fps)
    at = resample(stream, np.clip(wider, stream.time_s[0], stream.time_s[-1]))
    return measured_acceleration_as_trained(world_acceleration(at.accel_ms2, calibration), fps)[margin:-margin]


def _unmeasured(stream: ImuStream, watch_t: np.ndarray, fps: float) -> np.ndarray:
    """(T,) frames ``watch_paths.unmeasured`` marks, given the share of each frame's time without a
    new sample: before or after the recording, or inside a step between new samples (a sample that
    repeats the one before exactly is a watch app's stand-in for samples Bluetooth lost) longer
    than two frames or 1.5 usual steps, further than half that from either end. A watch whose
    samples come unevenly, a tick skipped here and there, is measured; only the middle of a real
    gap is not."""
    repeated = np.all(stream.accel_ms2[1:] == stream.accel_ms2[:-1], axis=-1)
    fresh = stream.time_s[np.concatenate([[True], ~repeated])]
    wider, margin = _filter_times(watch_t, fps)
    points = wider[:, None] + (np.arange(_COVERAGE_POINTS) + 0.5 - _COVERAGE_POINTS / 2) / (_COVERAGE_POINTS * fps)
    empty = (points < stream.time_s[0]) | (points > stream.time_s[-1])
    if len(fresh) > 1:
        reach = max(1.5 * float(np.median(np.diff(stream.time_s))), 2.0 / fps)
        step = np.clip(np.searchsorted(fresh, points, side="right") - 1, 0, len(fresh) - 2)
        empty |= ((fresh[step + 1] - fresh[step] > reach) & (points - fresh[step] > reach / 2)
                  & (fresh[step + 1] - points > reach / 2))
    return unmeasured(empty.mean(axis=1), fps)[margin:-margin]
