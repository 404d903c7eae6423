"""Motion metrics of DESIGN.md section 3, over the 22 body joints, in world space.

Numpy only (no torch), so ``eval`` on a take stays light.

Units as the command line reports them: centimetres, centimetres a second, and jitter (the
mean magnitude of the third time derivative of joint positions) in m/s^3, as in the paper.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from ..motion_io import load_motion
from ..skeleton import BODY_JOINTS, WRISTS


def jitter(positions: np.ndarray, fps: float) -> float:
    """Mean jerk magnitude (m/s^3) of (T, J, 3) positions; 0 when too short to tell."""
    if len(positions) < 4:
        return 0.0
    return float(np.linalg.norm(np.diff(positions, n=3, axis=0), axis=-1).mean() * fps**3)


def joint_errors(predicted: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """(T, 22) distances (metres) between predicted and true body joints, both world, (T, >=22, 3)."""
    return np.linalg.norm(np.asarray(predicted)[:, list(BODY_JOINTS)] - np.asarray(truth)[:, list(BODY_JOINTS)], axis=-1)


def motion_metrics(predicted: np.ndarray, truth: np.ndarray, fps: float) -> dict:
    """Errors of predicted joint positions (T, >=22, 3) against the truth, both world, metres."""
    pred = np.asarray(predicted)[:, list(BODY_JOINTS)]
    gt = np.asarray(truth)[:, list(BODY_JOINTS)]
    err = joint_errors(predicted, truth)
    rel = np.linalg.norm((pred - pred[:, :1]) - (gt - gt[:, :1]), axis=-1)
    vel = np.linalg.norm(np.diff(pred, axis=0) - np.diff(gt, axis=0), axis=-1) * fps
    return {
        "frames": int(len(pred)),
        "mpjpe_cm": float(100 * err.mean()),
        "rmpjpe_cm": float(100 * rel.mean()),
        "root_pe_cm": float(100 * err[:, 0].mean()),
        "mpjve_cms": float(100 * vel.mean()) if len(vel) else 0.0,
        "jitter": jitter(pred, fps),
        "jitter_gt": jitter(gt, fps),
        "wrist_pe_cm": float(100 * np.linalg.norm(np.asarray(predicted)[:, list(WRISTS)] - np.asarray(truth)[:, list(WRISTS)], axis=-1).mean()),
    }


def evaluate_take_motion(take: Path, gt: dict, which: str) -> dict:
    """EVALUATORS entry: the take's ``motion_<which>.npz`` over the performance frames."""
    path = take / f"motion_{which}.npz"
    if not path.exists():
        return {}
    predicted = load_motion(path).joint_positions()
    truth = np.asarray(gt["joint_positions"])
    start, stop = int(gt["performance_start"]), min(len(predicted), len(truth))
    if stop - start < 2:
        raise InputError(path, f"covers {len(predicted)} frames, not the performance ({start}..{len(truth)})",
                         "Run the estimation stage again on the whole take")
    return motion_metrics(predicted[start:stop], truth[start:stop], float(gt["fps"]))
