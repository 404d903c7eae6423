"""F_est on a take filmed at any frame rate: read on its 30 fps clock, answered on the video's.

F_est learned motion at 30 frames a second (its 40-frame windows are 1.33 s, its velocities
per 30th of a second), so a 60, 50, 25 or 24 fps take is first read at 30 fps and the result
put back on the video's own frames, where Blender keys it. Rates within 2 % of 30 (29.97)
are taken as they are: the 0.1 % slower clock changes nothing F_est can see.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from ..interpolation import Interpolation
from .dataset import FPS
from .inputs import SensorInputs
from .result import Estimate

#: Below this, frames are too far apart to interpolate a wrist's swing between them.
MIN_FPS = 20.0


def check_frame_rate(fps: float, video: Path) -> None:
    """Refuse a video too slow to estimate from, at import, before minutes of tracking are spent on it."""
    if fps < MIN_FPS:
        raise InputError(video, f"runs at {fps:.2f} frames a second, too few to follow a wrist's swing",
                         f"Record at {MIN_FPS:.0f} fps or more (30 or 60 fps on a GoPro)")


def needs_resampling(fps: float) -> bool:
    return abs(fps - FPS) > 0.02 * FPS


def model_clock(times: np.ndarray) -> np.ndarray:
    """F_est's frame times over the span of the video frames ``times`` (both in seconds)."""
    return times[0] + np.arange(int(np.floor((times[-1] - times[0]) * FPS + 1e-9)) + 1) / FPS


def to_model_clock(inputs: SensorInputs, times: np.ndarray) -> tuple[SensorInputs, np.ndarray]:
    """The sensors at F_est's frame rate, and those frames' times."""
    if not needs_resampling(inputs.fps):
        return inputs, times
    model_times = model_clock(times)
    at = Interpolation.between(times, model_times)
    # A frame between two is measured where both are.
    measured = None if inputs.wrist_acc_measured is None else at.linear(inputs.wrist_acc_measured) > 1.0 - 1e-9
    resampled = SensorInputs(FPS, at.linear(inputs.head_pos), at.slerp_matrices(inputs.head_rot),
                             at.slerp_matrices(inputs.wrist_rot), at.linear(inputs.wrist_acc), measured)
    return resampled, model_times


def to_video_frames(estimate: Estimate, floor: np.ndarray, model_times: np.ndarray,
                    times: np.ndarray, sensors: SensorInputs) -> tuple[Estimate, np.ndarray]:
    """An estimate and its floor heights made on F_est's clock, on the video frames ``times``,
    where ``sensors`` were read: the wrists are fitted to their watches' accelerations there, not
    to resampled copies."""
    if len(model_times) == len(times) and np.array_equal(model_times, times):
        return estimate, floor
    at = Interpolation.between(model_times, times)
    ends = None if estimate.end_effectors is None else at.linear(estimate.end_effectors)
    head = None if estimate.head_pos is None else at.linear(estimate.head_pos)
    resampled = Estimate(at.linear(estimate.root), at.slerp_matrices(estimate.rotations), at.linear(estimate.contact_prob), ends,
                         sensors.wrist_acc, head, sensors.wrist_acc_measured)
    return resampled, at.linear(floor)
