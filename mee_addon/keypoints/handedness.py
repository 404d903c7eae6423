"""Which hand a detection is: the detector's label, corrected by where the watches put the wrists.

A detector's left/right label comes from the hand's shape and is wrong now and then (and for
a hand seen from behind, as a head camera sees it, more often than on selfies). The estimate
F_est made from the watches puts each wrist somewhere in front of the camera, so a detection
costs its distance in the picture from each hand's estimated wrist, capped at ``REACH`` of the
picture's width, plus ``LABEL`` of the width when the label names the other hand; a frame's
detections go to the hands by the cheapest assignment. Where F_est is near (a few tens of
pixels, its usual error at arm's length), position overrides a wrong label; where it is far
(tens of centimetres on a style it never saw, which is where keypoints matter most) or puts the
wrist behind the camera, the label decides. No detection is thrown away here: false ones
flicker, which ``consistency`` catches, and F_opt's robust loss bounds what any one can pull.
"""

from __future__ import annotations

from itertools import product

import numpy as np

from .detections import Detection

REACH = 0.25  # share of the picture's width
LABEL = 0.1  # share of the width a disagreeing label costs
SIDES = ("left", "right")


def _cost(detection: Detection, side: str, predicted: np.ndarray, width: int) -> float:
    distance = float(np.linalg.norm(detection.wrist - predicted)) if np.isfinite(predicted).all() else np.inf
    wrong_label = LABEL * width if detection.handedness not in (None, side) else 0.0
    return min(distance, REACH * width) + wrong_label


def assign(detections: list[Detection], predicted: dict[str, np.ndarray], width: int) -> dict[str, Detection]:
    """The detections of one frame by hand, at most one each, by the cheapest assignment that
    uses as many as it can. ``predicted``: each side's estimated wrist pixel; NaN or infinite
    where there is none (no solved camera, or the wrist behind it)."""
    unused = (REACH + 2 * LABEL) * width  # more than any detection costs: every one finds a hand
    best: dict[str, Detection] = {}
    best_cost = np.inf
    choices = [None, *range(len(detections))]
    for pair in product(choices, choices):
        if pair[0] is not None and pair[0] == pair[1]:
            continue
        cost = sum(unused if index is None else _cost(detections[index], side, predicted[side], width)
                   for side, index in zip(SIDES, pair, strict=True))
        if cost < best_cost:
            best, best_cost = {side: detections[i] for side, i in zip(SIDES, pair, strict=True) if i is not None}, cost
    return best
