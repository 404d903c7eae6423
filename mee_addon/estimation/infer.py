"""F_est over a whole take: overlapping windows, blended so no window boundary shows.

Windows of 40 frames start every ``window / overlap`` frames; each frame is a weighted mean of
the ``overlap`` windows that cover it, with weights sin^2(pi (k + 1/2) / W) of its position k
in each window. Those weights fall to almost zero at a window's ends and sum to the same
constant for every frame, so a frame's result moves smoothly from one window to the next
instead of jumping where one window stops. Frames before the first and after the last are
the end frames held, so a take of any length, even shorter than a window, is covered.
Windows are independent, so they run as one batch; a growing stream can be processed the same
way, a frame being final once the last window covering it has all its frames and the smoothing
below has the few frames after it.

The blend still lets each window's own frame-to-frame noise through, so the blended root and
6D rotations are then smoothed over time by a Gaussian of ``smooth_frames`` (a 6D mean is
re-orthonormalised like the blend's), which is where most of the jitter went.

Each window is also estimated as its mirror image (the same performance done left-handed,
``mirror``) and the two are averaged, which leaves F_est no handedness of its own: a take and its
mirror image give mirror-image motions.
"""

from __future__ import annotations

import os

import numpy as np
import torch
from scipy.ndimage import gaussian_filter1d

from .. import rotations_torch as rt
from ..errors import InputError
from ..motion import Motion
from ..skeleton import END_EFFECTORS, SMPL_JOINTS, SMPL_PARENTS, Skeleton
from .checkpoint import DEFAULT_WEIGHTS, load_checkpoint
from .dataset import FPS, WRISTS
from .features import BODY_JOINTS, HEAD, decode_world, input_features
from .inputs import SensorInputs
from .mirror import mirror_sensors, unmirror_ends, unmirror_estimate
from .result import Estimate

#: Windows blended per frame. Four (a window every 10 frames) against two: on the validation
#: split MPJVE 31.4 -> 30.6 cm/s and jitter 175 -> 165 m/s^3 on unseen styles, 11.3 -> 10.9 cm/s
#: on seen ones, MPJPE 0.04 cm lower; eight gains a further 1-2 % at twice the cost.
DEFAULT_OVERLAP = 4
#: The Gaussian's standard deviation, in frames of F_est's 30 fps clock, that smooths the blend
#: (33 ms). With run E's weights through the whole pipeline (SLAM head) on four takes of a style
#: no model trained on, MPJVE 30.1 -> 25.8 cm/s at the same MPJPE (15.64 -> 15.65 cm), jitter
#: 474 -> 124 m/s^3 on the worst take; with the ground-truth head, unseen styles' MPJVE 22.3 ->
#: 22.2, seen styles' 10.3 -> 10.7 and MPJPE 2.42 -> 2.45 cm (0.75 frames: 26.6 through the
#: pipeline; 1.5: 26.4, the run's MPJVE rising).
DEFAULT_SMOOTH_FRAMES = 1.0
#: Whether each window is also estimated as its mirror image and the two averaged, where the
#: weights keep their rig's twists. With run M's weights: unseen styles 5.65 -> 5.59 cm and MPJVE
#: 22.6 -> 22.1 cm/s, seen styles 2.40 -> 2.37 cm and 9.9 -> 9.6 cm/s, at half the speed.
DEFAULT_MIRROR = True
#: The smoothing Gaussian's reach, in standard deviations (scipy's default, named so a stream
#: knows how long a frame waits).
SMOOTH_TRUNCATE = 4.0
#: Windows the network sees at once: larger batches ran slower per window on the 2-core machine.
BATCH_WINDOWS = 256


def window_weights(window: int) -> np.ndarray:
    return np.sin(np.pi * (np.arange(window) + 0.5) / window) ** 2


def window_starts(frames: int, window: int, overlap: int) -> np.ndarray:
    """Starts of every window covering some frame of ``0..frames-1``, each frame by ``overlap`` windows."""
    stride = window // overlap
    return np.arange(-(window - stride), frames, stride)


class Estimator:
    """A loaded F_est checkpoint, ready to estimate whole takes."""

    def __init__(self, weights: str | os.PathLike | None = None, overlap: int = DEFAULT_OVERLAP,
                 smooth_frames: float = DEFAULT_SMOOTH_FRAMES, mirror: bool | None = None) -> None:
        """``mirror`` None averages with the mirror image where the weights allow (``DEFAULT_MIRROR``
        and weights that keep their rig's twists); True insists, False never does."""
        self.path = str(weights or DEFAULT_WEIGHTS)
        if not smooth_frames >= 0:
            raise ValueError(f"smooth_frames must be 0 (no smoothing) or more, not {smooth_frames}")
        self.smooth_frames = float(smooth_frames)
        self.model, self.info = load_checkpoint(self.path)
        self.mirror = DEFAULT_MIRROR and self.model.knows_mirror_twists if mirror is None else bool(mirror)
        if self.mirror and not self.model.knows_mirror_twists:
            raise InputError(self.path, "these weights were trained before F_est kept its rig's mirror twists, "
                             "so they cannot estimate a take's mirror image", "Estimate without mirror averaging (mirror=False)")
        self.window = self.model.cfg.window
        if self.window % overlap or overlap < 2:
            raise ValueError(f"overlap must divide the window ({self.window}) and be at least 2")
        self.overlap = overlap

    @property
    def frames_until_final(self) -> int:
        """How many frames a growing stream must run past a frame before that frame's result is
        final: the last window covering it, then the smoothing's reach."""
        return self.window + int(SMOOTH_TRUNCATE * self.smooth_frames + 0.5)  # scipy's radius

    def performer(self, standing_head_z: np.ndarray) -> Skeleton:
        """The body F_est learned, scaled to a performer's standing head heights (any number of
        frames; their median counts)."""
        head = float(self.model.body_standing_heights[0])
        return Skeleton(SMPL_JOINTS, SMPL_PARENTS, self._trained_body().offsets * (float(np.median(standing_head_z)) / head))

    def standing_toes_m(self, skeleton: Skeleton) -> float:
        """How high ``skeleton``'s toe joints stand above the floor: the trained body's height
        scaled by stature, as the body itself is (``performer``)."""
        return float(self.model.body_standing_heights[1]) * skeleton.stature() / self._trained_body().stature()

    def _trained_body(self) -> Skeleton:
        return Skeleton(SMPL_JOINTS, SMPL_PARENTS, self.model.body_offsets.double().numpy())

    @torch.no_grad()
    def estimate(self, inputs: SensorInputs, floor: np.ndarray | None = None) -> Estimate:
        """The motion of a whole sequence; ``floor`` (T,) is the floor height at each frame (default 0)."""
        if abs(inputs.fps - FPS) > 0.02 * FPS:
            raise InputError(None, f"the sensors run at {inputs.fps:.2f} frames a second; F_est was trained at {FPS:.0f}",
                             "Put the sensors on F_est's clock first: estimation.frame_rate.to_model_clock")
        frames, window = inputs.num_frames, self.window
        floor = np.zeros(frames) if floor is None else np.asarray(floor, dtype=np.float64)
        starts = window_starts(frames, window, self.overlap)
        index = np.clip(starts[:, None] + np.arange(window), 0, frames - 1)
        head_pos = inputs.head_pos - np.stack([np.zeros(frames), np.zeros(frames), floor], axis=-1)
        weights = torch.from_numpy(window_weights(window)).float()
        root = torch.zeros(frames, 3)
        sixd = torch.zeros(frames, BODY_JOINTS, 6)
        logits = torch.zeros(frames, 2)
        ends = torch.zeros(frames, len(END_EFFECTORS), 3)
        total = torch.zeros(frames)
        arrays = [torch.from_numpy(np.asarray(a, dtype=np.float32)) for a in (head_pos, inputs.head_rot, inputs.wrist_rot, inputs.wrist_acc)]
        per_batch = BATCH_WINDOWS // (2 if self.mirror else 1)  # the mirror images ride in the same batch
        for chunk in np.array_split(np.arange(len(starts)), max(1, int(np.ceil(len(starts) / per_batch)))):
            idx = torch.from_numpy(index[chunk])
            w_root, w_sixd, w_logits, w_ends = self._windows(*(a[idx] for a in arrays))
            # Only frames inside the sequence count; the held frames before and after do not.
            frame_of = starts[chunk][:, None] + np.arange(window)
            inside = torch.from_numpy((frame_of >= 0) & (frame_of < frames))
            targets = torch.from_numpy(frame_of)[inside]
            w = weights.expand(len(chunk), window)[inside]
            root.index_add_(0, targets, w[:, None] * w_root[inside])
            sixd.index_add_(0, targets, w[:, None, None] * w_sixd[inside])
            logits.index_add_(0, targets, w[:, None] * w_logits[inside])
            ends.index_add_(0, targets, w[:, None, None] * w_ends[inside])
            total.index_add_(0, targets, w)
        root = (root / total[:, None]).double().numpy()
        ends = (ends / total[:, None, None]).double().numpy()
        root[:, 2] += floor  # before smoothing: heights above a floor that steps jump, the world's do not
        ends[..., 2] += floor[:, None]
        sixd = (sixd / total[:, None, None]).double().numpy()
        head = inputs.head_pos  # smoothed as the body is, so the body put on it keeps that smoothness
        if self.smooth_frames > 0:
            root, sixd, ends, head = (gaussian_filter1d(a, self.smooth_frames, axis=0, mode="nearest", truncate=SMOOTH_TRUNCATE)
                                      for a in (root, sixd, ends, head))
        rotations = rt.sixd_to_matrix(torch.from_numpy(sixd)).numpy()
        contact = torch.sigmoid(logits / total[:, None]).double().numpy()
        return Estimate(root, rotations, contact, ends if self.model.cfg.two_stage else None, inputs.wrist_acc, head,
                        inputs.wrist_acc_measured)

    def _windows(self, head_pos: torch.Tensor, head_rot: torch.Tensor, wrist_rot: torch.Tensor,
                 wrist_acc: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Per window (B, W, ...): world root, the local rotations in 6D (the root's in world
        axes), contact logits and F_ee's ends in the world (zeros for a single-stage model); with
        ``mirror``, the mean of the take's and its mirror image's."""
        views = [(head_pos, head_rot, wrist_rot, wrist_acc)]
        twists = self.model.mirror_twists
        if self.mirror:
            views.append(mirror_sensors(head_pos, head_rot, wrist_rot, wrist_acc, twists, HEAD, WRISTS))
        features, frames = zip(*(input_features(*v, dual=self.model.cfg.dual, integrated=self.model.cfg.integrated) for v in views), strict=True)
        out = self.model(torch.cat(features))
        results = []
        for i, (view, frame) in enumerate(zip(views, frames, strict=True)):
            part = slice(i * len(head_pos), (i + 1) * len(head_pos))
            w_root, w_rot = decode_world(frame, view[0], out["root"][part], rt.sixd_to_matrix(out["rot6d"][part]))
            w_logits = out["contact_logits"][part]
            w_ends = (view[0][:, :, None] + frame.to_world(out["end_effectors"][part]) if "end_effectors" in out
                      else torch.zeros(w_root.shape[:2] + (len(END_EFFECTORS), 3)))
            if i:
                w_root, w_rot, w_logits = unmirror_estimate(w_root, w_rot, w_logits, twists)
                w_ends = unmirror_ends(w_ends)
            results.append((w_root, rt.matrix_to_6d(w_rot), w_logits, w_ends))
        return tuple(torch.stack(r).mean(0) for r in zip(*results, strict=True))


def measure_speed(motion: Motion, repeat: int, threads: int = 2, weights: str | os.PathLike | None = None) -> dict:
    """Frames a second of a take's motion made from its sensors (``Estimator.estimate``, then
    ``Estimate.motion``: the limbs' reach, the feet held and their toes put down) over the whole
    motion, median of ``repeat`` runs; and of the estimate alone."""
    import time

    from .inputs import from_motion

    previous = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        estimator = Estimator(weights)
        inputs = from_motion(motion)
        toes_z = np.full(inputs.num_frames, estimator.standing_toes_m(motion.skeleton))  # on a level floor
        estimator.estimate(inputs.slice(0, 200)).motion(motion.skeleton, motion.fps, toes_z=toes_z[:200])  # warm-up: first calls allocate
        whole, alone = [], []
        for _ in range(max(1, repeat)):
            start = time.perf_counter()
            estimate = estimator.estimate(inputs)
            estimated = time.perf_counter()
            estimate.motion(motion.skeleton, motion.fps, toes_z=toes_z)
            whole.append(time.perf_counter() - start)
            alone.append(estimated - start)
    finally:
        torch.set_num_threads(previous)
    median = float(np.median(whole))
    return {"frames": inputs.num_frames, "threads": threads, "overlap": estimator.overlap,
            "seconds_median": round(median, 4), "frames_per_s": round(inputs.num_frames / median, 1),
            "estimate_only_frames_per_s": round(inputs.num_frames / float(np.median(alone)), 1)}
