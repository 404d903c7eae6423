"""Arms and legs put where F_est's first stage says their ends are.

F_est predicts the wrists and ankles relative to the head directly (F_ee), then the whole body's
rotations from them (F_body); the body's own wrists and ankles, by forward kinematics down the
spine and the limbs, carry every joint's error on the way. Measured over the unseen styles'
windows (ground-truth head, run M), F_ee's wrists were 6.8 and 7.3 cm off, the body's 9.1 and
10.3; its ankles 8.8 and 8.7, the body's 11.4 and 11.3. So each limb reaches F_ee's end by
two-bone inverse kinematics (``limb_ik``). F_ee's frame-to-frame motion is noisier than the
body's, so only the slowly varying part of the difference is taken (a Gaussian over
``CORRECTION_SMOOTH_S``) and the body keeps its own motion on top: with the difference taken
whole the unseen styles' MPJVE rose from 21.1 to 22.7 cm/s. Low-passed over 4 frames, with the
feet held after it (``foot_lock``), the unseen styles' MPJPE is 4.56 cm against 5.45 with the
feet held alone, MPJVE 20.7 against 21.0, the seen styles' 2.21 against 2.40 (weights README,
*Limbs that reach F_ee's ends, and planted feet held still*). The wrists' targets are then moved
along the paths their watches' accelerations say (``watch_paths``), so each arm reaches once.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d

from ..motion import Motion
from ..skeleton import END_EFFECTORS, SMPL_JOINTS, WRISTS
from .limb_ik import reach
from .watch_paths import watch_paths

#: The limb (root, middle, end joints) that ends at each of F_ee's ``END_EFFECTORS``.
LIMB_OF_END = {
    SMPL_JOINTS.index(f"{side}_{parts[2]}"): tuple(SMPL_JOINTS.index(f"{side}_{p}") for p in parts)
    for parts in (("shoulder", "elbow", "wrist"), ("hip", "knee", "ankle")) for side in ("left", "right")
}
#: The Gaussian's standard deviation (s) over which the difference between F_ee's ends and the
#: body's is low-passed: 4 frames at 30 fps (2 frames: MPJVE 21.5, 8 frames: MPJPE 4.72).
CORRECTION_SMOOTH_S = 4 / 30


def reach_end_effectors(motion: Motion, end_effectors: np.ndarray | None, wrist_acc: np.ndarray | None = None,
                        transforms: tuple[np.ndarray, np.ndarray] | None = None,
                        wrist_acc_measured: np.ndarray | None = None) -> Motion:
    """``motion`` with its wrists and ankles moved towards F_ee's (T, 4, 3, world; ``END_EFFECTORS``'
    order) by the slowly varying part of the difference, then, given the watches' accelerations
    (T, 2, 3, world), its wrists along the paths those say (``watch_paths``). Either may be None;
    the arms and legs reach all their targets at once. ``transforms``: the motion's
    ``global_transforms()`` where the caller already has them; ``wrist_acc_measured`` (T, 2): the
    frames whose acceleration a watch measured (None: all)."""
    transforms = motion.global_transforms() if transforms is None else transforms
    pos = transforms[0]
    ends = list(END_EFFECTORS)
    targets = pos[:, ends]
    if end_effectors is not None:
        targets = targets + gaussian_filter1d(end_effectors - targets, CORRECTION_SMOOTH_S * motion.fps, axis=0, mode="nearest")
    if wrist_acc is not None:
        wrists = [ends.index(w) for w in WRISTS]
        targets[:, wrists] = watch_paths(targets[:, wrists], wrist_acc, motion.fps, wrist_acc_measured)
    return reach(motion, {LIMB_OF_END[end]: targets[:, k] for k, end in enumerate(ends)}, transforms)
