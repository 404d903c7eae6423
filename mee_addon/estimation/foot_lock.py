"""Planted feet held still: F_est's stance feet slide, and an animator sees it at once.

F_est predicts each window's pose relative to the head, so a foot it calls planted still drifts
with the window's errors and with the head's: on the synthetic takes its stance feet slid
15-35 cm/s through the whole pipeline, where the performer's stood still. Here each run of
frames where F_est says a foot is planted gets one place for that foot (where F_est put its
toes, on average over the run), and the leg reaches it from the hip (``limb_ik``): the knee
bends to the side it bent to, the foot keeps F_est's orientation, and only the horizontal slide
is taken out (a leg asked to reach further than it can stops short, so the foot rises a little
there). Between two runs, while the foot swings, the shift runs on a cubic from the one run's
last value and rate to the next run's first, so the swing carries no jump nor kink; before the
first run and after the last it fades out over ``FADE_S``. A frame or two F_est doubts inside a
stance (``MAX_GAP_S``) does not split it. Nothing above the hips moves, so the head stays where
tracking put it.

A run's place is known only once the run ends, so unlike F_est's windows (``Estimator.
frames_until_final``) a stream would hold a planted foot's frames until it lifts.

On the unseen styles (ground-truth head, run M, the shipped smoothing; weights README, *Limbs that
reach F_ee's ends, and planted feet held still*), the feet held alone: MPJPE 5.64 -> 5.45 cm,
MPJVE 22.3 -> 21.0 cm/s, jitter 71 -> 83 m/s^3 (the truth's 126).
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from ..motion import Motion
from ..skeleton import SMPL_JOINTS
from .limb_ik import reach

#: Per foot: hip, knee, ankle, toes (``SMPL_JOINTS``), left then right as F_est's contacts.
LEGS = tuple(tuple(SMPL_JOINTS.index(f"{side}_{j}") for j in ("hip", "knee", "ankle", "foot")) for side in ("left", "right"))
#: F_est's contact probability above which a foot is planted.
PLANTED = 0.5
#: A run spanning less than this from its first frame to its last (s) is a foot passing the floor,
#: not standing on it: 3 frames at 30 fps. Spans, not frame counts, so F_est's contacts resampled
#: onto a 60 or 25 fps video keep the runs they had on its 30 fps clock.
MIN_RUN_S = 2 / 30
#: Runs whose planted frames are this close (s) are one stance that F_est doubted for a frame or
#: two (two frames at 30 fps): held apart, each at its own place, the foot would step between them.
MAX_GAP_S = 0.1
#: How long the shift takes to fade in before a foot's first run and out after its last (s).
FADE_S = 0.33
#: The largest slide taken out (m); a larger shift is cut to it. With the ground-truth head F_est's
#: stance feet slide a few centimetres over a step, and any cap from 5 to 15 cm gives the unseen
#: styles the same figures (MPJPE 5.50-5.48 cm); through the whole pipeline the head's own drift
#: slides the feet too, and holding those against it bends the legs instead: on eight synthetic
#: takes 8 cm gave MPJPE 13.84 cm and r.MPJPE 5.49 against 13.96 and 5.66 at 15 cm (13.94 and
#: 5.51 unlocked).
MAX_SHIFT_M = 0.08


def planted_runs(planted: np.ndarray, fps: float, min_span_s: float = MIN_RUN_S,
                 max_gap_s: float = MAX_GAP_S) -> list[tuple[int, int]]:
    """(first, last) frames of each run of True spanning at least ``min_span_s``, runs whose
    planted frames are at most ``max_gap_s`` apart joined first."""
    edges = np.diff(np.concatenate([[0], planted.astype(np.int8), [0]]))
    runs: list[list[int]] = []
    tolerance = 1e-6  # frames
    for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
        if runs and a - runs[-1][1] <= max_gap_s * fps + tolerance:
            runs[-1][1] = int(b) - 1
        else:
            runs.append([int(a), int(b) - 1])
    return [(a, b) for a, b in runs if b - a >= min_span_s * fps - tolerance]


def stance_shifts(toes_xy: np.ndarray, planted: np.ndarray, fps: float) -> np.ndarray:
    """(T, 2) horizontal shift per frame that holds the toes still through each planted run."""
    frames = len(toes_xy)
    runs = planted_runs(planted, fps)
    shift = np.zeros((frames, 2))
    if not runs:
        return shift
    for a, b in runs:
        shift[a:b + 1] = toes_xy[a:b + 1].mean(axis=0) - toes_xy[a:b + 1]
    # Across each swing (and the fades before the first run and after the last) the shift runs on
    # a cubic from one run's last value and rate to the next run's first, so the foot's path has
    # no kink where it lifts or lands; zero, at rest, beyond the fades.
    fade = FADE_S * fps
    edges = [(runs[0][0] - fade, np.zeros(2), np.zeros(2))]
    for a, b in runs:
        edges += [(a, shift[a], _rate(shift, a, a + 1)), (b, shift[b], _rate(shift, b - 1, b))]
    edges.append((runs[-1][1] + fade, np.zeros(2), np.zeros(2)))
    frame = np.arange(frames, dtype=float)
    for (t0, v0, d0), (t1, v1, d1) in zip(edges[0::2], edges[1::2], strict=True):
        inside = (frame > t0) & (frame < t1)
        if inside.any():
            shift[inside] = CubicHermiteSpline([t0, t1], np.stack([v0, v1]), np.stack([d0, d1]))(frame[inside])
    length = np.linalg.norm(shift, axis=-1, keepdims=True)  # the cubic may swing past a run's shift
    return shift * np.minimum(1.0, MAX_SHIFT_M / np.maximum(length, 1e-12))


def _rate(shift: np.ndarray, a: int, b: int) -> np.ndarray:
    """The shift's change per frame from ``a`` to ``b`` (clamped into the take), zero for a frame alone."""
    a, b = max(a, 0), min(b, len(shift) - 1)
    return (shift[b] - shift[a]) / (b - a) if b > a else np.zeros(2)


def lock_feet(motion: Motion, contact_prob: np.ndarray) -> Motion:
    """``motion`` with each foot held where F_est planted it (``contact_prob`` (T, 2): left, right)."""
    transforms = motion.global_transforms()
    pos = transforms[0]
    limbs = {}
    for side, (hip, knee, ankle, toes) in enumerate(LEGS):
        shift = stance_shifts(pos[:, toes, :2], contact_prob[:, side] > PLANTED, motion.fps)
        limbs[(hip, knee, ankle)] = pos[:, ankle] + np.concatenate([shift, np.zeros((len(shift), 1))], axis=-1)
    return reach(motion, limbs, transforms)
