"""The egocentric cue F_opt fits to: rays through the keypoints, from where the picture was taken.

A keypoint is compared with the wrist as a direction from the camera, not as a pixel: a
Wide lens's distortion then never enters the optimisation (the lens turns each keypoint into
its ray once, exactly), and the error stays meaningful at a fisheye's edge. It is scaled
back to pixels by the focal length, so the robust loss's scale reads in pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..keypoints.head_view import HeadView
from ..keypoints.schema import SIDES, SOURCES, Keypoints

#: How much more an animator's marker counts than a detection of the same confidence.
USER_WEIGHT = 10.0


#: The points a frame's cues are of, in this order.
POINTS = ("left wrist", "right wrist", "left hand centre", "right hand centre")


@dataclass(frozen=True)
class WristCues:
    """Per frame and point of ``POINTS``: the keypoint's ray in camera axes and its weight (0: none).

    The hand's centre besides the wrist is what tells how far the hand is: one ray leaves the
    wrist anywhere along it, but the wrist-to-centre segment (its direction from the watch's
    rotation, its length the hand's) looks shorter the further away the hand is."""

    rays: np.ndarray  # (N, 4, 3) unit rays, camera axes
    weight: np.ndarray  # (N, 4)
    R_wc: np.ndarray  # (N, 3, 3) the picture's camera to world
    p_wc: np.ndarray  # (N, 3)
    focal_px: float

    @property
    def frames_with_cue(self) -> np.ndarray:
        return (self.weight > 0).any(axis=1)


def wrist_cues(keypoints: Keypoints, view: HeadView, frames: int) -> WristCues:
    """The cues of ``frames`` video frames: only frames the camera was solved in carry weight."""
    rays = np.zeros((frames, len(POINTS), 3))
    weight = np.zeros((frames, len(POINTS)))
    n = min(frames, keypoints.frames, len(view.seen))
    user = SOURCES.index("user")
    for k, side in enumerate(SIDES):
        hand = keypoints.hands[side]
        present = hand.present[:n] & view.seen[:n]
        trust = hand.confidence[:n] * np.where(hand.source[:n] == user, USER_WEIGHT, 1.0)
        for point, pixels in ((k, hand.wrist), (k + 2, hand.centre)):
            ray = view.lens.rays(np.nan_to_num(pixels[:n]))
            valid = present & np.isfinite(ray).all(axis=1)
            rays[:n, point][valid] = ray[valid]
            weight[:n, point][valid] = trust[valid]
    R = np.broadcast_to(np.eye(3), (frames, 3, 3)).copy()
    p = np.zeros((frames, 3))
    R[:n], p[:n] = view.R_wc[:n], view.p_wc[:n]
    return WristCues(rays, weight, R, p, float(view.lens.fx))
