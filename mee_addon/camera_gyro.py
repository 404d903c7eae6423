"""The head camera's gyro as rotations between two times, and its bias against a tracked stretch.

Both camera tracking (following frames past the map's end, ``tracking.extend``) and calibration
(joining models across a gap, carrying a lost end) turn a known orientation on by what the gyro
measured. Its bias is what limits that: a GoPro's is about 0.5°/s, so it is measured against
tracked rotations beside the stretch first, and what the two still disagree by after it says
whether the gyro turns with the picture at all (a picture stabilised in the camera does not).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from .capture.video import TelemetryStream

#: Seconds of tracked frames on each side of an anchor against which the bias is measured.
BIAS_WINDOW_S = 2.0
#: Tracked rotations are compared with the gyro's over stretches this long (seconds): per frame
#: pair the tracking's own noise (about 0.05° a frame) would swamp a bias of 0.5°/s.
AGREEMENT_STRETCH_S = 0.5
#: Every this many tracked frames a stretch starts (they overlap; all of them would cost more, not tell more).
STRETCH_STEP = 5
#: How far (seconds) the picture's poses may lag or lead the gyro's clock: a rolling shutter
#: reads the rows out over 10-30 ms, so the pose tracking finds is the mid-readout one; on a
#: synthetic street walk the disagreement fell from 0.43° to 0.29° with the best lag, 6 ms.
MAX_LAG_S = 0.04
#: Lags tried first (seconds apart), then every millisecond around the best.
COARSE_LAG_STEP_S = 0.005
#: A lag is taken only where it leaves less than this share of the disagreement at none: a head
#: turning steadily cannot tell lags apart (on a room take's still stretches the best lag
#: wandered from -25 to +14 ms against the true rotations), and there none is the better guess.
LAG_GAIN = 0.8


class GyroPath:
    """The camera's orientation over a stretch, integrated once from the gyro (rates less
    ``bias``), relative to the stretch's start: rotations between any two times inside cost a
    look-up, where integrating each pair afresh made fitting the lag take seconds."""

    def __init__(self, gyro: TelemetryStream, start_s: float, end_s: float, bias: np.ndarray | None = None) -> None:
        inside = (gyro.time_s > start_s) & (gyro.time_s < end_s)
        self.times = np.concatenate([[start_s], gyro.time_s[inside], [end_s]])
        self.rates = np.stack([np.interp(self.times, gyro.time_s, gyro.values[:, k]) for k in range(3)], axis=1)
        self.rates -= 0.0 if bias is None else bias
        steps = Rotation.from_rotvec(0.5 * (self.rates[1:] + self.rates[:-1]) * np.diff(self.times)[:, None]).as_matrix()
        self.turned = np.empty((len(self.times), 3, 3))
        self.turned[0] = np.eye(3)
        for k, step in enumerate(steps):
            self.turned[k + 1] = self.turned[k] @ step

    def at(self, time_s: float) -> np.ndarray:
        """The orientation at ``time_s`` relative to the start (the last sample's, turned on at its rate)."""
        k = int(np.clip(np.searchsorted(self.times, time_s, side="right") - 1, 0, len(self.times) - 1))
        if time_s == self.times[k]:
            return self.turned[k]
        return self.turned[k] @ Rotation.from_rotvec(self.rates[k] * (time_s - self.times[k])).as_matrix()

    def between(self, start_s: float, end_s: float) -> np.ndarray:
        """``R_wc(end) = R_wc(start) @ result``."""
        return self.at(start_s).T @ self.at(end_s)


def gyro_rotation(gyro: TelemetryStream, start_s: float, end_s: float, bias: np.ndarray | None = None) -> np.ndarray:
    """The camera's rotation from ``start_s`` to ``end_s`` (camera axes, either order of the
    times), the rates less ``bias``: ``R_wc(end) = R_wc(start) @ result``."""
    lo, hi = sorted((start_s, end_s))
    matrix = GyroPath(gyro, lo, hi, bias).turned[-1]
    return matrix if end_s >= start_s else matrix.T


def _pairs_near(times: np.ndarray, anchor_s: float) -> np.ndarray:
    """Consecutive tracked samples (index of the first) within BIAS_WINDOW_S of ``anchor_s``."""
    return np.flatnonzero((np.abs(times[:-1] - anchor_s) <= BIAS_WINDOW_S) & (np.abs(times[1:] - anchor_s) <= BIAS_WINDOW_S)
                          & (np.diff(times) < 0.1))


def _around(gyro: TelemetryStream, anchor_s: float, bias: np.ndarray | None = None) -> GyroPath:
    reach = BIAS_WINDOW_S + 2 * AGREEMENT_STRETCH_S
    return GyroPath(gyro, anchor_s - reach, anchor_s + reach, bias)


def gyro_bias(gyro: TelemetryStream, times: np.ndarray, R_wc: np.ndarray, anchor_s: float) -> np.ndarray:
    """The gyro's bias (rad/s, camera axes): its mean rate less the tracked rotations' rate
    between consecutive frames within BIAS_WINDOW_S of ``anchor_s``; zero with under 10 pairs."""
    pairs = _pairs_near(times, anchor_s)
    if len(pairs) < 10:
        return np.zeros(3)
    path = _around(gyro, anchor_s)
    tracked = Rotation.from_matrix(np.einsum("nji,njk->nik", R_wc[pairs], R_wc[pairs + 1])).as_rotvec()
    measured = Rotation.from_matrix(np.array([path.between(times[n], times[n + 1]) for n in pairs])).as_rotvec()
    return (measured - tracked).sum(axis=0) / (times[pairs + 1] - times[pairs]).sum()


def gyro_disagreement_deg(gyro: TelemetryStream, times: np.ndarray, R_wc: np.ndarray, anchor_s: float,
                          bias: np.ndarray) -> float | None:
    """Median angle (degrees) between the tracked rotation and the gyro's, ``bias`` removed, over
    AGREEMENT_STRETCH_S stretches of tracked frames within BIAS_WINDOW_S of ``anchor_s``; None
    where fewer than three stretches are tracked there."""
    near = np.flatnonzero(np.abs(times - anchor_s) <= BIAS_WINDOW_S)
    path = _around(gyro, anchor_s, bias)
    angles = []
    for a in near[::STRETCH_STEP]:
        b = near[(times[near] >= times[a] + AGREEMENT_STRETCH_S)]
        if not len(b) or times[b[0]] - times[a] > 1.5 * AGREEMENT_STRETCH_S:
            continue
        tracked = R_wc[a].T @ R_wc[b[0]]
        angles.append(np.degrees(Rotation.from_matrix(tracked.T @ path.between(times[a], times[b[0]])).magnitude()))
    if len(angles) < 3:
        return None
    return float(np.median(angles))


def gyro_covers(gyro: TelemetryStream, start_s: float, end_s: float) -> bool:
    """Whether the gyro has finite readings from ``start_s`` to ``end_s``, none missing for long."""
    inside = (gyro.time_s >= start_s) & (gyro.time_s <= end_s)
    times = np.concatenate([[start_s], gyro.time_s[inside], [end_s]])
    return bool(np.isfinite(gyro.values[inside]).all() and np.diff(times).max(initial=0.0) < 0.1
                and gyro.time_s[0] <= start_s + 0.05 and gyro.time_s[-1] >= end_s - 0.05)


@dataclass(frozen=True)
class GyroFit:
    """The gyro against tracked rotations beside an anchor: the lag that matches them best (the
    pose at frame time t is the gyro's at t + ``lag_s``), the bias at that lag, and the median
    disagreement left (degrees over AGREEMENT_STRETCH_S)."""

    lag_s: float
    bias: np.ndarray
    disagreement_deg: float

    def rotation(self, gyro: TelemetryStream, start_s: float, end_s: float) -> np.ndarray:
        """``gyro_rotation`` between two frame times, lag and bias removed."""
        return gyro_rotation(gyro, start_s + self.lag_s, end_s + self.lag_s, self.bias)


def fit_gyro(gyro: TelemetryStream, times: np.ndarray, R_wc: np.ndarray, anchor_s: float) -> GyroFit | None:
    """The lag within MAX_LAG_S, and its bias, at which the gyro best matches the tracked
    rotations ``R_wc`` at ``times`` within BIAS_WINDOW_S of ``anchor_s``; None where too few
    are tracked there to tell."""
    def at(lag: float) -> GyroFit | None:
        shifted = dataclasses.replace(gyro, time_s=gyro.time_s - lag)
        bias = gyro_bias(shifted, times, R_wc, anchor_s)
        off = gyro_disagreement_deg(shifted, times, R_wc, anchor_s, bias)
        return None if off is None else GyroFit(lag, bias, off)

    coarse = [f for lag in np.arange(-MAX_LAG_S, MAX_LAG_S + 1e-9, COARSE_LAG_STEP_S) if (f := at(round(lag, 4)))]
    if not coarse:
        return None
    best = min(coarse, key=lambda f: f.disagreement_deg)
    fine = [f for lag in np.arange(best.lag_s - COARSE_LAG_STEP_S, best.lag_s + COARSE_LAG_STEP_S + 1e-9, 0.001)
            if abs(lag) <= MAX_LAG_S + 1e-9 and (f := at(round(lag, 4)))]
    best = min(fine + [best], key=lambda f: f.disagreement_deg)
    none = next(f for f in coarse if f.lag_s == 0.0)
    return best if best.disagreement_deg < LAG_GAIN * none.disagreement_deg else none
