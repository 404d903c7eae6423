"""The animator's corrections, read back from the markers they moved, added or disabled.

Blender shows each hand's wrist and centre as Movie Clip tracks (``bl_scene.keypoint_tracks``)
and hands their markers back here before F_opt runs again, as pixels per frame (NaN where a
marker is disabled or missing). A frame whose marker differs from ``keypoints.json`` by more
than ``MOVED_PX`` (moved, or added where there was none) becomes source ``user``, which F_opt
trusts above any detection; a keypoint whose marker the animator disabled is removed. Dragging
only the wrist marker takes the hand's centre along by the same offset (the hand moved), unless
the centre marker was moved too.
"""

from __future__ import annotations

import copy

import numpy as np

from .schema import SIDES, Keypoints

MOVED_PX = 0.5
POINTS = ("wrist", "centre")


def apply_corrections(keypoints: Keypoints, marks: dict[tuple[str, str], np.ndarray]) -> tuple[Keypoints, dict[str, int]]:
    """``keypoints`` with the markers' changes; ``marks[(side, point)]`` is (frames, 2) pixels."""
    out = copy.deepcopy(keypoints)
    counts = {"moved": 0, "added": 0, "removed": 0}
    for side in SIDES:
        hand = out.hands[side]
        wrist, centre = (np.asarray(marks[(side, point)], dtype=float)[: keypoints.frames] for point in POINTS)
        for frame in range(min(len(wrist), keypoints.frames)):
            shown = np.isfinite(wrist[frame]).all()
            if not shown:
                if hand.present[frame]:
                    hand.clear(frame)
                    counts["removed"] += 1
                continue
            had = bool(hand.present[frame])
            wrist_moved = not had or np.abs(wrist[frame] - hand.wrist[frame]).max() > MOVED_PX
            centre_given = np.isfinite(centre[frame]).all()
            centre_moved = centre_given and (not had or np.abs(centre[frame] - hand.centre[frame]).max() > MOVED_PX)
            if not (wrist_moved or centre_moved):
                continue
            if centre_moved:
                new_centre = centre[frame]
            elif had:
                new_centre = hand.centre[frame] + (wrist[frame] - hand.wrist[frame])
            else:
                new_centre = wrist[frame]
            hand.set(frame, wrist[frame], new_centre, 1.0, "user")
            counts["moved" if had else "added"] += 1
    return out, counts
