"""Values sampled on one clock, read at the times of another: linear, or slerp for rotations.

Frame rates differ between what a take was filmed at, what F_est was trained at and what a
mocap clip was captured at; every conversion between them asks the same question (between
which two samples does each new time fall, and how far), so it is answered once here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import rotations as rot


@dataclass(frozen=True)
class Interpolation:
    """For each target time, the sample before it (``lo``) and its fraction of the way to the next."""

    lo: np.ndarray  # (N,) int
    t: np.ndarray  # (N,) in [0, 1]

    @classmethod
    def between(cls, source_times: np.ndarray, target_times: np.ndarray) -> Interpolation:
        """Target times outside the source's span hold its first or last sample."""
        source = np.asarray(source_times, dtype=np.float64)
        if len(source) < 2:
            raise ValueError("interpolation needs at least two samples")
        target = np.clip(np.asarray(target_times, dtype=np.float64), source[0], source[-1])
        lo = np.clip(np.searchsorted(source, target, side="right") - 1, 0, len(source) - 2)
        t = (target - source[lo]) / (source[lo + 1] - source[lo])
        return cls(lo, np.clip(t, 0.0, 1.0))

    def _weight(self, values: np.ndarray) -> np.ndarray:
        return self.t.reshape((-1,) + (1,) * (values.ndim - 1))

    def linear(self, values: np.ndarray) -> np.ndarray:
        """``values`` (N_source, ...) at the target times."""
        values = np.asarray(values, dtype=np.float64)
        w = self._weight(values)
        return values[self.lo] * (1.0 - w) + values[self.lo + 1] * w

    def slerp(self, quats: np.ndarray) -> np.ndarray:
        """Scalar-last quaternions (N_source, ..., 4) at the target times, along the shortest arc."""
        quats = np.asarray(quats, dtype=np.float64)
        t = np.broadcast_to(self._weight(quats[..., 0]), quats[self.lo].shape[:-1])
        return rot.quat_slerp(quats[self.lo], quats[self.lo + 1], t)

    def slerp_matrices(self, matrices: np.ndarray) -> np.ndarray:
        """Rotation matrices (N_source, ..., 3, 3) at the target times."""
        return rot.quat_to_matrix(self.slerp(rot.matrix_to_quat(matrices)))
