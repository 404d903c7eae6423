"""``keypoints.json``: each hand's wrist and centre in the head camera's picture, per frame.

Written by the ``keypoints`` stage, read by ``optimise`` and by Blender (which turns it into
Movie Clip tracks and writes the animator's corrections back as source ``user``). Layout::

    {"version": 1, "frames": N, "fps": 30.0, "image_size": [W, H], "detector": "...",
     "hands": {"left":  {"wrist": [[u, v] | null, ...N], "centre": [...], "confidence": [...],
                         "source": ["detected" | "tracked" | "user" | null, ...]},
               "right": {...}},
     "summary": {...}}

Pixels are in the video's own picture (distorted by its lens, as the animator sees it), origin
at the top-left pixel's corner, v downwards. A frame without a keypoint has null wrist, centre
and source and confidence 0. ``detected``: the detector saw the hand; ``tracked``: optical flow
carried it across a gap in the detections; ``user``: set by hand, trusted above both.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import atomic
from ..errors import InputError

VERSION = 1
SIDES = ("left", "right")
SOURCES = ("detected", "tracked", "user")
NONE = -1  # source code of a frame without a keypoint


@dataclass
class HandKeypoints:
    """One hand over the video: NaN pixels and source NONE where it has no keypoint."""

    wrist: np.ndarray  # (N, 2) pixels
    centre: np.ndarray  # (N, 2) pixels
    confidence: np.ndarray  # (N,) 0..1
    source: np.ndarray  # (N,) index into SOURCES, NONE where absent

    @classmethod
    def empty(cls, frames: int) -> HandKeypoints:
        return cls(np.full((frames, 2), np.nan), np.full((frames, 2), np.nan), np.zeros(frames), np.full(frames, NONE))

    @property
    def present(self) -> np.ndarray:
        return self.source != NONE

    def set(self, frame: int, wrist: np.ndarray, centre: np.ndarray, confidence: float, source: str) -> None:
        self.wrist[frame], self.centre[frame] = wrist, centre
        self.confidence[frame], self.source[frame] = confidence, SOURCES.index(source)

    def clear(self, frame: int) -> None:
        self.wrist[frame] = self.centre[frame] = np.nan
        self.confidence[frame], self.source[frame] = 0.0, NONE

    def to_json(self) -> dict:
        def points(values: np.ndarray) -> list:
            return [None if not ok else [round(float(u), 2), round(float(v), 2)] for (u, v), ok in zip(values, self.present, strict=True)]
        return {"wrist": points(self.wrist), "centre": points(self.centre),
                "confidence": [round(float(c), 3) if ok else 0.0 for c, ok in zip(self.confidence, self.present, strict=True)],
                "source": [SOURCES[s] if s != NONE else None for s in self.source]}


@dataclass
class Keypoints:
    frames: int
    fps: float
    image_size: tuple[int, int]
    detector: str
    hands: dict[str, HandKeypoints]
    summary: dict

    def to_json(self) -> dict:
        return {"version": VERSION, "frames": self.frames, "fps": self.fps, "image_size": list(self.image_size),
                "detector": self.detector, "hands": {side: self.hands[side].to_json() for side in SIDES},
                "summary": self.summary}

    def write(self, path: str | os.PathLike) -> None:
        atomic.write_json(path, self.to_json())


def _hand_from_json(path: Path, side: str, data: dict, frames: int, size: tuple[int, int]) -> HandKeypoints:
    hand = HandKeypoints.empty(frames)
    lists = {key: data.get(key) for key in ("wrist", "centre", "confidence", "source")}
    for key, values in lists.items():
        if not isinstance(values, list) or len(values) != frames:
            raise InputError(path, f"hands.{side}.{key} is not a list of {frames} entries, one a frame",
                             "Run the keypoints stage again, or fix the file")
    for frame, (wrist, centre, confidence, source) in enumerate(zip(*lists.values(), strict=True)):
        if source is None:
            continue
        where = f"hands.{side}, frame {frame}"
        if source not in SOURCES:
            raise InputError(path, f"{where}: source {source!r} is not one of {', '.join(SOURCES)}", "Fix that frame or run the keypoints stage again")
        try:
            w, c, conf = np.asarray(wrist, dtype=float), np.asarray(centre if centre is not None else wrist, dtype=float), float(confidence)
        except (TypeError, ValueError):
            raise InputError(path, f"{where}: wrist, centre and confidence must be numbers", "Fix that frame or run the keypoints stage again") from None
        if w.shape != (2,) or c.shape != (2,) or not np.isfinite([*w, *c, conf]).all() or not 0.0 <= conf <= 1.0:
            raise InputError(path, f"{where}: needs [u, v] pixels and a confidence between 0 and 1", "Fix that frame or run the keypoints stage again")
        if not (-size[0] <= w[0] <= 2 * size[0] and -size[1] <= w[1] <= 2 * size[1]):
            raise InputError(path, f"{where}: wrist {w.tolist()} lies far outside the {size[0]}x{size[1]} picture",
                             "Fix that frame or run the keypoints stage again")
        hand.set(frame, w, c, conf, source)
    return hand


def read_keypoints(path: str | os.PathLike) -> Keypoints:
    """``keypoints.json``, checked; an InputError names the file, the hand and the frame."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        frames, fps = int(data["frames"]), float(data["fps"])
        size = (int(data["image_size"][0]), int(data["image_size"][1]))
        hands = data["hands"]
        if int(data.get("version", 0)) != VERSION:
            raise ValueError(f"version {data.get('version')} (this version reads {VERSION})")
    except FileNotFoundError:
        raise InputError(path, "not found", "Run the keypoints stage first") from None
    except (OSError, ValueError, KeyError, TypeError, IndexError) as exc:
        raise InputError(path, f"is not a keypoints file this version can read ({exc})", "Run the keypoints stage again") from exc
    if not isinstance(hands, dict) or set(hands) != set(SIDES):
        raise InputError(path, "needs hands.left and hands.right", "Run the keypoints stage again")
    return Keypoints(frames, fps, size, str(data.get("detector", "")),
                     {side: _hand_from_json(path, side, hands[side], frames, size) for side in SIDES}, dict(data.get("summary", {})))
