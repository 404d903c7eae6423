"""Where SLAM's aligned model jumps further between frames than a head can move, cut it there.

COLMAP can register a run of frames confidently and wrongly: on a synthetic street walk 18
frames of the aligned model went 12 m off in 0.6 s (135 m/s at the worst step) and the rest
of the walk followed from there, a ghost copy of the street 12 m away and turned 22°, so the
performance ended 11 m under the floor. Every pose there had 110-200 inliers; only the motion
shows it. Once the map is aligned its units are metres, and no head moves
``MAX_STEP_SPEED_MS`` from one frame to the next, so the frames of such a run are marked lost.
Where the track comes back to where the walk would have got to, that is all (the gap is
interpolated, as any lost frames are); likewise where a later jump lands back where the walk
was before an earlier one (the map took over again after a ghost excursion, which is dropped).
Where it does neither, the part across the jump from the
board is in coordinates of its own and becomes a model of its own, for ``model_bridge`` to
join across the gap with the camera's gyro and the walk's speed, as it joins a model COLMAP
started afresh. A part that cannot be joined is given back to the aligned model as it was
(a snap of half a metre is better kept than the rest of the take lost), and the finding says
so. The part that holds the board placements keeps its number, so the alignment stands.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .camera_alignment import CameraTrack
from .model_bridge import SPEED_WINDOW_S, Bridge, mean_velocity

#: No head camera moves this fast (metres per second) from one frame to the next: a 33 cm
#: step at 30 fps. Well above a run's head speed (about 4 m/s) and SLAM's jitter on it (the
#: fastest step over eight synthetic takes that tracked well: 7 m/s, one frame).
MAX_STEP_SPEED_MS = 10.0
#: Steps too fast this close together (seconds) are one jump: a jump's frames wander before
#: the track settles in its new place.
SETTLE_S = 0.5
#: The track has come back where it lands this close (metres) to where the walk, at its speed
#: before the jump, would be, plus REJOIN_MS for every second of the jump (the walk may have
#: sped up or slowed down meanwhile).
REJOIN_M = 0.3
REJOIN_MS = 1.0
#: A jump is read as landing back on a part before an earlier jump only this soon (seconds) after
#: that part's last frame: with the bound above growing a metre a second, a later landing could
#: as well be a ghost copy of the street a few metres off.
RETURN_WITHIN_S = 5.0


@dataclass(frozen=True)
class Jump:
    """One run of frames that moved impossibly fast, and what became of the track across it."""

    from_s: float  # the last frame before the jump
    to_s: float  # the first frame after it (those between are marked lost)
    fastest_ms: float
    #: "interpolated" (the track came back where the walk would be: nothing more to do), "returned"
    #: (it landed back where the walk was before an earlier jump: what lies between is dropped),
    #: "joined" (by model_bridge), "kept" (could not be joined: as tracked) or "dropped" (too
    #: short to join, or an excursion the track returned from: lost).
    outcome: str
    #: The model the part across the jump from the board was given (None when it came back or was dropped).
    moved_model: int | None = None
    moved_side: str = ""  # "before" or "after": which side of the jump that part is on
    reason: str | None = None  # why it could not be joined, or why its part was dropped
    #: "returned": the time of the last frame before the earlier jump, where the walk resumed.
    back_to_s: float | None = None
    bridge: dict | None = None  # ``model_bridge.Bridge.to_json`` of the join tried

    def to_json(self) -> dict:
        out = {"from_s": round(self.from_s, 3), "to_s": round(self.to_s, 3), "fastest_ms": round(self.fastest_ms, 1),
               "outcome": self.outcome}
        if self.moved_side:
            out["moved_side"] = self.moved_side
        if self.reason is not None:
            out["reason"] = self.reason
        if self.back_to_s is not None:
            out["back_to_s"] = round(self.back_to_s, 3)
        if self.bridge is not None:
            out["bridge"] = self.bridge
        return out


def split_at_jumps(track: CameraTrack, model: int, metres_per_unit: float, keep: np.ndarray) -> tuple[CameraTrack, list[Jump]]:
    """``track`` with ``model``'s impossible jumps marked lost and the parts between them that do
    not rejoin numbered as models of their own (after every number ``track`` uses); the part
    holding the frames ``keep`` (the board placements, a boolean mask over frames) stays
    ``model``. Parts shorter than the bridge's speed window are marked lost too: they cannot
    be joined, and a frame or two alone past a jump is the jump's."""
    frames = np.flatnonzero(track.tracked & (track.segment == model))
    if len(frames) < 3:
        return track, []
    times, positions = track.time_s[frames], track.p_wc[frames] * metres_per_unit
    speeds = np.linalg.norm(np.diff(positions, axis=0), axis=1) / np.maximum(np.diff(times), 1e-9)
    runs = _runs(np.flatnonzero(speeds > MAX_STEP_SPEED_MS), times)
    if not runs:
        return track, []
    lost = np.zeros(len(frames), dtype=bool)
    piece = np.zeros(len(frames), dtype=int)  # which coordinates (a part between unrejoined jumps) each frame is in
    on_board = keep[frames]
    jumps, after_of, excursions = [], [], set()
    for first_step, last_step in runs:
        before, after = first_step, last_step + 1
        lost[before + 1:after] = True
        jump = Jump(float(times[before]), float(times[after]), float(speeds[first_step:after].max()), "interpolated")
        if not _comes_back(times, positions, before, after):
            home = _earlier_part_resumed(times, positions, piece, lost, before, after)
            if home is not None and (on_board[home[1] + 1:after] & ~lost[home[1] + 1:after]).any():
                home = None  # the board was seen out there: that is where the alignment stands
            if home is None:
                piece[after:] = piece.max() + 1
                jump = dataclasses.replace(jump, outcome="kept")
            else:  # the excursion in between is dropped: the head is interpolated across it
                part, left = home
                excursions |= set(piece[left + 1:after].tolist()) - {part}
                lost[left + 1:after] = True
                piece[after:] = part
                jump = dataclasses.replace(jump, outcome="returned", back_to_s=float(times[left]))
        jumps.append(jump)
        after_of.append(after)
    seen_board = on_board & ~lost
    anchored = int(np.bincount(piece[seen_board], minlength=piece.max() + 1).argmax()) if seen_board.any() else 0
    others = [p for p in range(piece.max() + 1) if p != anchored]
    number = {anchored: model, **{p: int(track.segment.max()) + 1 + k for k, p in enumerate(others)}}
    dropped = set()
    for p in others:
        inside = (piece == p) & ~lost
        if not inside.any() or times[inside][-1] - times[inside][0] < SPEED_WINDOW_S:
            lost |= inside
            dropped.add(p)
    status, segment = track.status.copy(), track.segment.copy()
    status[frames[lost]], segment[frames[lost]] = 0, -1
    segment[frames[~lost]] = [number[p] for p in piece[~lost]]
    jumps = [jump if jump.outcome != "kept" else _moved(jump, piece[after - 1], piece[after], anchored, number, dropped,
                                                        excursions)
             for jump, after in zip(jumps, after_of, strict=True)]
    return dataclasses.replace(track, status=status, segment=segment), jumps


def settle_jumps(track: CameraTrack, model: int, jumps: list[Jump], bridges: list[Bridge]) -> tuple[CameraTrack, list[Jump]]:
    """After ``model_bridge.join_models``: the parts it could not join given back to ``model``
    as they were tracked, and each jump's outcome."""
    tried = {b.model: b for b in bridges}
    segment = track.segment.copy()
    settled = []
    for jump in jumps:
        bridge = tried.get(jump.moved_model)
        if bridge is None:
            settled.append(jump)
        elif bridge.reason is not None:
            segment[segment == jump.moved_model] = model
            settled.append(dataclasses.replace(jump, outcome="kept", reason=bridge.reason, bridge=bridge.to_json()))
        else:
            settled.append(dataclasses.replace(jump, outcome="joined", bridge=bridge.to_json()))
    return dataclasses.replace(track, segment=segment), settled


def made_by_jumps(jumps: list[Jump]) -> set[int]:
    """The model numbers ``split_at_jumps`` gave parts of the aligned track."""
    return {jump.moved_model for jump in jumps if jump.moved_model is not None}


def _moved(jump: Jump, piece_before: int, piece_after: int, anchored: int, number: dict[int, int], dropped: set[int],
           excursions: set[int]) -> Jump:
    """The jump with the part across it from the board named: after it unless the board is after
    it; a part too short to join, or one the track came back from, is dropped."""
    side = "before" if piece_after == anchored else "after"
    moved = piece_before if side == "before" else piece_after
    if moved in dropped:
        reason = "the track came back from them" if moved in excursions else "too few to join back"
        return dataclasses.replace(jump, moved_side=side, outcome="dropped", reason=reason)
    return dataclasses.replace(jump, moved_model=number[moved], moved_side=side)


def _comes_back(times: np.ndarray, positions: np.ndarray, before: int, after: int,
                walked: np.ndarray | None = None) -> bool:
    """Whether the frame after a jump lies where the walk up to frame ``before`` would have got to
    (its speed read off the frames ``walked``, a mask, all of them by default)."""
    gap = times[after] - times[before]
    upto = np.arange(len(times)) <= before
    walked = upto if walked is None else walked & upto
    velocity = mean_velocity(times[walked], positions[walked], times[before] - SPEED_WINDOW_S, times[before])
    expected = positions[before] + (np.zeros(3) if velocity is None else velocity) * gap
    return bool(np.linalg.norm(positions[after] - expected) <= REJOIN_M + REJOIN_MS * gap)


def _earlier_part_resumed(times: np.ndarray, positions: np.ndarray, piece: np.ndarray, lost: np.ndarray,
                          before: int, after: int) -> tuple[int, int] | None:
    """The earlier part whose coordinates the track lands back in after a jump, and that part's
    last frame before it, if any: a run of frames registered to a ghost copy of the map can end
    where the map takes over again, and the walk then goes on in the coordinates it left, which
    need no joining. The latest part first."""
    here = piece[before]
    for part in sorted(set(piece[:before].tolist()) - {here}, key=lambda p: -np.flatnonzero(piece[:before] == p)[-1]):
        walked = (piece == part) & ~lost
        seen = np.flatnonzero(walked[:before])
        if len(seen) and times[after] - times[seen[-1]] <= RETURN_WITHIN_S \
                and _comes_back(times, positions, int(seen[-1]), after, walked):
            return part, int(seen[-1])
    return None


def _runs(steps: np.ndarray, times: np.ndarray) -> list[tuple[int, int]]:
    """Fast steps (indices into the model's frames) grouped into jumps: first and last step of each."""
    runs: list[tuple[int, int]] = []
    for step in steps:
        if runs and times[step] - times[runs[-1][1] + 1] <= SETTLE_S:
            runs[-1] = (runs[-1][0], step)
        else:
            runs.append((step, step))
    return runs
