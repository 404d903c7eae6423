"""Detections that cannot be a hand: a real hand in view stays there for several frames and
moves a little between them; a false detection (a face, a doorknob, a sleeve) flickers.

A detection is dropped when no other detection of the same hand lies within ``NEIGHBOUR``
frames of it (it is alone), or when the detections nearest before and after it, each within
``NEIGHBOUR`` frames, both lie more than ``JUMP`` of the picture's width per frame away (it
jumped out of a track and back).
"""

from __future__ import annotations

import numpy as np

from .schema import HandKeypoints

NEIGHBOUR = 3
JUMP = 0.05  # share of the width, per frame between the two


def drop_flickers(hand: HandKeypoints, width: int) -> int:
    """Remove the flickering detections of one hand in place; returns how many."""
    frames = np.flatnonzero(hand.present)
    doomed = []
    for k, frame in enumerate(frames):
        before = frames[k - 1] if k > 0 and frame - frames[k - 1] <= NEIGHBOUR else None
        after = frames[k + 1] if k + 1 < len(frames) and frames[k + 1] - frame <= NEIGHBOUR else None
        if before is None and after is None:
            doomed.append(frame)
            continue
        jumps = [np.linalg.norm(hand.wrist[frame] - hand.wrist[other]) / abs(frame - other) > JUMP * width
                 for other in (before, after) if other is not None]
        if len(jumps) == 2 and all(jumps):
            doomed.append(frame)
    for frame in doomed:
        hand.clear(frame)
    return len(doomed)
