"""The head camera's orientation turned by its own gyro, held to camera tracking's only over a minute.

Camera tracking's rotations drift where the map is weakest, in a fast turn: on the four
synthetic street walks turning left, the camera's rotation from the end of the protocol's
standing still to each frame of the performance was 1.09-1.90° off the truth's (median over the
performance, up to 3.1°), and the head 1.1-2.0° off on three of them, over issue 13's 1°. The
camera's gyro measures the same turns to a few hundredths of a degree a second once its bias is
known, and tracking gives the bias: the median over one-second stretches of tracked frames of
what the gyro turned more than the map (a median, so the stretch where the map drifts does not
move it; one second, so tracking's frame-to-frame noise does not either). Integrated with it
from the protocol, the gyro put the same frames 0.16-0.33° off.

A gyro integrated over minutes drifts too (what is left of its bias, its scale), so the offset
between the tracked orientation and the gyro's integral, which would be constant if both were
exact, is held to its running median over ``2 * CROSSOVER_S``: the gyro carries every turn
quicker than that, tracking the slow rest. Through calibration on the eight street takes the
head's rotation error (median over the performance) went from 0.11-1.96° (mean 0.74°) to
0.17-0.49° (mean 0.31°); a Gaussian mean over the same span instead of the median, pulled at the
take's end by the frames the map had drifted in, left 0.15-0.75°.

The gyro's lag behind the picture (a few milliseconds on a GoPro; 10 ms at 45°/s is 0.45°) is
found as ``camera_gyro.fit_gyro`` finds it beside a span, over the whole take. Only where the
gyro turns with the picture: a gimbal's or a stabilised picture's does not, and then its turns
miss the map's by more than ``MAX_MEDIAN_MISFIT_DEG`` (or need a "bias" no gyro has; the Karma
clip: 1.8° and 4.8°/s); the tracked orientations are kept there.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import median_filter
from scipy.spatial.transform import Rotation

from ..camera_gyro import (
    COARSE_LAG_STEP_S,
    LAG_GAIN,
    MAX_BIAS_DEG_S,
    MAX_LAG_S,
    MAX_MEDIAN_MISFIT_DEG,
    GyroPath,
    gyro_covers,
    lagged,
)
from ..capture.video import TelemetryStream
from ..rotations import matrix_angle

#: Half the window (seconds) of the running median by which tracking holds the gyro's integral.
CROSSOVER_S = 30.0
#: The stretch (seconds) over which the gyro's turns are checked against tracking's.
CHECK_STRETCH_S = 1.0
#: Stretches of tracked frames needed to read the bias from (about three seconds' worth at 30 fps).
MIN_STRETCHES = 90


def _stretches(times: np.ndarray, tracked: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(first, last) frames of the stretches of CHECK_STRETCH_S between tracked frames, one from
    each tracked frame: long enough that tracking's frame-to-frame noise (a tenth of a degree is
    4°/s between neighbouring frames) does not swamp a bias of a few tenths of a degree a second."""
    frames = np.flatnonzero(tracked)
    ends = np.searchsorted(times[frames], times[frames] + CHECK_STRETCH_S)
    ok = ends < len(frames)
    first, last = frames[ok], frames[ends[ok]]
    near = times[last] - times[first] <= 1.5 * CHECK_STRETCH_S
    return first[near], last[near]


def _bias(path: GyroPath, times: np.ndarray, R_wc: np.ndarray, first: np.ndarray, last: np.ndarray) -> np.ndarray:
    """The gyro's bias (rad/s, camera axes): the median over the stretches of the gyro's turn
    beyond tracking's, per second (a stretch where the map drifts does not move it)."""
    tracked = np.swapaxes(R_wc[first], 1, 2) @ R_wc[last]
    beyond = np.swapaxes(tracked, 1, 2) @ path.between(times[first], times[last])
    return np.median(Rotation.from_matrix(beyond).as_rotvec() / (times[last] - times[first])[:, None], axis=0)


def _median_misfit_deg(path: GyroPath, times: np.ndarray, R_wc: np.ndarray, first: np.ndarray, last: np.ndarray) -> float:
    """The median angle between the gyro's turn and tracking's over the stretches."""
    turns = np.swapaxes(R_wc[first], 1, 2) @ R_wc[last]
    return float(np.degrees(np.median(matrix_angle(turns, path.between(times[first], times[last])))))


def _fitted(gyro: TelemetryStream, times: np.ndarray, R_wc: np.ndarray, first: np.ndarray,
            last: np.ndarray) -> tuple[float, np.ndarray, float, GyroPath]:
    """(lag, bias, median misfit, the integral less the bias) at the gyro's lag behind the picture
    (within MAX_LAG_S) that matches tracking's one-second turns best, as ``camera_gyro.fit_gyro``
    finds it beside a span: 5 ms steps, then 1 ms about the best, zero unless clearly worse."""
    start, end = float(times[0]), float(times[-1])

    def at(lag: float) -> tuple[float, np.ndarray, float, GyroPath]:
        shifted = lagged(gyro, lag)
        bias = _bias(GyroPath(shifted, start, end), times, R_wc, first, last)
        path = GyroPath(shifted, start, end, bias)
        return lag, bias, _median_misfit_deg(path, times, R_wc, first, last), path

    fits = {float(lag): at(float(lag)) for lag in np.round(np.arange(-MAX_LAG_S, MAX_LAG_S + 1e-9, COARSE_LAG_STEP_S), 4)}
    coarse = min(fits.values(), key=lambda fit: fit[2])[0]
    for lag in np.round(np.arange(coarse - COARSE_LAG_STEP_S, coarse + COARSE_LAG_STEP_S + 1e-9, 0.001), 4):
        if abs(lag) <= MAX_LAG_S + 1e-9 and float(lag) not in fits:
            fits[float(lag)] = at(float(lag))
    best = min(fits.values(), key=lambda fit: fit[2])
    return best if best[2] < LAG_GAIN * fits[0.0][2] else fits[0.0]


def _held(offsets: np.ndarray, tracked: np.ndarray, window_frames: int) -> np.ndarray:
    """Rotations (T, 3, 3): the running median over ``window_frames`` tracked frames of ``offsets``
    (per quaternion component, close rotations in one hemisphere), linear between tracked frames.
    A median, so the few seconds where the map drifted in a turn do not pull the frames around
    them; reflected at the ends, so the performance that ends a take is held to the seconds
    before it rather than to its own last frame."""
    q = Rotation.from_matrix(offsets).as_quat()
    frames = np.flatnonzero(tracked)
    q[q @ q[frames[0]] < 0] *= -1
    median = median_filter(q[frames], size=(min(window_frames, 2 * len(frames) - 1) | 1, 1), mode="reflect")
    every = np.stack([np.interp(np.arange(len(q)), frames, median[:, k]) for k in range(4)], axis=-1)
    return Rotation.from_quat(every / np.linalg.norm(every, axis=1, keepdims=True)).as_matrix()


def gyro_turned(times: np.ndarray, R_wc: np.ndarray, tracked: np.ndarray, gyro: TelemetryStream | None,
                ) -> tuple[np.ndarray, dict]:
    """The camera's orientations (T, 3, 3, ``R_wc``'s axes) at the video frames ``times``, turned by
    ``gyro`` (camera axes, the video's clock) and held to the ``tracked`` frames' ``R_wc`` over
    CROSSOVER_S, and what was done for calibration.json; ``R_wc`` as it is where the gyro cannot be
    used."""
    if gyro is None:
        return R_wc, {"used": False, "why": "the video has no camera gyro in known axes"}
    if not gyro_covers(gyro, float(times[0]), float(times[-1])):
        return R_wc, {"used": False, "why": "the camera gyro does not cover the video"}
    first, last = _stretches(times, tracked)
    if len(first) < MIN_STRETCHES:
        return R_wc, {"used": False, "why": f"fewer than {MIN_STRETCHES} one-second stretches of tracked frames to read "
                                            "the gyro's bias from"}
    lag, bias, misfit, path = _fitted(gyro, times, R_wc, first, last)
    record = {"lag_ms": round(1000 * lag, 1), "bias_deg_s": np.round(np.degrees(bias), 3).tolist(),
              "median_misfit_deg": round(misfit, 3)}
    if misfit > MAX_MEDIAN_MISFIT_DEG or np.degrees(np.abs(bias)).max() > MAX_BIAS_DEG_S:
        return R_wc, {**record, "used": False, "why": "the gyro does not turn with the picture (a gimbal's, or a picture "
                                                      "stabilised in the camera)"}
    integral = path.at(times)
    offsets = R_wc @ np.swapaxes(integral, 1, 2)
    held = _held(offsets, tracked, int(round(2 * CROSSOVER_S / float(np.median(np.diff(times))))))
    turned = held @ integral
    moved = np.degrees(matrix_angle(turned[tracked], R_wc[tracked]))
    return turned, {**record, "used": True, "crossover_s": CROSSOVER_S,
                    "moved_deg": {"median": round(float(np.median(moved)), 3), "max": round(float(moved.max()), 3)}}
