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

from ..camera_gyro import GyroPath, best_lag, gyro_covers, lagged, median_bias, turns_with_picture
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


def _fitted(gyro: TelemetryStream, times: np.ndarray, R_wc: np.ndarray, first: np.ndarray,
            last: np.ndarray) -> tuple[float, np.ndarray, float, GyroPath]:
    """(lag, bias, median misfit, the integral less the bias) at the gyro's lag behind the picture
    (within MAX_LAG_S) that matches tracking's one-second turns best, as ``camera_gyro.fit_gyro``
    finds it beside a span (``best_lag``)."""
    start, end = float(times[0]), float(times[-1])
    turns = np.swapaxes(R_wc[first], 1, 2) @ R_wc[last]

    def at(lag: float) -> tuple[float, np.ndarray, float, GyroPath]:
        shifted = lagged(gyro, lag)
        bias = median_bias(GyroPath(shifted, start, end).between(times[first], times[last]), turns, times[last] - times[first])
        path = GyroPath(shifted, start, end, bias)
        misfit = float(np.degrees(np.median(matrix_angle(turns, path.between(times[first], times[last])))))
        return lag, bias, misfit, path

    return best_lag(at, lambda fit: fit[2])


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
    if not turns_with_picture(misfit, bias):
        return R_wc, {**record, "used": False, "why": "the gyro does not turn with the picture (a gimbal's, or a picture "
                                                      "stabilised in the camera)"}
    integral = path.at(times)
    offsets = R_wc @ np.swapaxes(integral, 1, 2)
    held = _held(offsets, tracked, int(round(2 * CROSSOVER_S / float(np.median(np.diff(times))))))
    turned = held @ integral
    moved = np.degrees(matrix_angle(turned[tracked], R_wc[tracked]))
    return turned, {**record, "used": True, "crossover_s": CROSSOVER_S,
                    "moved_deg": {"median": round(float(np.median(moved)), 3), "max": round(float(moved.max()), 3)}}
