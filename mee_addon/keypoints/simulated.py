"""The hand detector of synthetic takes: the true wrists projected, then spoiled as a real
detector spoils them.

The renderer draws hands as flat-shaded capsules that no learned detector recognises, and
evaluating F_opt on perfect keypoints would flatter it. So a synthetic take's detections are
the ground truth's wrists and hand centres projected through the true camera and lens, with
each failure a real detector (MediaPipe Hands on egocentric footage) shows, at these rates:

- pixel noise: Gaussian, ``NOISE_PX`` per axis (at 640 pixels across; scaled with the width);
- outliers: ``OUTLIER_RATE`` of detections land ``OUTLIER_PX`` away (a knuckle taken for the
  wrist, a sleeve edge);
- dropouts: a visible hand is missed in bursts, ``DROPOUT_RATE`` of its frames in runs of
  ``DROPOUT_BURST`` frames on average (blur, the hand at the picture's edge);
- left/right swaps: ``SWAP_RATE`` of detections carry the other hand's label;
- false positives: in ``FALSE_POSITIVE_RATE`` of frames a hand is reported where there is none
  (a face, a doorknob), anywhere in the lower two thirds of the picture.

A hand counts as visible when its wrist projects inside the picture at least ``MIN_DEPTH_M`` in
front of the camera. Everything is drawn from the take's seed, so the keypoints of a take are
the same at every run.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..lens import Lens
from ..skeleton import SMPL_JOINTS
from .detections import Detection

NOISE_PX = 3.0
OUTLIER_RATE = 0.03
OUTLIER_PX = (15.0, 50.0)
DROPOUT_RATE = 0.15
DROPOUT_BURST = 5.0
SWAP_RATE = 0.03
FALSE_POSITIVE_RATE = 0.02
MIN_DEPTH_M = 0.1
SCORE = (0.7, 1.0)
FALSE_SCORE = (0.5, 0.9)
WRISTS = {"left": SMPL_JOINTS.index("left_wrist"), "right": SMPL_JOINTS.index("right_wrist")}
HANDS = {"left": SMPL_JOINTS.index("left_hand"), "right": SMPL_JOINTS.index("right_hand")}
RATES = {"noise_px": NOISE_PX, "outlier_rate": OUTLIER_RATE, "outlier_px": list(OUTLIER_PX), "dropout_rate": DROPOUT_RATE,
         "dropout_burst_frames": DROPOUT_BURST, "swap_rate": SWAP_RATE, "false_positive_rate": FALSE_POSITIVE_RATE}


def true_keypoints(gt: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], Lens]:
    """Per hand the true wrist and hand-centre pixels (N, 2), NaN where not visible, and the lens."""
    lens = Lens.from_json(json.loads(str(gt["lens_json"])))
    R, p = np.asarray(gt["image_R_wc"]), np.asarray(gt["camera_p_wc"])
    joints = np.asarray(gt["joint_positions"])
    wrists, centres = {}, {}
    for side in WRISTS:
        points = np.stack([joints[:, WRISTS[side]], 0.5 * (joints[:, WRISTS[side]] + joints[:, HANDS[side]])], axis=1)
        cam = np.einsum("nji,nkj->nki", R, points - p[:, None])
        uv = lens.project(cam)
        inside = (cam[:, 0, 2] > MIN_DEPTH_M) & np.isfinite(uv[:, 0]).all(-1)
        inside &= (uv[:, 0, 0] >= 0) & (uv[:, 0, 0] < lens.width) & (uv[:, 0, 1] >= 0) & (uv[:, 0, 1] < lens.height)
        uv[~inside] = np.nan
        wrists[side], centres[side] = uv[:, 0], uv[:, 1]
    return wrists, centres, lens


def _dropouts(rng: np.random.Generator, frames: int) -> np.ndarray:
    """Missed frames as a two-state chain: bursts of DROPOUT_BURST frames, DROPOUT_RATE in all."""
    leave = 1.0 / DROPOUT_BURST
    enter = leave * DROPOUT_RATE / (1.0 - DROPOUT_RATE)
    missed = np.zeros(frames, dtype=bool)
    state = False
    for k, u in enumerate(rng.random(frames)):
        state = (u >= leave) if state else (u < enter)
        missed[k] = state
    return missed


def simulated_detections(gt_path: Path, seed: int) -> tuple[list[list[Detection]], dict]:
    """Per video frame the spoiled detections of a synthetic take, and what was done to them."""
    try:
        with np.load(gt_path) as data:
            gt = dict(data)
        wrists, centres, lens = true_keypoints(gt)
    except (OSError, KeyError, ValueError, TypeError) as exc:
        raise InputError(gt_path, f"has no ground-truth camera and joints to simulate keypoints from ({exc})",
                         "Make the take again with: python -m mee_addon synth") from exc
    rng = np.random.default_rng([seed, 14])
    frames = len(next(iter(wrists.values())))
    scale = lens.width / 640.0
    out: list[list[Detection]] = [[] for _ in range(frames)]
    counts = {"visible": 0, "dropped": 0, "outliers": 0, "swapped": 0, "false_positives": 0}
    for side in WRISTS:
        missed = _dropouts(rng, frames)
        noise = rng.normal(0.0, NOISE_PX * scale, (frames, 2, 2))
        outlier = rng.random(frames) < OUTLIER_RATE
        jump = rng.uniform(*OUTLIER_PX, frames) * scale
        angle = rng.uniform(0, 2 * np.pi, frames)
        swapped = rng.random(frames) < SWAP_RATE
        scores = rng.uniform(*SCORE, frames)
        for k in np.flatnonzero(np.isfinite(wrists[side][:, 0])):
            counts["visible"] += 1
            if missed[k]:
                counts["dropped"] += 1
                continue
            wrist, centre = wrists[side][k] + noise[k, 0], centres[side][k] + noise[k, 1]
            if outlier[k]:
                counts["outliers"] += 1
                wrist = wrist + jump[k] * np.array([np.cos(angle[k]), np.sin(angle[k])])
            label = side
            if swapped[k]:
                counts["swapped"] += 1
                label = "right" if side == "left" else "left"
            out[k].append(Detection(wrist, centre, float(scores[k]), label))
    for k in np.flatnonzero(rng.random(frames) < FALSE_POSITIVE_RATE):
        counts["false_positives"] += 1
        at = np.array([rng.uniform(0, lens.width), rng.uniform(lens.height / 3, lens.height)])
        out[k].append(Detection(at, at + rng.normal(0, 10 * scale, 2), float(rng.uniform(*FALSE_SCORE)), str(rng.choice(["left", "right"]))))
    return out, {"rates": RATES, "counts": counts}
