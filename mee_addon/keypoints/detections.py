"""What a keypoint detector reports in one frame of the head camera's video."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Detection:
    """One hand seen in one frame, in the picture's pixels."""

    wrist: np.ndarray  # (2,)
    centre: np.ndarray  # (2,) the middle of the hand's landmarks
    score: float  # 0..1
    #: "left" or "right" as the detector judged from the hand's shape, None when it cannot tell.
    handedness: str | None
