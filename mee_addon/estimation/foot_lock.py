"""Planted feet held still: F_est's stance feet slide, and an animator sees it at once.

F_est predicts each window's pose relative to the head, so a foot it calls planted still drifts
with the window's errors and with the head's: on the synthetic takes its stance feet slid
15-35 cm/s through the whole pipeline, where the performer's stood still. Here each run of
frames where F_est says a foot is planted gets one place for that foot (where F_est put its
toes, on average over the run), and the leg reaches it from the hip (``limb_ik``): the knee
bends to the side it bent to, the foot keeps F_est's orientation (until its toes are put down,
below), and only the horizontal slide is taken out (a leg asked to reach further than it can
stops short, so the foot rises a little there). Between two runs, while the foot swings, the shift runs on a cubic from the one run's
last value and rate to the next run's first, so the swing carries no jump nor kink; before the
first run and after the last it fades out over ``FADE_S``. A frame or two F_est doubts inside a
stance (``MAX_GAP_S``) does not split it. Nothing above the hips moves, so the head stays where
tracking put it.

Its toes are put on the floor too: F_est pitches a stance foot a few degrees off, and the
toes float (their height 1.8 cm from the truth's, median, on the unseen styles with the
ground-truth head; 1-5 cm above it through the pipeline). Given where they stand with the foot
flat (the floor plus the performer's standing toe height), each planted foot turns about its
ankle towards it, by the typical pitch error over the stance and at most ``MAX_PITCH_RAD``,
carried across swings as the slide is (``toes_down``).

A run's place is known only once the run ends, so unlike F_est's windows (``Estimator.
frames_until_final``) a stream would hold a planted foot's frames until it lifts.

On the unseen styles (ground-truth head, run M, the shipped smoothing; weights README, *Limbs that
reach F_ee's ends, and planted feet held still*), the feet held alone: MPJPE 5.64 -> 5.45 cm,
MPJVE 22.3 -> 21.0 cm/s, jitter 71 -> 83 m/s^3 (the truth's 126).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.ndimage import gaussian_filter1d, percentile_filter

from .. import rotations as rot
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
#: The most a planted foot is pitched to put its toes on the floor (radians). F_est's stance feet
#: are pitched a few degrees off (its toes' height 1.8 cm from the truth's, its ankles' 0.3 cm, on
#: the unseen styles with the ground-truth head); a foot further off has its ankle too high, and
#: pitching it all the way points the toes: read by the running median, a cap of 20 degrees raised
#: the seen styles' MPJVE from 9.37 to 9.64 cm/s, 10 to 9.48 and 6 to 9.41, and MPJPE fell by 0.02
#: cm each time; by the lower quartile, as shipped, 10 degrees gives 9.41. A foot off by more than
#: ``LEFT_ALONE_FROM`` caps is not turned at all: ``toes_z`` is one floor for both feet, and a foot
#: still on the step below after the floor rose 10 cm is 40-60 degrees off it. (Two caps left the
#: pipeline's toes where they were on half the takes, whose ankles stand 3-4 cm too high.)
MAX_PITCH_RAD = np.radians(10.0)
LEFT_ALONE_FROM = 3.5
#: How a planted foot's pitch error is read over its stance: the toes stand on the floor from the
#: foot flat to the toes' push-off and are up only after the heel strikes, so the error is the
#: running lower quartile over ``SETTLE_SPAN_S`` (longer than a step's stance), smoothed by a
#: Gaussian of ``SETTLE_SMOOTH_S`` so a long stance's correction drifts rather than steps. On the
#: validation styles (ground-truth head, run M) the planted toes' height error: unseen 1.85 ->
#: 0.59 cm, seen 0.78 -> 0.20 cm (median; the running median gave 0.58 and 0.20, but on an active
#: walk, whose toes are up for much of a stance, made it worse: 0.46 -> 0.68 cm, against 0.26).
SETTLE_PERCENTILE = 25
SETTLE_SPAN_S = 1.0
SETTLE_SMOOTH_S = 0.4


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


def bridged(held: np.ndarray, runs: list[tuple[int, int]], fps: float) -> np.ndarray:
    """``held`` (T, ...) as set inside ``runs``, carried across each swing on a cubic from one run's
    last value and rate to the next run's first, so the foot's path has no kink where it lifts or
    lands, and faded to zero over ``FADE_S`` before the first run and after the last; zero, at
    rest, beyond the fades."""
    out = np.zeros_like(held)
    if not runs:
        return out
    for a, b in runs:
        out[a:b + 1] = held[a:b + 1]
    fade = FADE_S * fps
    rest = np.zeros(held.shape[1:])
    edges = [(runs[0][0] - fade, rest, rest)]
    for a, b in runs:
        edges += [(a, out[a], _rate(out, a, a + 1)), (b, out[b], _rate(out, b - 1, b))]
    edges.append((runs[-1][1] + fade, rest, rest))
    frame = np.arange(len(held), dtype=float)
    for (t0, v0, d0), (t1, v1, d1) in zip(edges[0::2], edges[1::2], strict=True):
        inside = (frame > t0) & (frame < t1)
        if inside.any():
            out[inside] = _hermite(frame[inside], t0, t1, v0, v1, d0, d1)
    return out


def _hermite(t: np.ndarray, t0: float, t1: float, v0: np.ndarray, v1: np.ndarray, d0: np.ndarray,
             d1: np.ndarray) -> np.ndarray:
    """The cubic through values ``v0``, ``v1`` with rates ``d0``, ``d1`` (per frame) at ``t0``, ``t1``,
    at frames ``t``: written out, as a spline object per swing cost a fifth of the feet's time."""
    span = t1 - t0
    u = ((t - t0) / span).reshape((-1,) + (1,) * np.ndim(v0))
    u2, u3 = u * u, u * u * u
    return ((2 * u3 - 3 * u2 + 1) * v0 + (u3 - 2 * u2 + u) * span * d0
            + (-2 * u3 + 3 * u2) * v1 + (u3 - u2) * span * d1)


def stance_shifts(toes_xy: np.ndarray, runs: list[tuple[int, int]], fps: float) -> np.ndarray:
    """(T, 2) horizontal shift per frame that holds the toes still through each planted run."""
    held = np.zeros_like(toes_xy)
    for a, b in runs:
        held[a:b + 1] = toes_xy[a:b + 1].mean(axis=0) - toes_xy[a:b + 1]
    shift = bridged(held, runs, fps)
    length = np.linalg.norm(shift, axis=-1, keepdims=True)  # the cubic may swing past a run's shift
    return shift * np.minimum(1.0, MAX_SHIFT_M / np.maximum(length, 1e-12))


def settling(excess: np.ndarray, runs: list[tuple[int, int]], fps: float, cap: float) -> np.ndarray:
    """(T,) the correction at each frame (in ``excess``'s unit) that takes a planted foot's
    ``excess`` (how far it is from standing flat on the floor) out over each run, carried across the
    swings (``bridged``) and cut to ``cap``; none where the foot is off by more than
    ``LEFT_ALONE_FROM`` caps. Only its typical value is taken (``SETTLE_PERCENTILE``): a heel that
    lifts within a stance still lifts, and a stance that lasts a whole take follows the floor and
    the body as they change."""
    held = np.zeros(len(excess))
    size = int(round(SETTLE_SPAN_S * fps)) | 1
    for a, b in runs:
        typical = percentile_filter(excess[a:b + 1], SETTLE_PERCENTILE, size=size, mode="reflect")
        typical[np.abs(typical) > LEFT_ALONE_FROM * cap] = 0.0
        held[a:b + 1] = -gaussian_filter1d(typical, SETTLE_SMOOTH_S * fps, mode="nearest")
    return np.clip(bridged(held, runs, fps), -cap, cap)


def _rate(shift: np.ndarray, a: int, b: int) -> np.ndarray:
    """A correction's change per frame from ``a`` to ``b`` (clamped into the take), zero for a frame alone."""
    a, b = max(a, 0), min(b, len(shift) - 1)
    return (shift[b] - shift[a]) / (b - a) if b > a else np.zeros(shift.shape[1:])


def lock_feet(motion: Motion, contact_prob: np.ndarray, toes_z: np.ndarray | None = None) -> Motion:
    """``motion`` with each foot held where F_est planted it (``contact_prob`` (T, 2): left, right);
    given ``toes_z`` (T,), where the toes stand with the foot flat (the floor plus the performer's
    standing toe height), each planted foot is also pitched to put its toes there (``toes_down``)."""
    transforms = motion.global_transforms()
    pos = transforms[0]
    limbs, runs = {}, []
    for side, (hip, knee, ankle, toes) in enumerate(LEGS):
        runs.append(planted_runs(contact_prob[:, side] > PLANTED, motion.fps))
        shift = stance_shifts(pos[:, toes, :2], runs[side], motion.fps)
        limbs[(hip, knee, ankle)] = pos[:, ankle] + np.concatenate([shift, np.zeros((len(shift), 1))], axis=-1)
    held = reach(motion, limbs, transforms)
    return held if toes_z is None else toes_down(held, runs, np.asarray(toes_z, dtype=np.float64))


def toes_down(motion: Motion, runs: list[list[tuple[int, int]]], toes_z: np.ndarray) -> Motion:
    """``motion`` with each foot pitched about its ankle through its planted ``runs`` (per foot, as
    ``LEGS``) so that its toes stand at ``toes_z`` (T,) over each run (``settling``)."""
    pos, glob = motion.global_transforms()
    quats = motion.local_rotations.copy()
    up = np.array([0.0, 0.0, 1.0])
    for (_, knee, ankle, toes), foot_runs in zip(LEGS, runs, strict=True):
        foot = pos[:, toes] - pos[:, ankle]
        length = np.linalg.norm(foot, axis=-1)
        pitch = np.arcsin(np.clip(foot[:, 2] / length, -1.0, 1.0))
        wanted = np.arcsin(np.clip((toes_z - pos[:, ankle, 2]) / length, -1.0, 1.0))
        turn = settling(pitch - wanted, foot_runs, motion.fps, MAX_PITCH_RAD)
        flat = foot * [1.0, 1.0, 0.0]
        heading = flat / np.maximum(np.linalg.norm(flat, axis=-1, keepdims=True), 1e-12)
        moving = (np.abs(turn) > 1e-9) & (np.linalg.norm(flat, axis=-1) > 1e-6)
        if not moving.any():
            continue
        new_pitch = (pitch + turn)[:, None]
        pitched = rot.rotation_between(foot[moving], (heading * np.cos(new_pitch) + up * np.sin(new_pitch))[moving])
        quats[moving, ankle] = rot.matrix_to_quat(np.swapaxes(glob[moving, knee], -1, -2) @ pitched @ glob[moving, ankle])
        quats[:, ankle] = rot.quat_continuous(quats[:, ankle])
    return replace(motion, local_rotations=quats)
