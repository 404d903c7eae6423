"""MPJPE split by whether the head camera had a pose in the aligned SLAM model.

A take can lose its camera where the view holds nothing to track (a turn towards a plain
wall), and there the motion has no head to follow: one MPJPE over the whole performance
mixes what the pipeline does with a head and what it does without one. This evaluator says
how much of the performance had a head and the error on each part, so a figure is read for
what it measures; it never replaces the whole-performance MPJPE.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..estimation.metrics import joint_errors
from ..motion_io import load_motion
from ..tracking.trajectory import LOST


def evaluate_head_tracked(take: Path, gt: dict, which: str) -> dict:
    """EVALUATORS entry: the performance's fraction of frames with a camera pose in the model
    calibration aligned, and the MPJPE (cm) of ``motion_<which>.npz`` on those frames and on
    the rest; where calibration joined other models to it (``model_bridge``), the fraction
    and MPJPE of their frames, which are part of the rest; {} until the motion, the camera
    and the calibration are all there."""
    paths = take / f"motion_{which}.npz", take / "camera.npz", take / "calibration.json"
    if not all(path.exists() for path in paths):
        return {}
    camera_json = json.loads(paths[2].read_text()).get("camera", {})
    model = camera_json.get("slam_model")
    if model is None:
        return {}
    joined_models = [b["model"] for b in camera_json.get("other_models", []) if b.get("joined")]
    with np.load(paths[1]) as camera:
        status = camera["status"]
        segment = camera["segment"] if "segment" in camera else np.where(status != LOST, 0, -1)  # one model
        posed = (status != LOST) & (segment == model)
        joined = (status != LOST) & np.isin(segment, joined_models)
    predicted = load_motion(paths[0]).joint_positions()
    start = int(gt["performance_start"])
    stop = min(len(predicted), len(gt["joint_positions"]), len(posed))
    if stop <= start:
        return {}
    error = joint_errors(predicted[start:stop], np.asarray(gt["joint_positions"])[start:stop]).mean(axis=1)
    tracked = posed[start:stop]
    result = {"perf_head_tracked_fraction": float(tracked.mean())}
    if tracked.any():
        result["mpjpe_head_tracked_cm"] = float(100 * error[tracked].mean())
    if not tracked.all():
        result["mpjpe_head_lost_cm"] = float(100 * error[~tracked].mean())
    if joined_models:
        bridged = joined[start:stop]
        result["perf_head_joined_fraction"] = float(bridged.mean())
        if bridged.any():
            result["mpjpe_head_joined_cm"] = float(100 * error[bridged].mean())
    return result
