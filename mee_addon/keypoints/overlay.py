"""What the viewport overlay draws through the head camera: the keypoints, coloured by where
they came from, beside the current motion's wrists.

Computed here, apart from the drawing (``panels/keypoint_overlay``), so a test can check
where each point lands without a screen. Everything is a point in the world: a wrist is where
the motion puts it; a keypoint is a point on its ray, ``KEYPOINT_DEPTH_M`` in front of the
camera, so it lands on its pixel when the viewport looks through the head camera. A keypoint
far from its wrist in the picture is a place to look: the detector got it wrong, or the motion
did.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .head_view import HeadView
from .schema import NONE, SIDES, SOURCES, Keypoints

KEYPOINT_DEPTH_M = 0.5
#: RGBA per kind of point: keypoints by source, and the motion's wrists.
COLOURS = {"detected": (0.2, 0.9, 0.3, 1.0), "tracked": (1.0, 0.75, 0.1, 1.0), "user": (0.25, 0.6, 1.0, 1.0),
           "motion": (1.0, 0.25, 0.25, 1.0)}


@dataclass(frozen=True)
class OverlayPoint:
    position: np.ndarray  # (3,) world
    kind: str  # a key of COLOURS
    label: str  # e.g. "right wrist"


def overlay_points(view: HeadView, keypoints: Keypoints, wrists_world: np.ndarray, frame: int) -> list[OverlayPoint]:
    """The points of video frame ``frame``: each hand's motion wrist (``wrists_world`` (N, 2, 3),
    left then right) and its wrist keypoint where it has one and the camera was solved."""
    points: list[OverlayPoint] = []
    if not 0 <= frame < min(keypoints.frames, len(wrists_world), len(view.seen)):
        return points
    for k, side in enumerate(SIDES):
        points.append(OverlayPoint(np.asarray(wrists_world[frame, k], dtype=float), "motion", f"{side} wrist"))
        hand = keypoints.hands[side]
        if hand.source[frame] == NONE or not view.seen[frame]:
            continue
        ray = view.lens.rays(hand.wrist[frame])
        if not np.isfinite(ray).all():
            continue
        at = view.p_wc[frame] + view.R_wc[frame] @ (ray / ray[2] * KEYPOINT_DEPTH_M)
        points.append(OverlayPoint(at, SOURCES[hand.source[frame]], f"{side} wrist keypoint"))
    return points
