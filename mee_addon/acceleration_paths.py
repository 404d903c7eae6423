"""A path measured twice: where a tracker puts it, and what an accelerometer says of its motion.

Camera tracking and F_est place a head or a wrist well over seconds and poorly from frame to
frame; an accelerometer is the other way round, since integrated twice it drifts. The path
kept is the one closest to the tracked one whose acceleration, through the same linear
operator that made the measured one (a second difference, perhaps averaged), matches the
measurement: one banded least-squares problem per path. Its ``weight`` (s⁴) puts the crossover
where the operator's gain, about ω², is the weight's inverse square root: at 0.01, 3.2 rad/s
(0.5 Hz). Used for the wrists (``estimation.watch_paths``) and the head camera
(``calibration.camera_path``).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.linalg import solveh_banded


def second_difference(frames: int, fps: float) -> sp.csr_matrix:
    """(frames x frames) central second difference, (p[t-1] + p[t+1] - 2 p[t]) / dt², its edges held
    at the nearest full difference; needs more than 2 frames."""
    t = np.arange(frames)
    centre = np.clip(t, 1, frames - 2)
    scale = fps**2
    return sp.csr_matrix((np.tile([scale, scale, -2.0 * scale], frames),
                          (np.repeat(t, 3), np.stack([centre - 1, centre + 1, centre], axis=1).ravel())),
                         shape=(frames, frames))


def convolution(frames: int, weights: np.ndarray) -> sp.csr_matrix:
    """(frames x frames) centred convolution with ``weights`` (odd length), values beyond the ends
    taken as held, as ``scipy.ndimage.convolve1d`` in mode ``nearest`` (``imu_acceleration``)."""
    reach = len(weights) // 2
    t = np.arange(frames)
    columns = np.clip(t[:, None] + np.arange(-reach, reach + 1), 0, frames - 1)
    return sp.csr_matrix((np.tile(weights, frames), (np.repeat(t, len(weights)), columns.ravel())), shape=(frames, frames))


def path_corrections(paths: np.ndarray, accelerations: np.ndarray, operator: sp.spmatrix, bandwidth: int,
                     weight: float, measured: np.ndarray | None = None) -> np.ndarray:
    """How far (T, 3) to move ``paths`` (T, 3) so that ``operator`` (T x T, each row spanning at most
    2 ``bandwidth`` + 1 columns) applied to them comes as close to ``accelerations`` (T, 3) as the
    distance moved allows, at ``weight``; ``measured`` (T,) bool, frames the accelerations hold
    (default all; a frame with a value that is not finite never counts)."""
    frames = len(paths)
    finite = np.all(np.isfinite(accelerations), axis=-1)
    mask = (finite if measured is None else finite & np.asarray(measured, dtype=bool)).astype(float)
    accelerations = np.where(finite[:, None], accelerations, 0.0)
    weighted = (operator.T @ sp.diags(weight * mask)).tocsr()
    normal = (weighted @ operator + sp.identity(frames)).tocsr()
    band = 2 * bandwidth
    upper = np.zeros((band + 1, frames))  # solveh_banded's upper form: row band - d holds diagonal d
    for d in range(band + 1):
        upper[band - d, d:] = normal.diagonal(d)
    return solveh_banded(upper, np.asarray(weighted @ (accelerations - operator @ paths)))


def eased(correction: np.ndarray, cap_m: float) -> np.ndarray:
    """Corrections (..., 3) drawn in smoothly to at most ``cap_m`` (tanh of their length)."""
    length = np.linalg.norm(correction, axis=-1, keepdims=True)
    return correction * cap_m * np.tanh(length / cap_m) / np.maximum(length, 1e-12)
