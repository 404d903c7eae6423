"""``eval``'s wrist figures where the head camera saw the hands: what F_opt is for.

Over the performance's frames in which a hand has a keypoint, the wrist's error in the world
(``wrist_seen_pe_cm``) and relative to the head (``wrist_seen_head_rel_cm``: the part F_opt
can mend, since it fits the wrists to rays from the measured camera and any error of the
camera's placement in the world moves both alike).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..motion_io import load_motion
from ..skeleton import SMPL_JOINTS, WRISTS
from .schema import SIDES, read_keypoints

HEAD = SMPL_JOINTS.index("head")


def evaluate_seen_wrists(take: Path, gt: dict, which: str) -> dict:
    """EVALUATORS entry: needs ``keypoints.json`` and ``motion_<which>.npz``."""
    motion_path, keypoints_path = take / f"motion_{which}.npz", take / "keypoints.json"
    if not motion_path.exists() or not keypoints_path.exists():
        return {}
    predicted = load_motion(motion_path).joint_positions()
    truth = np.asarray(gt["joint_positions"])
    keypoints = read_keypoints(keypoints_path)
    n = min(len(predicted), len(truth), keypoints.frames)
    start = int(gt["performance_start"])
    world, relative = [], []
    for k, side in enumerate(SIDES):
        seen = keypoints.hands[side].present[:n].copy()
        seen[:start] = False
        j = WRISTS[k]
        world.append(np.linalg.norm(predicted[:n][seen, j] - truth[:n][seen, j], axis=-1))
        relative.append(np.linalg.norm((predicted[:n][seen, j] - predicted[:n][seen, HEAD]) - (truth[:n][seen, j] - truth[:n][seen, HEAD]), axis=-1))
    world_all, relative_all = np.concatenate(world), np.concatenate(relative)
    if not len(world_all):
        return {"wrist_seen_frames": 0}
    return {"wrist_seen_frames": int(len(world_all)), "wrist_seen_pe_cm": float(100 * world_all.mean()),
            "wrist_seen_head_rel_cm": float(100 * relative_all.mean())}
