"""``bench --only optimise``: F_opt over a minute of motion whose every window has keypoints.

The cues come from a camera held a metre ahead of the head and looking back at the body, which
sees both hands in every frame: the worst case for speed (a head camera sees the hands in a
fraction of the frames, and windows without keypoints cost nothing). The estimate is the motion
with its right elbow bent 30 degrees the wrong way, so there is something to correct.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from ..estimation.dataset import contact_labels
from ..motion import Motion
from ..rotations import axis_angle_to_quat, quat_multiply
from ..skeleton import SMPL_JOINTS
from .cues import POINTS, WristCues

HEAD = SMPL_JOINTS.index("head")
ELBOW = SMPL_JOINTS.index("right_elbow")
#: The cues' points as (joint, the joint the point lies halfway to, or None).
_POINT_JOINTS = [(SMPL_JOINTS.index(f"{side}_wrist"), SMPL_JOINTS.index(f"{side}_hand") if "centre" in name else None)
                 for name in POINTS for side in [name.split()[0]]]


def bent_elbow(motion: Motion, degrees: float = 30.0) -> Motion:
    """``motion`` with the right elbow turned ``degrees`` about its local z in every frame."""
    quats = motion.local_rotations.copy()
    turn = axis_angle_to_quat(np.radians([0.0, 0.0, degrees]))
    quats[:, ELBOW] = quat_multiply(quats[:, ELBOW], np.broadcast_to(turn, quats[:, ELBOW].shape))
    return Motion(motion.skeleton, motion.fps, motion.root_translation, quats)


def stick_camera_cues(motion: Motion, frames: np.ndarray, points: tuple[int, ...] = (0, 1, 2, 3),
                      focal_px: float = 290.0) -> WristCues:
    """Exact cues of ``motion``'s hands in ``frames`` from a camera a metre ahead of the head,
    turning with it and looking back at the body 20 degrees down (the rest pose faces -y)."""
    pos, glob = motion.global_transforms()
    n = motion.num_frames
    back = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])  # camera x, y, z = rest x, -z, +y
    tilt = np.array([[1.0, 0, 0], [0, np.cos(0.35), np.sin(0.35)], [0, -np.sin(0.35), np.cos(0.35)]])
    R_wc = glob[:, HEAD] @ (back @ tilt)
    p_wc = pos[:, HEAD] + glob[:, HEAD] @ np.array([0.0, -1.0, 0.0])
    rays, weight = np.zeros((n, len(POINTS), 3)), np.zeros((n, len(POINTS)))
    for point in points:
        joint, towards = _POINT_JOINTS[point]
        target = pos[:, joint] if towards is None else 0.5 * (pos[:, joint] + pos[:, towards])
        d = np.einsum("nji,nj->ni", R_wc, target - p_wc)
        rays[:, point] = d / np.linalg.norm(d, axis=1, keepdims=True)
        weight[frames, point] = 1.0
    return WristCues(rays, weight, R_wc, p_wc, focal_px)


def measure_speed(motion: Motion, repeat: int, threads: int = 2) -> dict:
    """Median wall time of F_opt over ``motion`` (``repeat`` runs, at most 3), and its ratio to the take's length."""
    import torch

    from .manifold_checkpoint import load_manifold
    from .model_clock import refine_at_any_rate

    torch.set_num_threads(threads)
    model, _ = load_manifold()
    estimate = bent_elbow(motion)
    cues = stick_camera_cues(motion, np.arange(motion.num_frames))
    contact = contact_labels(motion.joint_positions(), motion.fps).astype(float)
    runs, summary = [], {}
    for _ in range(max(1, min(repeat, 3))):
        start = time.perf_counter()
        summary = refine_at_any_rate(model, estimate, contact, cues).summary
        runs.append(time.perf_counter() - start)
    wall = statistics.median(runs)
    return {"take_s": round(motion.duration_s, 2), "windows": summary["windows_with_cues"], "steps": summary["steps"],
            "wall_s": round(wall, 2), "realtime_factor": round(motion.duration_s / wall, 2), "threads": threads,
            "runs": len(runs)}
