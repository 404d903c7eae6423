"""From per-frame registrations to the ``camera.npz`` trajectory: gaps filled, losses named.

A frame that PnP could not place but that lies in a short gap between two posed frames of
the same segment is interpolated (the head does not jump in a fraction of a second); longer
gaps and gaps across segments are reported as lost, never bridged by a guess.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import rotations as rot
from .register import Registration

LOST, INTERPOLATED, SOLVED = 0, 1, 2
#: Longest gap (seconds) filled by interpolation.
MAX_INTERPOLATED_GAP_S = 0.5


@dataclass(frozen=True)
class Trajectory:
    time_s: np.ndarray  # (N,)
    R_wc: np.ndarray  # (N, 3, 3) camera-to-world
    p_wc: np.ndarray  # (N, 3) camera centres
    status: np.ndarray  # (N,) int8: LOST, INTERPOLATED, SOLVED
    segment: np.ndarray  # (N,) int16: the model a pose belongs to, -1 where lost

    def spans(self, status: int) -> list[tuple[int, int]]:
        """First and last frame of each run of frames with ``status``."""
        return runs(self.status == status)

    def segments(self) -> list[dict]:
        """Each segment's first and last frame and its number of posed frames."""
        out = []
        for seg in sorted(set(self.segment.tolist()) - {-1}):
            frames = np.flatnonzero(self.segment == seg)
            out.append({"segment": seg, "first_frame": int(frames[0]), "last_frame": int(frames[-1]),
                        "frames": int(frames.size)})
        return out


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return [(int(a), int(b) - 1) for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True)]


def build_trajectory(reg: Registration, fps: float, max_gap_s: float = MAX_INTERPOLATED_GAP_S) -> Trajectory:
    n = len(reg.solved)
    max_gap = int(round(max_gap_s * fps))
    R_wc = np.swapaxes(reg.R_cw, 1, 2).copy()
    p_wc = -np.einsum("nji,nj->ni", reg.R_cw, reg.t_cw)
    status = np.where(reg.solved, SOLVED, LOST).astype(np.int8)
    segment = np.where(reg.solved, reg.segment, -1).astype(np.int16)
    for first, last in runs(~reg.solved):
        before, after = first - 1, last + 1
        if before < 0 or after >= n or segment[before] != segment[after] or last - first + 1 > max_gap:
            continue
        t = (np.arange(first, last + 1) - before) / (after - before)
        q = rot.quat_slerp(rot.matrix_to_quat(R_wc[before]), rot.matrix_to_quat(R_wc[after]), t)
        R_wc[first:last + 1] = rot.quat_to_matrix(q)
        p_wc[first:last + 1] = (1 - t)[:, None] * p_wc[before] + t[:, None] * p_wc[after]
        status[first:last + 1] = INTERPOLATED
        segment[first:last + 1] = segment[before]
    lost = status == LOST
    R_wc[lost] = np.eye(3)
    p_wc[lost] = 0.0
    return Trajectory(np.arange(n) / fps, R_wc, p_wc, status, segment)
