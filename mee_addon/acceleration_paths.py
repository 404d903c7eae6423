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


def second_difference(frames: int, fps: float, step: int = 1) -> sp.csr_matrix:
    """(frames x frames) central second difference over ``step`` frames, (p[t-n] + p[t+n] - 2 p[t])
    / (n dt)², its edges held at the nearest full difference (``imu_acceleration``); needs more
    than 2 ``step`` frames."""
    t = np.arange(frames)
    centre = np.clip(t, step, frames - step - 1)
    scale = (fps / step) ** 2
    return sp.csr_matrix((np.tile([scale, scale, -2.0 * scale], frames),
                          (np.repeat(t, 3), np.stack([centre - step, centre + step, centre], axis=1).ravel())),
                         shape=(frames, frames))


def moving_average(frames: int, window: int) -> sp.csr_matrix:
    """(frames x frames) centred moving average of ``window`` (odd) frames that shrinks near the
    ends, as ``capture.imu_stream.smooth_acceleration``."""
    t = np.arange(frames)
    half = window // 2
    reach = np.minimum(half, np.minimum(t, frames - 1 - t))
    offsets = np.arange(-half, half + 1)
    rows, cols = np.broadcast_arrays(t[:, None], t[:, None] + offsets)
    keep = np.abs(offsets)[None, :] <= reach[:, None]
    values = np.broadcast_to(1.0 / (2 * reach[:, None] + 1), keep.shape)
    return sp.csr_matrix((values[keep], (rows[keep], cols[keep])), shape=(frames, frames))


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
