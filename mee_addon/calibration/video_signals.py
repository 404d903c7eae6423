"""What the head camera's own pixels say about the protocol: when it lies still, when hands are near.

Read from the video rather than from the camera track so that the protocol can be found
before (and without) SLAM: a camera lying on the board sees an image that does not change
at all, while one on a head always sways a little; and the hands at the top of an arm swing
fill the lower middle of the image.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..capture.video import iter_frames
from ..synth.render import SKIN_BGR

#: Frames are analysed this small (width, height): both signals are coarse by nature.
ANALYSIS_SIZE = (160, 90)
#: Largest difference of each channel's share of the brightness from the skin colour's share.
SKIN_CHROMA_TOLERANCE = 0.035
#: Darker pixels carry too little colour to be classified (sum of B, G and R).
MIN_BRIGHTNESS = 60.0

HandSignal = Callable[[np.ndarray], float]


def skin_fraction(frame_bgr: np.ndarray) -> float:
    """Share of skin-coloured pixels in the lower middle of a BGR frame: how near the hands are.

    Shading scales all three channels alike, so skin keeps its chromaticity however it is lit;
    the synthetic renderer draws forearms and hands in ``SKIN_BGR`` under shading. This is a
    stand-in for a hand detector: for real footage pass another ``HandSignal`` (for example the
    area of MediaPipe's hand boxes) to ``measure_video``; the time sync only needs a signal
    that peaks when the hands are closest to the camera.
    """
    h, w = frame_bgr.shape[:2]
    region = frame_bgr[h // 2 :, w // 4 : 3 * w // 4].astype(np.float32)
    brightness = region.sum(axis=2)
    share = region / np.maximum(brightness, 1.0)[..., None]
    target = np.asarray(SKIN_BGR, dtype=np.float32) / sum(SKIN_BGR)
    skin = (np.abs(share - target).max(axis=2) < SKIN_CHROMA_TOLERANCE) & (brightness > MIN_BRIGHTNESS)
    return float(skin.mean())


@dataclass(frozen=True)
class VideoSignals:
    """Per-frame signals on the video clock."""

    time_s: np.ndarray
    change: np.ndarray  # mean absolute grey-level change from the previous frame (0..255)
    hands: np.ndarray  # the hand signal, larger when the hands are nearer

    @property
    def fps(self) -> float:
        return float(1.0 / np.median(np.diff(self.time_s)))


def measure_video(path: str | os.PathLike, hand_signal: HandSignal = skin_fraction,
                  until_s: float | None = None) -> VideoSignals:
    """Decode the video once (small frames) up to ``until_s`` and measure both signals."""
    times, change, hands = [], [], []
    previous = None
    for _, time_s, frame in iter_frames(path, size=ANALYSIS_SIZE):
        if until_s is not None and time_s > until_s:
            break
        grey = frame.astype(np.float32).mean(axis=2)
        change.append(np.nan if previous is None else float(np.abs(grey - previous).mean()))
        previous = grey
        hands.append(hand_signal(frame))
        times.append(time_s)
    change_arr = np.asarray(change)
    if len(change_arr) > 1:
        change_arr[0] = change_arr[1]
    return VideoSignals(np.asarray(times), change_arr, np.asarray(hands))
