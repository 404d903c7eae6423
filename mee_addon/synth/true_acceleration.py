"""The true acceleration of a body filmed at frames, at any time: what its accelerometer reads.

The body moves along the cubic spline through its positions at the frames, so that integrating
the readings twice lands on the positions the frames were made from, as a real sensor's do.
Both synthetic accelerometers read it: the head camera's ACCL and the watches'.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import make_interp_spline


def acceleration_at(positions: np.ndarray, fps: float, times: np.ndarray, averaged_over_s: float = 0.0) -> np.ndarray:
    """Acceleration (len(times), ...) of ``positions`` (T, ...) at frames 1/fps apart, at ``times``
    (seconds from the first frame, held within the frames).

    ``averaged_over_s``: the acceleration's mean over that long about each time, as a sensor that
    reports at a low rate filters what it samples inside. Read instantly at a watch's 30 Hz, a
    clip resampled to 60 fps, whose path bends at every one of its 30 fps frames, aliases those
    bends into a slow acceleration that is not there (a take's wrists read 10 m/s² rms against 6)."""
    p = np.asarray(positions, dtype=np.float64)
    path = make_interp_spline(np.arange(len(p)) / fps, p, k=3)
    end = (len(p) - 1) / fps
    instant = path(np.clip(times, 0.0, end), nu=2)
    if averaged_over_s <= 0.0:
        return instant
    before, after = np.clip(times - averaged_over_s / 2, 0.0, end), np.clip(times + averaged_over_s / 2, 0.0, end)
    span = (after - before).reshape((-1,) + (1,) * (p.ndim - 1))
    # Wholly past an end the span is empty: the end's value is held there, as without the average.
    return np.where(span > 1e-6, (path(after, nu=1) - path(before, nu=1)) / np.maximum(span, 1e-6), instant)
