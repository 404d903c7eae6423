"""F_opt on a take filmed at any frame rate: the manifold learned 80-frame windows at 30 fps.

As for F_est (``estimation.frame_rate``): a 60, 50, 25 or 24 fps take is optimised on a 30 fps
clock (the estimate interpolated onto it, each tick's keypoint cue taken from the video frame
nearest it) and what F_opt changed is interpolated back onto the video's frames.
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


def refine_at_any_rate(model: MotionManifold, motion: Motion, contact_prob: np.ndarray, cues: WristCues,
                       settings: RefineSettings | None = None,
                       report: Callable[[float, str], None] = lambda *_: None) -> RefineResult:
    """``refine_motion`` for a motion on the video's frames, whatever their rate."""
    if not needs_resampling(motion.fps):
        return refine_motion(model, motion, contact_prob, cues, settings, report)
    times = np.arange(motion.num_frames) / motion.fps
    ticks = model_clock(times)
    at = Interpolation.between(times, ticks)
    on_clock = Motion(motion.skeleton, 30.0, at.linear(motion.root_translation), at.slerp(motion.local_rotations))
    nearest = np.clip(np.round(ticks * motion.fps).astype(int), 0, motion.num_frames - 1)
    clock_cues = WristCues(cues.rays[nearest], cues.weight[nearest], cues.R_wc[nearest], cues.p_wc[nearest], cues.focal_px)
    result = refine_motion(model, on_clock, at.linear(contact_prob), clock_cues, settings, report)
    back = Interpolation.between(ticks, times)
    result.summary["optimised_at_fps"] = 30.0
    return RefineResult(back.linear(result.root), back.linear(result.rotation), result.summary)
