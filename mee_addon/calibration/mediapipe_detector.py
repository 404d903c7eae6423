"""The hand detector for real footage: MediaPipe Hands (the detector the paper used).

MediaPipe finds a palm, then 21 landmarks on the hand; a hand's ``area`` is the share of the
frame its landmarks' bounding box covers, which grows as the hand nears the camera. Its
``score`` is 1: MediaPipe reports only hands it is at least ``min_detection_confidence`` sure
of and does not say how sure (the one score it gives, handedness, is how sure it is which
hand it saw, not that it saw one). Its palm detector sees the whole view at
192 x 192 pixels, where a hand in the corner of a wide or fisheye head camera is a few
pixels across, so besides the whole frame it looks at the lower half's left and right
halves at twice the zoom, where hands held towards a head camera appear; each view has its
own tracker (the video mode: landmarks carried from frame to frame, palms searched only
when a hand is lost). A hand seen in two views is counted once, by its most complete view.

``mediapipe==0.10.14`` is an optional package (installed without its declared dependencies,
see ``doctor.OPTIONAL``); this module imports it when a detector is made, and says how to
install it when it is missing.
"""

from __future__ import annotations

import weakref

import cv2
import numpy as np

from ..doctor import OPTIONAL
from ..errors import InputError
from ..keypoints.detections import Detection
from .hands import Hand

#: Each view is resized to this width (aspect kept) before MediaPipe sees it.
VIEW_WIDTH = 640
#: Views as (x0, y0, x1, y1) shares of the frame: the whole, then the lower half's two halves.
VIEWS = ((0.0, 0.0, 1.0, 1.0), (0.0, 0.5, 0.5, 1.0), (0.5, 0.5, 1.0, 1.0))
#: MediaPipe reports only hands it is sure of and says not how sure: the confidence given its keypoints.
MEDIAPIPE_SCORE = 0.9
#: Two boxes are one hand when their intersection covers this share of the smaller.
SAME_HAND_OVERLAP = 0.5


def _hands_module(where: str | None):
    try:
        import mediapipe as mp
    except ModuleNotFoundError as exc:
        raise InputError(where, "asks for the hand detector 'mediapipe' (real footage), but this Python lacks the "
                         f"package mediapipe ({exc.name})",
                         f"Install it with: {OPTIONAL['mediapipe'].install_line()}; or, for a synthetic take, set "
                         "\"hand_detector\": \"skin_colour\" in take.json") from exc
    return mp.solutions.hands


def _overlap(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection of boxes (x0, y0, x1, y1) over the smaller one's area."""
    w = min(a[2], b[2]) - max(a[0], b[0])
    h = min(a[3], b[3]) - max(a[1], b[1])
    smaller = min(_area(a), _area(b))
    return max(w, 0.0) * max(h, 0.0) / smaller if smaller > 0 else 0.0


class MediaPipeHandDetector:
    """Hands by MediaPipe's palm detector and landmark model, in three views of each frame."""

    name = "MediaPipe Hands"
    frame_size: tuple[int, int] | None = None  # views are cut from the full frame, then resized

    def __init__(self, where: str | None = None) -> None:
        """``where``: the file that asked for this detector, named when mediapipe is missing."""
        hands = _hands_module(where)
        self._trackers = [hands.Hands(static_image_mode=False, model_complexity=0, max_num_hands=2) for _ in VIEWS]
        for tracker in self._trackers:
            weakref.finalize(self, tracker.close)

    def _landmarks(self, frame_bgr: np.ndarray) -> list[tuple[np.ndarray, str | None]]:
        """Every view's hands as (21 landmark positions in pixels of the frame, MediaPipe's label)."""
        height, width = frame_bgr.shape[:2]
        found = []
        for (x0, y0, x1, y1), tracker in zip(VIEWS, self._trackers, strict=True):
            view = frame_bgr[int(y0 * height):int(y1 * height), int(x0 * width):int(x1 * width)]
            scale = VIEW_WIDTH / view.shape[1]
            view = cv2.resize(view, (VIEW_WIDTH, max(int(round(view.shape[0] * scale)), 1)),
                              interpolation=cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR)
            result = tracker.process(cv2.cvtColor(view, cv2.COLOR_BGR2RGB))
            labels = [h.classification[0].label for h in result.multi_handedness or []]
            for k, landmarks in enumerate(result.multi_hand_landmarks or []):
                points = np.clip([(p.x, p.y) for p in landmarks.landmark], 0.0, 1.0)
                pixels = np.stack([(x0 + points[:, 0] * (x1 - x0)) * width, (y0 + points[:, 1] * (y1 - y0)) * height], axis=1)
                found.append((pixels, labels[k] if k < len(labels) else None))
        return found

    def _hands(self, frame_bgr: np.ndarray) -> list[tuple[np.ndarray, str | None, np.ndarray]]:
        """One (landmark pixels, label, box in shares of the frame) per hand: of views that saw
        the same hand (boxes overlapping), the one with the largest box saw most of it."""
        height, width = frame_bgr.shape[:2]
        hands = [(pixels, label, np.r_[pixels.min(axis=0) / (width, height), pixels.max(axis=0) / (width, height)])
                 for pixels, label in self._landmarks(frame_bgr)]
        kept: list[tuple[np.ndarray, str | None, np.ndarray]] = []
        for hand in sorted(hands, key=lambda h: _area(h[2]), reverse=True):
            if all(_overlap(hand[2], other[2]) <= SAME_HAND_OVERLAP for other in kept):
                kept.append(hand)
        return kept

    def detect(self, frame_bgr: np.ndarray) -> list[Hand]:
        return [Hand(score=1.0, area=_area(box)) for _, _, box in self._hands(frame_bgr)]

    def keypoints(self, frame_bgr: np.ndarray) -> list[Detection]:
        """Each hand's wrist (landmark 0) and the middle of its landmarks, one per hand.

        MediaPipe labels handedness as if the picture were a mirrored selfie; a head camera's is
        not mirrored, so its "Left" is the wearer's right hand."""
        return [Detection(pixels[0], pixels.mean(axis=0), MEDIAPIPE_SCORE, {"Left": "right", "Right": "left"}.get(label or ""))
                for pixels, label, _ in self._hands(frame_bgr)]


def _area(box: np.ndarray) -> float:
    return float((box[2] - box[0]) * (box[3] - box[1]))
