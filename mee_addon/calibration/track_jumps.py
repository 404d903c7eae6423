"""Where SLAM's aligned model jumps further between frames than a head can move, cut it there.

COLMAP can register a run of frames confidently and wrongly: on a synthetic street walk 18
frames of the aligned model went 12 m off in 0.6 s (135 m/s at the worst step) and the rest
of the walk followed from there, a ghost copy of the street 12 m away, so the performance
ended 11 m under the floor. Every pose there had 110-200 inliers; only the motion shows it.
Once the map is aligned its units are metres, and no head moves ``MAX_STEP_SPEED_MS`` from
one frame to the next, so the frames of such a run are marked lost. Where the track comes
back to where the head could have got to in the meantime, that is all (the gap is
interpolated, as any lost frames are); where it does not, what follows is in coordinates of
its own and becomes a model of its own, for ``model_bridge`` to join across the gap with the
camera's gyro and the walk's speed, as it joins a model COLMAP started afresh. The part that
holds the board placements keeps its number, so the alignment stays as it was fitted.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .camera_alignment import CameraTrack
from .model_bridge import MAX_SPEED_MS

#: No head camera moves this fast (metres per second) from one frame to the next: a 33 cm
#: step at 30 fps. Well above a run's head speed (about 4 m/s) and SLAM's jitter on it (the
#: fastest step over eight synthetic takes that tracked well: 7 m/s, one frame).
MAX_STEP_SPEED_MS = 10.0
#: Steps too fast this close together (seconds) are one jump: a jump's frames wander before
#: the track settles in its new place.
SETTLE_S = 0.5


@dataclass(frozen=True)
class Jump:
    """One run of frames that moved impossibly fast, and what was done with it."""

    from_s: float  # the last frame before the jump
    to_s: float  # the first frame after it (those between are marked lost)
    fastest_ms: float
    rejoined: bool  # the track came back where the head could be; otherwise the parts are models apart
    model_after: int  # the model the frames after the jump are in

    def to_json(self) -> dict:
        return {"from_s": round(self.from_s, 3), "to_s": round(self.to_s, 3), "fastest_ms": round(self.fastest_ms, 1),
                "rejoined": self.rejoined, "model_after": self.model_after}


def split_at_jumps(track: CameraTrack, model: int, metres_per_unit: float, keep: np.ndarray) -> tuple[CameraTrack, list[Jump]]:
    """``track`` with ``model``'s impossible jumps marked lost and the parts between them that do
    not rejoin numbered as models of their own; the part holding the frames ``keep`` (the board
    placements, a boolean mask over frames) stays ``model``."""
    frames = np.flatnonzero(track.tracked & (track.segment == model))
    if len(frames) < 3:
        return track, []
    times, positions = track.time_s[frames], track.p_wc[frames] * metres_per_unit
    speeds = np.linalg.norm(np.diff(positions, axis=0), axis=1) / np.maximum(np.diff(times), 1e-9)
    runs = _runs(np.flatnonzero(speeds > MAX_STEP_SPEED_MS), times)
    if not runs:
        return track, []
    status, segment = track.status.copy(), track.segment.copy()
    piece = np.zeros(len(frames), dtype=int)  # which part between unrejoined jumps each frame is in
    jumps = []
    for first_step, last_step in runs:
        lost = frames[first_step + 1:last_step + 1]
        before, after = first_step, last_step + 1
        rejoined = bool(np.linalg.norm(positions[after] - positions[before]) / (times[after] - times[before]) <= MAX_SPEED_MS)
        status[lost], segment[lost] = 0, -1
        if not rejoined:
            piece[after:] += 1
        jumps.append((times[before], times[after], float(speeds[first_step:last_step + 1].max()), rejoined, after))
    anchored = np.bincount(piece[keep[frames]], minlength=piece.max() + 1).argmax() if keep[frames].any() else 0
    others = [p for p in range(piece.max() + 1) if p != anchored]
    number = {int(anchored): model, **{p: int(track.segment.max()) + 1 + k for k, p in enumerate(others)}}
    kept = segment[frames] >= 0
    segment[frames[kept]] = [number[p] for p in piece[kept]]
    report = [Jump(start, end, fastest, rejoined, number[piece[after]]) for start, end, fastest, rejoined, after in jumps]
    return dataclasses.replace(track, status=status, segment=segment), report


def _runs(steps: np.ndarray, times: np.ndarray) -> list[tuple[int, int]]:
    """Fast steps (indices into the model's frames) grouped into jumps: first and last step of each."""
    runs: list[tuple[int, int]] = []
    for step in steps:
        if runs and times[step] - times[runs[-1][1] + 1] <= SETTLE_S:
            runs[-1] = (runs[-1][0], step)
        else:
            runs.append((step, step))
    return runs
