"""Wrists moved along the paths their watches' accelerations say.

F_est reads each watch's world acceleration, but only as one of 62 inputs to a pose; what the
acceleration says of the wrist's own path is left unused. On the unseen styles (ground-truth
head, run M) the wrists' velocity was 32 cm/s off, the largest of any joint's after the feet.
Integrated twice an accelerometer drifts, so neither source does alone: here the wrist's path
is the one closest to F_est's whose acceleration, derived as calibration gives the watches' (supplement
equation 3 at F_est's step, then the moving average: ``dataset.measured_acceleration_as_trained``),
matches the watch's (``acceleration_paths``), with the weight (``ACCELERATION_WEIGHT``) that
puts the crossover at about half a hertz: slower than that the path is F_est's, faster it is
the watch's. The correction is smoothed over ``SMOOTH_FRAMES`` frames,
where the acceleration's white noise would otherwise come through, and each arm then reaches
its wrist's new place (``end_effectors``, ``limb_ik``).

Run M on the unseen styles, ground-truth head, watches that err as training simulates real
ones (``train.SensorNoise``), the shipped smoothing: MPJVE 20.9 -> 19.6 cm/s, MPJPE 4.58 -> 4.48 cm,
wrists 6.7 -> 6.0 cm; through the whole pipeline on eight synthetic takes (SLAM head) MPJVE
32.1 -> 29.8 cm/s (weights README, *Wrists on their watches' paths*).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.ndimage import gaussian_filter1d

from ..acceleration_paths import convolution, eased, path_corrections, second_difference
from ..imu_acceleration import box_weights, equation_3_weights
from .dataset import FPS, filter_lengths, measured_acceleration_as_trained

#: Weight (s⁴) of the acceleration's misfit against the path's distance from F_est's: a
#: crossover at 3.2 rad/s (0.5 Hz). Tried on the unseen styles (unsmoothed output; watches with 0.15 m/s² of noise
#: before the moving average, tilted, biased and drifting), with ``SMOOTH_FRAMES``: 0.03 (0.38 Hz)
#: gave MPJVE 18.9 cm/s, this 19.0, the seen styles 8.0 both (from 8.7); without it 0.003 (0.68 Hz)
#: 19.3, this 19.1. Ideal watches favour more (0.1: 18.4 against 18.7), noisier ones less (white
#: noise after the average: 0.03 gave 19.4 against this 19.3).
ACCELERATION_WEIGHT = 0.01
#: The correction's Gaussian smoothing (frames at F_est's rate): with white noise after the moving
#: average (0.15 m/s², as training adds it) the unseen styles' MPJVE was 22.2 cm/s without it,
#: worse than F_est's own 20.7, and 19.3 with it.
SMOOTH_FRAMES = 1.0
#: The most a wrist is moved (m), eased towards it: over the validation clips with noisy watches the
#: correction is 1.3 cm at the median, 7.6 cm at the 99th percentile, 18 cm at most, while one
#: glitching sample (100 m/s² for a frame) would throw the wrist 53 cm.
MAX_CORRECTION_M = 0.15


def acceleration_operator(frames: int, fps: float) -> sp.csr_matrix:
    """The linear map (frames x frames) from a path to its acceleration as calibration gives a
    watch's (``dataset.measured_acceleration_as_trained``): the one-frame second difference, then
    equation 3's triangle and the moving average over training's times at ``fps``."""
    step, box = filter_lengths(fps)
    return (convolution(frames, box_weights(box)) @ convolution(frames, equation_3_weights(step))
            @ second_difference(frames, fps)).tocsr()


def _bandwidth(fps: float) -> int:
    """How far either side of a frame ``acceleration_operator``'s row for it reaches."""
    step, box = filter_lengths(fps)
    return len(box_weights(box)) // 2 + len(equation_3_weights(step)) // 2 + 1


#: A frame's acceleration counts as measured while no more than this share of its filter's weight
#: falls where the watch sent nothing new (unseen styles, one 0.2-0.6 s dropout per watch and
#: clip: 0.1 and 0.25 alike; 0.5 and 0.75 worse by 0.5 and 1.5 cm/s; weights README).
MAX_UNMEASURED_SHARE = 0.25


def unmeasured(share: np.ndarray, fps: float) -> np.ndarray:
    """Frames (T, ...) whose acceleration, filtered as training's, takes more than
    ``MAX_UNMEASURED_SHARE`` of its weight from time without a new sample, given that time's share
    of each frame (T, ...): a dropout is marked as far as it reaches into the values, no further."""
    share = np.asarray(share, dtype=np.float64)
    return measured_acceleration_as_trained(share.reshape(len(share), -1), fps).reshape(share.shape) > MAX_UNMEASURED_SHARE


def measured_frames(acceleration: np.ndarray, fps: float) -> np.ndarray:
    """(T,) frames where a watch's acceleration (T, 3) says something of the path's own frames: not
    a repeat of the frame before, as where the recording ended early and calibration held its last
    value, and not so near either end that its filter reaches past it, to motion the path does not
    hold (calibration filters a take's watch over frames past the video, training's clips shrink
    their average there; carrying the path on past its ends to fit those frames too threw a
    validation clip's last wrist 9.5 cm where its accelerations were training's)."""
    measured = np.ones(len(acceleration), dtype=bool)
    measured[1:] = ~np.all(acceleration[1:] == acceleration[:-1], axis=-1)
    reach = _bandwidth(fps)
    measured[:reach] = measured[-reach:] = False
    return measured


def watch_paths(paths: np.ndarray, accelerations: np.ndarray, fps: float, measured: np.ndarray | None = None) -> np.ndarray:
    """Wrist paths (T, K, 3, world) as close to ``paths`` as their accelerations let them be
    while matching ``accelerations`` (T, K, 3, world, m/s², as ``SensorInputs.wrist_acc``) where
    ``measured`` (T, K; None: everywhere) says a watch measured them."""
    frames, bandwidth = len(paths), _bandwidth(fps)
    if frames <= 2 * bandwidth:
        return paths
    operator = acceleration_operator(frames, fps)
    fitted = np.array(paths, dtype=np.float64)
    for k in range(paths.shape[1]):
        correction = path_corrections(paths[:, k], accelerations[:, k], operator, bandwidth, ACCELERATION_WEIGHT,
                                      measured_frames(accelerations[:, k], fps) & (True if measured is None else measured[:, k]))
        fitted[:, k] += eased(gaussian_filter1d(correction, SMOOTH_FRAMES * fps / FPS, axis=0, mode="nearest"), MAX_CORRECTION_M)
    return fitted
