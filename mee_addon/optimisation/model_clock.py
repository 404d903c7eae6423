"""F_opt on a take filmed at any frame rate: the manifold learned 80-frame windows at 30 fps.

As for F_est (``estimation.frame_rate``): a 60, 50, 25 or 24 fps take is optimised on a 30 fps
clock (the estimate interpolated onto it, each tick's keypoint cue taken from the video frame
nearest it that has the most, so an animator's marker on any frame counts) and what F_opt changed is interpolated back onto the video's frames.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..estimation.frame_rate import model_clock, needs_resampling
from ..interpolation import Interpolation
from ..motion import Motion
from .cues import WristCues
from .manifold import MotionManifold
from .refine import RefineResult, RefineSettings, refine_motion
from .third_person import ThirdPersonCues


def _cue_frame_of_each_tick(ticks: np.ndarray, times: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """For each tick, the video frame whose cues it takes: of the frames nearest that tick (two
    at 60 fps), the one with the most cue weight, so a marker the animator set on any frame counts."""
    tick_of_frame = np.clip(np.floor((times - ticks[0]) * 30.0 + 0.5).astype(int), 0, len(ticks) - 1)
    off_tick = np.abs(times - ticks[tick_of_frame])
    order = np.lexsort((off_tick, -weight, tick_of_frame))  # by tick, heaviest first, then the nearest
    first = np.r_[True, np.diff(tick_of_frame[order]) != 0]
    # Below 30 fps some ticks have no frame of their own: those take the frame nearest in time.
    chosen = np.clip(np.searchsorted(times, ticks), 0, len(times) - 1)
    chosen[tick_of_frame[order][first]] = order[first]
    return chosen


def refine_at_any_rate(model: MotionManifold, motion: Motion, contact_prob: np.ndarray, cues: WristCues,
                       settings: RefineSettings | None = None,
                       report: Callable[[float, str], None] = lambda *_: None,
                       third: ThirdPersonCues | None = None) -> RefineResult:
    """``refine_motion`` for a motion on the video's frames, whatever their rate."""
    if not needs_resampling(motion.fps):
        return refine_motion(model, motion, contact_prob, cues, settings, report, third)
    times = np.arange(motion.num_frames) / motion.fps
    ticks = model_clock(times)
    at = Interpolation.between(times, ticks)
    on_clock = Motion(motion.skeleton, 30.0, at.linear(motion.root_translation), at.slerp(motion.local_rotations))
    nearest = _cue_frame_of_each_tick(ticks, times, cues.weight.sum(axis=1))
    clock_cues = WristCues(cues.rays[nearest], cues.weight[nearest], cues.R_wc[nearest], cues.p_wc[nearest], cues.focal_px)
    clock_third = None if third is None else ThirdPersonCues(third.relative[nearest], third.weight[nearest], third.camera_R)
    result = refine_motion(model, on_clock, at.linear(contact_prob), clock_cues, settings, report, clock_third)
    back = Interpolation.between(ticks, times)
    result.summary["optimised_at_fps"] = 30.0
    return RefineResult(back.linear(result.root), back.linear(result.rotation), result.summary)
