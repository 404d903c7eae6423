"""The head camera rig of synthetic sessions: a GoPro on a head strap.

In front of and above the head joint, pitched down so hands and the floor ahead are in
view, with a wide field of view like GoPro's Linear mode.
"""

from __future__ import annotations

import numpy as np

from .. import rotations as rot

IMAGE_SIZE = (640, 360)
HFOV_DEG = 92.0
#: Camera centre in the head joint's frame (T-pose: x left, y back, z up), metres.
CAMERA_IN_HEAD = np.array([0.0, -0.11, 0.09])
PITCH_DOWN_DEG = 18.0


def camera_in_head_rotation(pitch_down_deg: float = PITCH_DOWN_DEG) -> np.ndarray:
    """R_head_cam: OpenCV camera axes (x right, y down, z forward) in the head frame.

    The performer faces -Y with their left on +X, so the image's right is -X and forward -Y.
    """
    level = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, -1.0, 0.0]]).T  # columns: x, y, z
    return level @ rot.axis_rotation_matrix("X", np.radians(-pitch_down_deg))
