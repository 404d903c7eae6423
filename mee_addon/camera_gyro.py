"""The head camera's gyro as rotations between two times, and its bias against a tracked stretch.

Both camera tracking (following frames past the map's end, ``tracking.extend``) and calibration
(joining models across a gap, carrying a lost end) turn a known orientation on by what the gyro
measured. Its bias is what limits that: a GoPro's is about 0.5°/s, so it is measured against
tracked rotations beside the stretch first, and what the two still disagree by after it says
whether the gyro turns with the picture at all (a picture stabilised in the camera does not).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

import numpy as np
from scipy.spatial.transform import Rotation

from .capture.video import TelemetryStream

#: Seconds of tracked frames on each side of an anchor against which the bias is measured.
BIAS_WINDOW_S = 2.0
#: A gyro that misses the tracked turns by more than this at the median pair (keyframes, or a
#: second of frames), its bias taken out, does not turn with the picture (``gyro_check``,
#: ``calibration.camera_turns``).
MAX_MEDIAN_MISFIT_DEG = 0.5
#: A bias past this (degrees a second, on any axis) is the picture turning steadily past a gyro
#: that does not see it (a drone yawing under a gimbal), not a GoPro's bias (about 0.5°/s).
MAX_BIAS_DEG_S = 2.0
#: Tracked rotations are compared with the gyro's over stretches this long (seconds): per frame
#: pair the tracking's own noise (about 0.05° a frame) would swamp a bias of 0.5°/s.
AGREEMENT_STRETCH_S = 0.5
#: Every this many tracked frames a stretch starts (they overlap; all of them would cost more, not tell more).
STRETCH_STEP = 5
#: How far (seconds) the picture's poses may lag or lead the gyro's clock: a rolling shutter
#: reads the rows out over 10-30 ms, so the pose tracking finds is the mid-readout one; on a
#: synthetic street walk the disagreement fell from 0.43° with none to 0.27° at the best, -6 ms.
MAX_LAG_S = 0.04
#: Lags tried first (seconds apart), then every millisecond around the best.
COARSE_LAG_STEP_S = 0.005
#: A lag is taken only where it leaves less than this share of the disagreement at none: a head
#: turning steadily cannot tell lags apart (on a room take's still stretches the best lag
#: wandered from -25 to +14 ms against the true rotations), and there none is the better guess.
LAG_GAIN = 0.8


def rates_at(gyro: TelemetryStream, times_s: np.ndarray, bias: np.ndarray | None = None) -> np.ndarray:
    """The gyro's rates (N, 3: rad/s, its axes) at ``times_s``, linear between its samples, less ``bias``."""
    times_s = np.asarray(times_s, dtype=np.float64)
    rates = np.stack([np.interp(times_s, gyro.time_s, gyro.values[:, k]) for k in range(3)], axis=-1)
    return rates - (0.0 if bias is None else bias)


class GyroPath:
    """The camera's orientation over a stretch, integrated once from the gyro (rates less
    ``bias``), relative to the stretch's start: rotations between any two times inside cost a
    look-up, where integrating each pair afresh made fitting the lag take seconds."""

    def __init__(self, gyro: TelemetryStream, start_s: float, end_s: float, bias: np.ndarray | None = None) -> None:
        inside = (gyro.time_s > start_s) & (gyro.time_s < end_s)
        self.times = np.concatenate([[start_s], gyro.time_s[inside], [end_s]])
        self.rates = rates_at(gyro, self.times, bias)
        self._gyro, self._bias = gyro, bias
        steps = Rotation.from_rotvec(0.5 * (self.rates[1:] + self.rates[:-1]) * np.diff(self.times)[:, None]).as_matrix()
        self.turned = np.empty((len(self.times), 3, 3))
        self.turned[0] = np.eye(3)
        for k, step in enumerate(steps):
            self.turned[k + 1] = self.turned[k] @ step

    def at(self, times_s: np.ndarray) -> np.ndarray:
        """Orientations (N, 3, 3) at ``times_s`` (within the stretch) relative to its start: the
        sample before each turned on by the trapezoid to it, as between samples."""
        times_s = np.asarray(times_s, dtype=np.float64)
        if times_s.size and (times_s.min() < self.times[0] - 1e-9 or times_s.max() > self.times[-1] + 1e-9):
            raise ValueError(f"times {times_s.min():.3f}-{times_s.max():.3f} s outside the integrated "
                             f"{self.times[0]:.3f}-{self.times[-1]:.3f} s")
        k = np.clip(np.searchsorted(self.times, times_s, side="right") - 1, 0, len(self.times) - 1)
        partial = 0.5 * (self.rates[k] + rates_at(self._gyro, times_s, self._bias)) * (times_s - self.times[k])[:, None]
        return self.turned[k] @ Rotation.from_rotvec(partial).as_matrix()

    def between(self, start_s: np.ndarray, end_s: np.ndarray) -> np.ndarray:
        """Per pair (N, 3, 3): ``R_wc(end) = R_wc(start) @ result``."""
        return np.swapaxes(self.at(start_s), -1, -2) @ self.at(end_s)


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


def gyro_bias(gyro: TelemetryStream, times: np.ndarray, R_wc: np.ndarray, anchor_s: float) -> np.ndarray:
    """The gyro's bias (rad/s, camera axes): its mean rate less the tracked rotations' rate
    between consecutive frames within BIAS_WINDOW_S of ``anchor_s``; zero with under 10 pairs."""
    pairs = _pairs_near(times, anchor_s)
    if len(pairs) < 10:
        return np.zeros(3)
    path = GyroPath(gyro, times[pairs[0]], times[pairs[-1] + 1])
    tracked = Rotation.from_matrix(np.einsum("nji,njk->nik", R_wc[pairs], R_wc[pairs + 1])).as_rotvec()
    measured = Rotation.from_matrix(path.between(times[pairs], times[pairs + 1])).as_rotvec()
    return (measured - tracked).sum(axis=0) / (times[pairs + 1] - times[pairs]).sum()


def _stretches(times: np.ndarray, anchor_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Starts and ends (indices) of the AGREEMENT_STRETCH_S stretches of tracked frames within
    BIAS_WINDOW_S of ``anchor_s``, a start every STRETCH_STEP frames."""
    near = np.flatnonzero(np.abs(times - anchor_s) <= BIAS_WINDOW_S)[::STRETCH_STEP]
    ends = np.searchsorted(times, times[near] + AGREEMENT_STRETCH_S - 1e-9)
    ok = (ends < len(times)) & (np.abs(times[np.minimum(ends, len(times) - 1)] - anchor_s) <= BIAS_WINDOW_S)
    ok[ok] &= times[ends[ok]] - times[near[ok]] <= 1.5 * AGREEMENT_STRETCH_S
    return near[ok], ends[ok]


def gyro_disagreement_deg(gyro: TelemetryStream, times: np.ndarray, R_wc: np.ndarray, anchor_s: float,
                          bias: np.ndarray) -> float | None:
    """Median angle (degrees) between the tracked rotation and the gyro's, ``bias`` removed, over
    AGREEMENT_STRETCH_S stretches of tracked frames within BIAS_WINDOW_S of ``anchor_s``; None
    where fewer than three stretches are tracked there, or the gyro reads nothing finite."""
    starts, ends = _stretches(times, anchor_s)
    if len(starts) < 3:
        return None
    path = GyroPath(gyro, times[starts[0]], times[ends].max(), bias)
    tracked = np.einsum("nji,njk->nik", R_wc[starts], R_wc[ends])
    measured = path.between(times[starts], times[ends])
    if not np.isfinite(measured).all():
        return None
    return float(np.degrees(np.median(Rotation.from_matrix(np.swapaxes(tracked, -1, -2) @ measured).magnitude())))


def median_bias(gyro_turns: np.ndarray, tracked_turns: np.ndarray, seconds: np.ndarray) -> np.ndarray:
    """The gyro's bias (rad/s, camera axes) from pairs of tracked orientations ``seconds`` apart:
    per pair the gyro's turn is about tracking's turned on by bias x time, and the median of that
    over the pairs does not move for the few where the track is bent or drifts."""
    beyond = np.swapaxes(tracked_turns, -1, -2) @ gyro_turns
    return np.median(Rotation.from_matrix(beyond).as_rotvec() / seconds[:, None], axis=0)


def turns_with_picture(median_misfit_deg: float, bias: np.ndarray) -> bool:
    """Whether a gyro whose turns miss tracking's by ``median_misfit_deg`` at the median pair, its
    ``bias`` (rad/s) taken out, turns with the picture (``MAX_MEDIAN_MISFIT_DEG``, ``MAX_BIAS_DEG_S``)."""
    return median_misfit_deg <= MAX_MEDIAN_MISFIT_DEG and float(np.degrees(np.abs(bias)).max()) <= MAX_BIAS_DEG_S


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

    def path(self, gyro: TelemetryStream, start_s: float, end_s: float) -> GyroPath:
        """The orientation between two frame times, integrated once, lag and bias removed."""
        return GyroPath(lagged(gyro, self.lag_s), start_s, end_s, self.bias)


def lagged(gyro: TelemetryStream, lag_s: float) -> TelemetryStream:
    """The gyro on the picture's clock: its reading at frame time t is the one at t + ``lag_s``."""
    return dataclasses.replace(gyro, time_s=gyro.time_s - lag_s)


Fit = TypeVar("Fit")


def best_lag(fit_at_lag: Callable[[float], Fit | None], misfit: Callable[[Fit], float]) -> Fit | None:
    """The fit at the gyro's lag within MAX_LAG_S whose ``misfit`` is least: COARSE_LAG_STEP_S
    steps, then 1 ms about the best; the fit at no lag unless the best is clearly better
    (LAG_GAIN); None where there is none at no lag."""
    fits = {float(lag): fit_at_lag(float(lag)) for lag in np.round(np.arange(-MAX_LAG_S, MAX_LAG_S + 1e-9, COARSE_LAG_STEP_S), 4)}
    none = fits[0.0]
    if none is None:
        return None
    coarse = min((lag for lag, fit in fits.items() if fit is not None), key=lambda lag: misfit(fits[lag]))
    for lag in np.round(np.arange(coarse - COARSE_LAG_STEP_S, coarse + COARSE_LAG_STEP_S + 1e-9, 0.001), 4):
        if abs(lag) <= MAX_LAG_S + 1e-9 and float(lag) not in fits:
            fits[float(lag)] = fit_at_lag(float(lag))
    best = min((fit for fit in fits.values() if fit is not None), key=misfit)
    return best if misfit(best) < LAG_GAIN * misfit(none) else none


def fit_gyro(gyro: TelemetryStream, times: np.ndarray, R_wc: np.ndarray, anchor_s: float) -> GyroFit | None:
    """The lag within MAX_LAG_S, and its bias, at which the gyro best matches the tracked
    rotations ``R_wc`` at ``times`` within BIAS_WINDOW_S of ``anchor_s``; None where too few
    are tracked there to tell, or the gyro has no finite readings across them."""
    near = times[np.abs(times - anchor_s) <= BIAS_WINDOW_S]
    if not len(near) or not gyro_covers(gyro, near[0] - MAX_LAG_S, near[-1] + MAX_LAG_S):
        return None

    def fit_at_lag(lag: float) -> GyroFit | None:
        shifted = lagged(gyro, lag)
        bias = gyro_bias(shifted, times, R_wc, anchor_s)
        off = gyro_disagreement_deg(shifted, times, R_wc, anchor_s, bias)
        return None if off is None else GyroFit(lag, bias, off)

    return best_lag(fit_at_lag, lambda fit: fit.disagreement_deg)
