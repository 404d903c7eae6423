"""The body's quick motion put on the head's, where the head read moves it.

F_est predicts the root relative to the head it reads, and every joint's rotation; down the
spine by forward kinematics its head lands about 2 cm from the one read (the unseen styles,
ground-truth head, run M), and that difference changes from frame to frame. Its quick part,
faster than ``QUICKER_THAN_S``, moves the whole body: the head read is the better judge of
the body's motion from frame to frame, once calibration has taken the camera's motion from
its accelerometer (``calibration.camera_path``). Its slow part stays: over seconds F_est's
body reads through the camera tracking's errors, and pinning all of it to the head made the
eight synthetic takes worse (MPJPE 13.52 -> 13.83 cm, MPJVE 32.1 -> 35.7 cm/s; weights README,
*Wrists on their watches' paths*). With the quick part, those takes' MPJVE 25.1 -> 24.3 cm/s,
the unseen styles' (ground-truth head) 19.0 -> 17.7 (*The body's quick motion on the head's*).
F_ee's ends, which the limbs reach next, stay where F_est put them: moving them with the body
gave 24.4 and 17.8.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.ndimage import gaussian_filter1d

from ..motion import Motion
from ..skeleton import SMPL_JOINTS

HEAD = SMPL_JOINTS.index("head")
#: The Gaussian (s) whose smoothing of the head's difference is the slow part left to F_est: 8
#: frames at 30 fps. 4 frames gave the eight takes' MPJVE 24.4 cm/s, 15 frames 24.3, 30 frames
#: 24.4 with MPJPE 13.36 against 13.33; the unseen styles 17.9, 17.7, 17.7 against 17.7.
QUICKER_THAN_S = 8 / 30


def head_pinned(motion: Motion, head_pos: np.ndarray) -> tuple[Motion, tuple[np.ndarray, np.ndarray]]:
    """``motion`` moved, frame by frame, by the quick part of the difference between ``head_pos``
    (T, 3, world) and its own head joint, with its ``global_transforms()``: the forward
    kinematics done here, moved with the body, so the limbs' reach next need not do it again."""
    positions, rotations = motion.global_transforms()
    offset = np.asarray(head_pos, dtype=np.float64) - positions[:, HEAD]
    quick = offset - gaussian_filter1d(offset, QUICKER_THAN_S * motion.fps, axis=0, mode="nearest")
    return replace(motion, root_translation=motion.root_translation + quick), (positions + quick[:, None], rotations)
