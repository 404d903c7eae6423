"""Planted feet held still: F_est's stance feet slide, and an animator sees it at once.

F_est predicts each window's pose relative to the head, so a foot it calls planted still drifts
with the window's errors and with the head's: on the synthetic takes its stance feet slid
15-35 cm/s through the whole pipeline, where the performer's stood still. Here each run of
frames where F_est says a foot is planted gets one place for that foot (where F_est put its
toes, on average over the run), and the leg reaches it by two-bone inverse kinematics from the
hip: the thigh and shin turn in the plane F_est's knee bends in, the foot keeps F_est's
orientation and height. Only the horizontal slide is taken out. Between two runs, while the
foot swings, the shift moves linearly from the one run's last to the next run's first, so the
swing carries no jump nor kink; before the first run and after the last it fades out over
``FADE_S``. Nothing above the hips moves, so the head stays where tracking put it.

A run's place is known only once the run ends, so unlike F_est's windows (``Estimator.
frames_until_final``) a stream would hold a planted foot's frames until it lifts.

On the unseen styles (ground-truth head, run M, weights README *Planted feet*): MPJPE 5.64 ->
5.49 cm, MPJVE 22.3 -> 21.1 cm/s, jitter 71 -> 81 m/s^3 (the truth's 126).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from .. import rotations as rot
from ..motion import Motion
from ..skeleton import SMPL_JOINTS

#: Per foot: hip, knee, ankle, toes (``SMPL_JOINTS``), left then right as F_est's contacts.
LEGS = tuple(tuple(SMPL_JOINTS.index(f"{side}_{j}") for j in ("hip", "knee", "ankle", "foot")) for side in ("left", "right"))
#: F_est's contact probability above which a foot is planted.
PLANTED = 0.5
#: A run shorter than this (s) is a foot passing the floor, not standing on it: 3 frames at 30 fps.
MIN_RUN_S = 0.1
#: How long the shift takes to fade in before a foot's first run and out after its last (s).
FADE_S = 0.33
#: The largest slide taken out (m); a larger shift is cut to it. With the ground-truth head F_est's
#: stance feet slide a few centimetres over a step, and any cap from 5 to 15 cm gives the unseen
#: styles the same figures (MPJPE 5.50-5.48 cm); through the whole pipeline the head's own drift
#: slides the feet too, and holding those against it bends the legs instead: on eight synthetic
#: takes 8 cm gave MPJPE 13.84 cm and r.MPJPE 5.49 against 13.96 and 5.66 at 15 cm (13.94 and
#: 5.51 unlocked).
MAX_SHIFT_M = 0.08


def planted_runs(planted: np.ndarray, min_frames: int) -> list[tuple[int, int]]:
    """(first, last) frames of each run of True at least ``min_frames`` long."""
    edges = np.diff(np.concatenate([[0], planted.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return [(int(a), int(b) - 1) for a, b in zip(starts, stops, strict=True) if b - a >= min_frames]


def stance_shifts(toes_xy: np.ndarray, planted: np.ndarray, fps: float) -> np.ndarray:
    """(T, 2) horizontal shift per frame that holds the toes still through each planted run."""
    frames = len(toes_xy)
    runs = planted_runs(planted, max(2, round(MIN_RUN_S * fps)))
    shift = np.zeros((frames, 2))
    if not runs:
        return shift
    for a, b in runs:
        shift[a:b + 1] = toes_xy[a:b + 1].mean(axis=0) - toes_xy[a:b + 1]
    length = np.linalg.norm(shift, axis=-1, keepdims=True)
    shift *= np.minimum(1.0, MAX_SHIFT_M / np.maximum(length, 1e-12))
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
    return shift


def _rate(shift: np.ndarray, a: int, b: int) -> np.ndarray:
    """The shift's change per frame from ``a`` to ``b`` (clamped into the take), zero for a frame alone."""
    a, b = max(a, 0), min(b, len(shift) - 1)
    return (shift[b] - shift[a]) / (b - a) if b > a else np.zeros(2)


def _two_bone(hip: np.ndarray, knee: np.ndarray, ankle: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The knee (T, 3) that puts the ankle at ``target`` with the bones' lengths kept, bending in
    the plane of the hip, the target and the knee as it was; out of reach, the leg points at it."""
    thigh = np.linalg.norm(knee - hip, axis=-1, keepdims=True)
    shin = np.linalg.norm(ankle - knee, axis=-1, keepdims=True)
    to_target = target - hip
    reach = np.linalg.norm(to_target, axis=-1, keepdims=True)
    u = to_target / np.maximum(reach, 1e-9)
    d = np.clip(reach, np.abs(thigh - shin) + 1e-6, thigh + shin - 1e-6)
    pole = (knee - hip) - np.sum((knee - hip) * u, axis=-1, keepdims=True) * u
    pole_len = np.linalg.norm(pole, axis=-1, keepdims=True)
    # A straight leg has no plane of its own: bend it forward of the foot, as a knee does.
    forward = np.cross(u, np.array([0.0, 0.0, 1.0]))
    forward = np.cross(np.array([0.0, 0.0, 1.0]), np.where(np.linalg.norm(forward, axis=-1, keepdims=True) > 1e-6, forward, [1.0, 0.0, 0.0]))
    v = np.where(pole_len > 1e-6, pole / np.maximum(pole_len, 1e-9), forward)
    v = v - np.sum(v * u, axis=-1, keepdims=True) * u
    v /= np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-9)
    cos_a = np.clip((thigh**2 + d**2 - shin**2) / (2 * thigh * d), -1.0, 1.0)
    return hip + thigh * (cos_a * u + np.sqrt(1 - cos_a**2) * v)


def lock_feet(motion: Motion, contact_prob: np.ndarray) -> Motion:
    """``motion`` with each foot held where F_est planted it (``contact_prob`` (T, 2): left, right)."""
    pos, glob = motion.global_transforms()
    quats = motion.local_rotations
    for side, (hip, knee, ankle, toes) in enumerate(LEGS):
        shift = stance_shifts(pos[:, toes, :2], contact_prob[:, side] > PLANTED, motion.fps)
        moving = np.linalg.norm(shift, axis=-1) > 1e-6
        if not moving.any():
            continue
        target = pos[:, ankle] + np.concatenate([shift, np.zeros((len(shift), 1))], axis=-1)
        new_knee = _two_bone(pos[:, hip], pos[:, knee], pos[:, ankle], target)
        turn_thigh = rot.rotation_between(pos[:, knee] - pos[:, hip], new_knee - pos[:, hip])
        hip_glob = turn_thigh @ glob[:, hip]
        old_shin = turn_thigh @ (pos[:, ankle] - pos[:, knee])[..., None]
        turn_shin = rot.rotation_between(old_shin[..., 0], target - new_knee)
        knee_glob = turn_shin @ turn_thigh @ glob[:, knee]
        parent = glob[:, motion.skeleton.parents[hip]]
        new_local = {
            hip: np.swapaxes(parent, -1, -2) @ hip_glob,
            knee: np.swapaxes(hip_glob, -1, -2) @ knee_glob,
            ankle: np.swapaxes(knee_glob, -1, -2) @ glob[:, ankle],  # the foot keeps its orientation
        }
        quats = quats.copy()
        for joint, value in new_local.items():
            quats[moving, joint] = rot.matrix_to_quat(value[moving])
            quats[:, joint] = rot.quat_continuous(quats[:, joint])
    return replace(motion, local_rotations=quats)
