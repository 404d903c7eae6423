"""What F_est gives per frame, kept apart from the model so stages can move it between clocks without torch."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import rotations as rot
from ..motion import Motion
from ..skeleton import Skeleton
from .end_effectors import reach_end_effectors
from .foot_lock import lock_feet
from .head_pin import head_pinned


@dataclass(frozen=True)
class Estimate:
    """F_est's result per frame, in the world frame."""

    root: np.ndarray  # (T, 3)
    rotations: np.ndarray  # (T, 22, 3, 3) local rotations, the root's in the world
    contact_prob: np.ndarray  # (T, 2) left, right foot
    end_effectors: np.ndarray | None = None  # (T, 4, 3) F_ee's wrists and ankles in the world
    wrist_acc: np.ndarray | None = None  # (T, 2, 3) the watches' world accelerations it read, m/s^2
    head_pos: np.ndarray | None = None  # (T, 3) the head it read, world, smoothed as the body is
    wrist_acc_measured: np.ndarray | None = None  # (T, 2) bool: which of those a watch measured (None: all)

    def motion(self, skeleton: Skeleton, fps: float, limbs_reach: bool = True, feet_locked: bool = True,
               toes_z: np.ndarray | None = None, wrists_follow_watches: bool = True, on_the_head: bool = True) -> Motion:
        """As a ``Motion`` on ``skeleton``; joints F_est does not predict (the hands) keep their rest
        pose. ``on_the_head``: the body's quick motion put on the head's (``head_pin``);
        ``limbs_reach``: arms and legs moved towards F_ee's wrists and ankles
        (``end_effectors``); ``wrists_follow_watches``: then the wrists along the paths the
        watches' accelerations say (``watch_paths``); ``feet_locked``: then each foot held still
        where F_est says it is planted (``foot_lock``), and given ``toes_z`` (T,), where the toes
        stand with the foot flat on the floor, its toes put down there (ignored when the feet are
        not held)."""
        frames = len(self.root)
        quats = np.zeros((frames, skeleton.num_joints, 4))
        quats[..., 3] = 1.0
        quats[:, : self.rotations.shape[1]] = rot.matrix_to_quat(self.rotations)
        motion = Motion(skeleton, fps, self.root, rot.quat_continuous(quats))
        transforms = None
        if on_the_head and self.head_pos is not None:
            motion, transforms = head_pinned(motion, self.head_pos)
        ends = self.end_effectors if limbs_reach else None
        wrist_acc = self.wrist_acc if wrists_follow_watches else None
        if ends is not None or wrist_acc is not None:
            motion = reach_end_effectors(motion, ends, wrist_acc, transforms, self.wrist_acc_measured)
        return lock_feet(motion, self.contact_prob, toes_z) if feet_locked else motion
