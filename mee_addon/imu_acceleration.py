"""Acceleration from positions, as the paper synthesises IMU training inputs (supplement eq. 3).

F_est learns from accelerations derived from positions by equation 3 (``estimation.dataset``),
a central difference over 4 frames either side, which keeps only 0.79 of a 2 Hz motion's
acceleration and 0.57 of a 3 Hz one. A real watch reports its true acceleration, so the
calibration stage passes it through the same difference (``as_equation_3``) before F_est reads
it. Training, calibration and the wrists' fit all need these, so they live apart from each.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import convolve1d

#: Frames either side of the centre in eq. 3 (n = 4, as the paper uses).
ACCEL_STEP = 4


def finite_difference_acceleration(pos: np.ndarray, fps: float, n: int = ACCEL_STEP) -> np.ndarray:
    """Supplement equation 3, (p[t-n] + p[t+n] - 2 p[t]) / (n dt)^2, edges held."""
    acc = np.zeros_like(pos)
    acc[n:-n] = (pos[: -2 * n] + pos[2 * n :] - 2 * pos[n:-n]) * (fps / n) ** 2
    acc[:n], acc[-n:] = acc[n], acc[-n - 1]
    return acc


def equation_3_weights(step: float = ACCEL_STEP) -> np.ndarray:
    """The triangle, over frames -reach..reach, that turns one-frame second differences into
    equation 3's over ``step`` frames (``as_equation_3``); summing to 1."""
    reach = max(int(np.ceil(step)) - 1, 0)
    weights = np.maximum(step - np.abs(np.arange(-reach, reach + 1)), 0.0)
    return weights / weights.sum()


def box_weights(frames: float) -> np.ndarray:
    """A centred box ``frames`` long, any length: the frames at either end weighted by the part of
    them it covers (at 24 fps training's 7 frames at 30 are 5.6: 0.3, 1, 1, 1, 1, 1, 0.3); summing to 1."""
    half = max((frames - 1) / 2, 0.0)
    whole = int(np.floor(half))
    weights = np.ones(2 * whole + 3)
    weights[[0, -1]] = half - whole
    return weights / weights.sum()


def as_equation_3(acc: np.ndarray, step: float = ACCEL_STEP) -> np.ndarray:
    """What equation 3 at ``step`` frames reads of a motion whose true acceleration (T, ...) is
    ``acc``, on the same frames: its average over the step either side, weighted by a triangle.

    The second difference over ``step`` frames is exactly the sum of the one-frame second
    differences within it, weighted ``step - |k|``: in continuous time, the true acceleration
    under a triangle of half-width ``step`` frames, which may be any length (training's step at
    another frame rate). Beyond the ends the acceleration is taken as held (equation 3 instead
    holds its first and last full difference): callers give it frames past the ones they keep."""
    return convolve1d(np.asarray(acc, dtype=np.float64), equation_3_weights(step), axis=0, mode="nearest")


def box_average(acc: np.ndarray, frames: float) -> np.ndarray:
    """The centred moving average (T, ...) over ``frames`` frames (``box_weights``), the values
    beyond the ends taken as held."""
    return convolve1d(np.asarray(acc, dtype=np.float64), box_weights(frames), axis=0, mode="nearest")
