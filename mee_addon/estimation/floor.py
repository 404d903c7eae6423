"""The floor level over a take, from foot contacts and the SLAM point cloud (supplement 4.2).

F_est measures heights from the floor, so a performer who climbs stairs or steps onto a
platform needs the floor to follow. At a frame where a foot is in contact (probability above
``CONTACT_THRESHOLD``), the foot's sole point is projected onto the point cloud: the points
within ``SEARCH_RADIUS_M`` of it give the floor height there (their median height), or, with
fewer than ``MIN_POINTS`` of them, the sole point's own height does. The floor takes that new
height unless one of the paper's three rules says not to:

1. the change is less than ``MIN_CHANGE_M``;
2. both feet were in contact for the ``STEADY_FRAMES`` frames before and stay in contact for
   this frame and the ``STEADY_FRAMES`` after (standing still: nothing new to learn);
3. the previous update was less than ``MIN_INTERVAL_FRAMES`` frames ago.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

CONTACT_THRESHOLD = 0.5
SEARCH_RADIUS_M = 0.15
MIN_POINTS = 10
MIN_CHANGE_M = 0.1
STEADY_FRAMES = 5
MIN_INTERVAL_FRAMES = 25


def both_feet_steady(contact: np.ndarray, t: int) -> bool:
    """Rule 2: both feet in contact over t-5..t-1 and over t..t+5 (frames that exist)."""
    before = contact[max(0, t - STEADY_FRAMES):t]
    after = contact[t:t + STEADY_FRAMES + 1]
    return len(before) == STEADY_FRAMES and bool(before.all()) and bool(after.all())


def floor_height_at(sole: np.ndarray, tree: cKDTree | None, heights: np.ndarray) -> float:
    """The floor height below a sole point: the median of nearby cloud points, else its own height."""
    if tree is not None:
        near = tree.query_ball_point(sole, SEARCH_RADIUS_M)
        if len(near) >= MIN_POINTS:
            return float(np.median(heights[near]))
    return float(sole[2])


def update_floor(sole: np.ndarray, contact_prob: np.ndarray, points: np.ndarray | None = None, initial: float = 0.0) -> np.ndarray:
    """Floor height at every frame (T,).

    ``sole`` (T, 2, 3) are the sole points of the left and right foot in the world,
    ``contact_prob`` (T, 2) F_est's contact probabilities, ``points`` (N, 3) the world point
    cloud (None or empty: every candidate is a sole height). A new height applies from the
    frame that found it on.
    """
    contact = np.asarray(contact_prob) > CONTACT_THRESHOLD
    pts = np.zeros((0, 3)) if points is None else np.asarray(points, dtype=np.float64).reshape(-1, 3)
    tree = cKDTree(pts) if len(pts) else None
    floor = np.empty(len(sole))
    level, last = float(initial), -MIN_INTERVAL_FRAMES
    for t in range(len(sole)):
        feet = np.flatnonzero(contact[t])
        if len(feet) and t - last >= MIN_INTERVAL_FRAMES and not both_feet_steady(contact, t):
            foot = feet[np.argmin(sole[t, feet, 2])]
            candidate = floor_height_at(sole[t, foot], tree, pts[:, 2])
            if abs(candidate - level) >= MIN_CHANGE_M:
                level, last = candidate, t
        floor[t] = level
    return floor
