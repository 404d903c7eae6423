"""Scoring F_est on a BVH clip end to end (``eval-bvh``) and on the validation split."""

from __future__ import annotations

import os
import time

import numpy as np

from ..bvh import read_bvh
from ..errors import InputError
from ..motion import Motion, resample_motion
from ..retarget import retarget
from .dataset import FPS
from .infer import Estimator
from .inputs import from_motion
from .metrics import motion_metrics
from .result import Estimate


def clip_motion(bvh: str | os.PathLike) -> Motion:
    """A BVH clip on the SMPL-like skeleton at F_est's frame rate."""
    return resample_motion(retarget(read_bvh(bvh)), FPS)


def evaluate_motion(estimator: Estimator, motion: Motion, limbs_reach: bool = True, feet_locked: bool = True,
                    estimate: Estimate | None = None, wrists_follow_watches: bool = True,
                    on_the_head: bool = True) -> dict:
    """Metrics of F_est on a motion's ideal sensors (ground-truth head), over every frame, made
    into a motion as a take's is (``Estimate.motion``). ``estimate``: this estimator's estimate of
    the motion where it was already made, to score it made into a motion several ways; timed
    (``seconds``) only where it is made here."""
    timing = {}
    if estimate is None:
        start = time.perf_counter()
        estimate = estimator.estimate(from_motion(motion))
        timing = {"seconds": {"estimate": round(time.perf_counter() - start, 4)}}
    toes_z = np.full(motion.num_frames, estimator.standing_toes_m(motion.skeleton))
    predicted = estimate.motion(motion.skeleton, motion.fps, limbs_reach, feet_locked, toes_z, wrists_follow_watches,
                                on_the_head).joint_positions()
    return {**motion_metrics(predicted, motion.joint_positions(), motion.fps), **timing}


def evaluate_bvh(bvh: str | os.PathLike, head: str = "gt", weights: str | os.PathLike | None = None) -> dict:
    """``eval-bvh``: synthesise the clip's sensors, estimate its motion, score it against the clip."""
    if head != "gt":
        raise InputError(bvh, "--head slam needs a rendered take and its camera track",
                         "Use --head gt here; for SLAM heads run: synth --bvh FILE --out TAKE, run TAKE, eval TAKE")
    estimator = Estimator(weights)
    return {"bvh": str(bvh), "head": head, "weights": estimator.path, **evaluate_motion(estimator, clip_motion(bvh))}
