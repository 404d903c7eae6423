"""Keyframe choice by optical flow: map the frames where the view has changed, skip the rest.

A fixed stride wastes mapping time when the head is still and loses the map on a fast turn;
following corners with KLT costs a few milliseconds a frame and says directly how far the
image has moved and how much of it is still shared with the last keyframe.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..capture.video import iter_frames
from ..progress import Report

#: Corners followed between keyframes; enough for a robust median, cheap to track.
CORNERS = 300
#: Below this many corners a frame shows almost no texture.
MIN_CORNERS = 40
LK_PARAMS = {"winSize": (21, 21), "maxLevel": 3,
             "criteria": (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 20, 0.03)}


@dataclass(frozen=True)
class KeyframeOptions:
    """When a new keyframe is due, in fractions of the image width and in seconds (so a 60 fps
    video is mapped from as many keyframes as the same take at 30 fps, not twice as many)."""

    max_flow: float = 0.12  # median corner motion since the last keyframe
    min_shared: float = 0.6  # fraction of the keyframe's corners still tracked
    max_gap_s: float = 0.8  # whatever the motion (keeps KLT tracks short)
    min_gap_s: float = 1 / 15

    def gaps(self, fps: float) -> tuple[int, int]:
        """The fewest and the most frames between keyframes at ``fps``."""
        return max(1, int(round(self.min_gap_s * fps))), max(2, int(round(self.max_gap_s * fps)))


@dataclass(frozen=True)
class Keyframes:
    indices: np.ndarray  # video frame index of each keyframe, ascending
    names: list[str]  # image file of each keyframe in the image folder
    corners: np.ndarray  # corners found in each keyframe: the texture check
    frames: int  # frames in the video
    blank: np.ndarray  # frames passed over as keyframes for showing almost no texture


def detect_corners(gray: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """(N, 1, 2) float32 corners spread over the image (where ``mask`` is non-zero), for KLT."""
    found = cv2.goodFeaturesToTrack(gray, CORNERS, 0.01, corner_spacing(gray), mask=mask)
    return np.zeros((0, 1, 2), np.float32) if found is None else found


def corner_spacing(gray: np.ndarray) -> int:
    """Least distance between two corners in pixels: 1/64 of the width, so corners spread out."""
    return max(gray.shape[1] // 64, 4)


def track(prev: np.ndarray, cur: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """KLT from ``prev`` to ``cur``: new positions and which points were followed."""
    if len(points) == 0:
        return points, np.zeros(0, bool)
    moved, ok, _ = cv2.calcOpticalFlowPyrLK(prev, cur, points, None, **LK_PARAMS)
    h, w = cur.shape[:2]
    inside = (moved[:, 0, 0] >= 0) & (moved[:, 0, 0] < w) & (moved[:, 0, 1] >= 0) & (moved[:, 0, 1] < h)
    return moved, ok.ravel().astype(bool) & inside


def select_keyframes(video: str | os.PathLike, size: tuple[int, int], image_dir: Path, frames: int, fps: float,
                     options: KeyframeOptions = KeyframeOptions(), report: Report | None = None,
                     observe: Callable[[int, np.ndarray], None] | None = None) -> Keyframes:
    """Decode the video once, write each keyframe at ``size`` as a PNG into ``image_dir``.

    A frame due to be a keyframe that shows almost no corners (a hand over the lens, heavy
    blur) is passed over and the next frame is tried, so the keyframes on either side of the
    blank stretch become neighbours in the map and the trajectory continues across it.
    ``observe(index, frame)`` sees every frame at the video's own size first: the board scan
    rides on this pass instead of decoding the video once more.
    """
    min_gap, max_gap = options.gaps(fps)
    indices, names, counts, blank = [], [], [], []
    key_points = points = np.zeros((0, 1, 2), np.float32)
    prev = None
    since = 0
    for index, _, full in iter_frames(video):
        if observe is not None:
            observe(index, full)
        image = full if full.shape[1::-1] == tuple(size) else cv2.resize(full, size, interpolation=cv2.INTER_AREA)
        gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        due = prev is None or not indices or len(key_points) == 0
        if not due:
            points, ok = track(prev, gray, points)
            key_points, points = key_points[ok], points[ok]
            since += 1
            shared = len(points) / max(counts[-1], 1)
            flow = np.median(np.linalg.norm(points - key_points, axis=2)) / size[0] if len(points) else np.inf
            due = since >= max_gap or (since >= min_gap and (flow > options.max_flow or shared < options.min_shared))
        if due or index == frames - 1:
            corners = detect_corners(gray)
            if len(corners) < MIN_CORNERS:
                blank.append(index)
                key_points = points = corners[:0]
            else:
                name = f"{index:06d}.png"
                cv2.imwrite(str(image_dir / name), image, [cv2.IMWRITE_PNG_COMPRESSION, 1])
                key_points = points = corners
                indices.append(index)
                names.append(name)
                counts.append(len(corners))
                since = 0
        prev = gray
        if report is not None and index % 30 == 0:
            report(index / frames, f"choosing keyframes: frame {index} of {frames}")
    return Keyframes(np.array(indices, int), names, np.array(counts, int), frames, np.array(blank, int))
