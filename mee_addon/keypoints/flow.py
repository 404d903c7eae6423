"""Bridging a detector's gaps by optical flow, as the paper fills MediaPipe's.

A detector misses a hand for a few frames at a time (blur, the picture's edge). Only gaps of
at most ``MAX_GAP`` frames with a detection at both ends are bridged: past the last
detection the hand has usually left the picture, and flow would follow the background.
Pyramidal Lucas-Kanade carries the wrist and the hand's centre from the detection before the
gap frame by frame; each step lowers the confidence by ``DECAY``. A bridge is kept only if it
arrives within ``MAX_ARRIVAL_PX`` of the detection after the gap (scaled with the picture's
width from 640 pixels), and a step whose forward-backward flow disagrees by more than
``MAX_ROUND_TRIP_PX`` ends it.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from ..capture.video import iter_frames
from .schema import SOURCES, HandKeypoints

MAX_GAP = 10
DECAY = 0.85
MAX_ROUND_TRIP_PX = 2.0
MAX_ARRIVAL_PX = 15.0
_LK = {"winSize": (21, 21), "maxLevel": 3, "criteria": (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01)}


def bridgeable_gaps(present: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) frames of each run of missing keypoints between two present ones, at most MAX_GAP long."""
    frames = np.flatnonzero(present)
    return [(int(a) + 1, int(b) - 1) for a, b in zip(frames[:-1], frames[1:], strict=True) if 1 < b - a <= MAX_GAP + 1]


def _step(previous: np.ndarray, current: np.ndarray, points: np.ndarray) -> np.ndarray | None:
    """``points`` (2, 2) carried from ``previous`` to ``current`` grey frames, None when lost."""
    start = points.astype(np.float32).reshape(-1, 1, 2)
    moved, ok, _ = cv2.calcOpticalFlowPyrLK(previous, current, start, None, **_LK)
    if moved is None or not ok.all():
        return None
    back, ok_back, _ = cv2.calcOpticalFlowPyrLK(current, previous, moved, None, **_LK)
    if back is None or not ok_back.all() or np.abs(back - start).max() > MAX_ROUND_TRIP_PX:
        return None
    return moved.reshape(-1, 2).astype(np.float64)


def bridge_gaps(video: Path, hands: dict[str, HandKeypoints], width: int) -> dict[str, int]:
    """Fill each hand's bridgeable gaps in place; returns the frames filled per hand."""
    gaps = {side: bridgeable_gaps(hand.present) for side, hand in hands.items()}
    wanted = np.zeros(len(next(iter(hands.values())).source), dtype=bool)
    for spans in gaps.values():
        for first, last in spans:
            wanted[first:last + 1] = True
    filled = {side: 0 for side in hands}
    if not wanted.any():
        return filled
    carried: dict[str, dict[int, np.ndarray]] = {side: {} for side in hands}
    previous = None
    for index, _, bgr in iter_frames(video):
        if index >= len(wanted):
            break
        grey = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY) if wanted[index] or (index + 1 < len(wanted) and wanted[index + 1]) else None
        if wanted[index] and previous is not None:
            for side, hand in hands.items():
                if not any(first <= index <= last for first, last in gaps[side]):
                    continue
                before = carried[side].get(index - 1)
                if before is None and hand.present[index - 1]:
                    before = np.stack([hand.wrist[index - 1], hand.centre[index - 1]])
                if before is not None and (moved := _step(previous, grey, before)) is not None:
                    carried[side][index] = moved
        previous = grey
    limit = MAX_ARRIVAL_PX * width / 640.0
    detected = SOURCES.index("detected")
    for side, hand in hands.items():
        for first, last in gaps[side]:
            path = [carried[side].get(k) for k in range(first, last + 1)]
            if any(p is None for p in path) or np.linalg.norm(path[-1][0] - hand.wrist[last + 1]) > limit:
                continue
            confidence = hand.confidence[first - 1] if hand.source[first - 1] == detected else 0.5
            for step, (k, points) in enumerate(zip(range(first, last + 1), path, strict=True), start=1):
                hand.set(k, points[0], points[1], confidence * DECAY**step, "tracked")
            filled[side] += last - first + 1
    return filled
