"""The whole pass: detections in every frame, each given to its hand, flickers dropped, then
gaps bridged by flow."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..capture.video import iter_frames
from .consistency import drop_flickers
from .detections import Detection
from .flow import bridge_gaps
from .handedness import SIDES, assign
from .schema import HandKeypoints

Detect = Callable[[int, np.ndarray], list[Detection]]


def track_hands(video: Path, frames: int, size: tuple[int, int], detect: Detect, predicted: dict[str, np.ndarray],
                report: Callable[[float, str], None]) -> tuple[dict[str, HandKeypoints], dict]:
    """Each hand's keypoints over ``frames`` of ``video``; ``detect(frame, bgr)`` gives a frame's
    detections, ``predicted`` each side's estimated wrist pixels (N, 2) as ``handedness.assign``
    reads them."""
    hands = {side: HandKeypoints.empty(frames) for side in SIDES}
    found_count = 0
    for index, _, bgr in iter_frames(video):
        if index >= frames:
            break
        found = detect(index, bgr)
        found_count += len(found)
        for side, detection in assign(found, {side: predicted[side][index] for side in SIDES}, size[0]).items():
            hands[side].set(index, detection.wrist, detection.centre, detection.score, "detected")
        if index % 100 == 0:
            report(0.9 * index / frames, f"hand keypoints: frame {index} of {frames}")
    flickers = {side: drop_flickers(hands[side], size[0]) for side in SIDES}
    detected = {side: int(hands[side].present.sum()) for side in SIDES}
    report(0.9, "bridging the gaps by optical flow")
    bridged = bridge_gaps(video, hands, size[0])
    per_hand = {side: {"detected": detected[side], "tracked": bridged[side], "flickers_dropped": flickers[side],
                       "frames_with_keypoint": int(hands[side].present.sum())} for side in SIDES}
    return hands, {"hands": per_hand, "detections_not_used": found_count - sum(detected.values())}
