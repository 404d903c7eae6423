"""SLAM models that share no keyframe with the aligned one, joined to it across their gap.

Where the camera loses track (a turn towards a plain facade), COLMAP starts a new model in
coordinates of its own, and only the model holding the board placements is aligned: the
frames of the others used to get the head pose of their nearest aligned neighbour, so a
walk that lost the camera half-way froze in place. Models the SLAM stage could follow
into across their boundary (``tracking.follow_join``) arrive joined already; for the rest, a
short gap can be crossed with what the camera itself measured and one assumption about the walk:

- rotation: the camera's gyro, its bias measured against the aligned track beside the gap,
  integrated over the gap, carries the last aligned orientation to the new model's first
  frames;
- scale and offset: the head keeps its speed across the gap. The new model's speed over
  its first step (in its own units) against the aligned one's over its last step gives
  the scale, and the aligned position carried over the gap at the mean of the two
  velocities gives the offset.

The speed assumption is the weak part: a performer who slows down in the gap scales the
new model by as much, and the speed is the camera's, which a head turn changes by its lever
arm on the head (about 0.1 m/s per rad/s). So a joined model is reported with its gap,
speed and transform, one that would make the head outrun a sprinter is refused, and the
aligned model's own frames are never changed. Only tails are joined (models before the
aligned track's first frame or after its last): a model in a gap of the aligned one is
interpolated across as before. Models are joined nearest gap first, so a chain of them
joins one by one.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from ..camera_gyro import BIAS_WINDOW_S, gyro_bias, gyro_covers, gyro_rotation
from ..capture.video import TelemetryStream
from ..similarity import Similarity
from .camera_alignment import CameraTrack

#: The longest gap crossed (seconds): beyond it the walk's speed and the gyro both drift too far.
MAX_GAP_S = 2.0
#: Seconds of track on each side over which the speeds are measured: one step of a walk,
#: which evens out the head's surge within a step and is short enough to follow a walk
#: that speeds up or slows down (a second-long window, on a take that sped up from 0.5 to
#: 1.2 m/s across it, scaled the new model 25 % short).
SPEED_WINDOW_S = 0.5
#: Below this head speed (metres per second, aligned side) the speed says nothing about scale.
MIN_SPEED_MS = 0.3
#: No head moves faster than this (metres per second, over SPEED_WINDOW_S): a joined model
#: that would is refused, as its scale came from a walk that stopped in the gap.
MAX_SPEED_MS = 6.0
#: A walk's path over SPEED_WINDOW_S is this straight or more (distance over path length).
MIN_STRAIGHTNESS = 0.6
#: Frames of the new model whose gyro-carried orientations fix its rotation.
ROTATION_FRAMES = 10


@dataclass(frozen=True)
class Bridge:
    """How one model was joined, or why it was not (``reason`` set, the rest unused)."""

    model: int
    first_s: float
    last_s: float
    gap_s: float
    speed_ms: float = 0.0  # the aligned side's speed, metres per second
    turn_deg: float = 0.0  # the walk's change of direction across the gap
    reason: str | None = None
    main_from_model: Similarity | None = None  # aligned model's coordinates from the joined one's

    def to_json(self) -> dict:
        out = {"model": self.model, "first_s": round(self.first_s, 3), "last_s": round(self.last_s, 3),
               "gap_s": round(self.gap_s, 3) if np.isfinite(self.gap_s) else None}
        if self.reason is not None:
            return {**out, "joined": False, "reason": self.reason}
        return {**out, "joined": True, "speed_ms": round(self.speed_ms, 3), "turn_deg": round(self.turn_deg, 1),
                "main_from_model": self.main_from_model.to_json()}


def mean_velocity(times: np.ndarray, positions: np.ndarray, start_s: float, end_s: float) -> np.ndarray | None:
    """Mean velocity between the tracked samples nearest ``start_s`` and ``end_s``, None if
    the samples do not span most of that window."""
    inside = (times >= start_s - 1e-9) & (times <= end_s + 1e-9)
    if inside.sum() < 2:
        return None
    t, p = times[inside], positions[inside]
    if t[-1] - t[0] < 0.75 * (end_s - start_s):
        return None
    return (p[-1] - p[0]) / (t[-1] - t[0])


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    cosine = float(a @ b / max(np.linalg.norm(a) * np.linalg.norm(b), 1e-12))
    return float(np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0))))


def _join(track: CameraTrack, main: int, model: int, gyro: TelemetryStream, metres_per_unit: float,
          ) -> tuple[CameraTrack, Bridge]:
    joined = track.tracked & (track.segment == main)
    frames = np.flatnonzero(track.tracked & (track.segment == model))
    first, last = frames[0], frames[-1]
    before, after = np.flatnonzero(joined[:first]), last + 1 + np.flatnonzero(joined[last + 1:])
    t = track.time_s
    gaps = {"after": t[first] - t[before[-1]] if len(before) else np.inf,
            "before": t[after[0]] - t[last] if len(after) else np.inf}
    side = min(gaps, key=gaps.get)
    report = dict(model=model, first_s=float(t[first]), last_s=float(t[last]), gap_s=float(gaps[side]))
    if len(before) and len(after):
        # Joined from one side, its far end would not meet the aligned track where it resumes;
        # the aligned poses on both sides are interpolated across it instead, as before.
        return track, Bridge(**report, reason="the aligned model resumes after it, so its gap is interpolated across")
    if gaps[side] > MAX_GAP_S:
        return track, Bridge(**report, reason=f"the gap is longer than {MAX_GAP_S:g} s")
    # ``anchor``: the aligned frame next to the gap; ``edge``: the new model's frame across it.
    anchor, edge, sign = (before[-1], first, 1.0) if side == "after" else (after[0], last, -1.0)
    ours = track.tracked & (track.segment == model)
    near = frames[:ROTATION_FRAMES] if side == "after" else frames[-ROTATION_FRAMES:]
    needed = (t[anchor] - sign * BIAS_WINDOW_S, t[anchor], *t[near])
    if not gyro_covers(gyro, min(needed), max(needed)):
        return track, Bridge(**report, reason="the camera gyro has no readings (or unreadable ones) across the gap")
    bias = gyro_bias(gyro, t[joined], track.R_wc[joined], t[anchor])
    carried = [track.R_wc[anchor] @ gyro_rotation(gyro, t[anchor], t[n], bias) for n in near]
    R = Rotation.from_matrix(np.array([c @ track.R_wc[n].T for c, n in zip(carried, near, strict=True)])).mean().as_matrix()
    window = sign * SPEED_WINDOW_S
    v_main = mean_velocity(t[joined], track.p_wc[joined], *sorted((t[anchor] - window, t[anchor])))
    v_model = mean_velocity(t[ours], track.p_wc[ours] @ R.T, *sorted((t[edge], t[edge] + window)))
    if v_main is None or v_model is None:
        return track, Bridge(**report, reason=f"less than {SPEED_WINDOW_S:g} s of track on a side of the gap")
    speed = float(np.linalg.norm(v_main)) * metres_per_unit
    if speed < MIN_SPEED_MS:
        return track, Bridge(**report, reason=f"the head moved slower than {MIN_SPEED_MS:g} m/s before the gap")
    if _straightness(t[ours], track.p_wc[ours], *sorted((t[edge], t[edge] + window))) < MIN_STRAIGHTNESS:
        # Its units are unknown, so whether it moves is read from its path's shape: a walk goes
        # one way, a standing head's SLAM jitter every way.
        return track, Bridge(**report, reason="the head did not move steadily one way after the gap")
    scale = float(np.linalg.norm(v_main) / np.linalg.norm(v_model))
    # Across the gap at the mean of the two sides' velocities: a walk that turned in the gap
    # (the likely reason it was lost) lands between the two headings, not along the first.
    offset = track.p_wc[anchor] + 0.5 * (v_main + scale * v_model) * (t[edge] - t[anchor]) - scale * R @ track.p_wc[edge]
    moved = track.segment == model
    p_wc, R_wc, segment = track.p_wc.copy(), track.R_wc.copy(), track.segment.copy()
    p_wc[moved] = scale * track.p_wc[moved] @ R.T + offset
    fastest = _fastest_ms(t[ours], p_wc[ours]) * metres_per_unit
    if fastest > MAX_SPEED_MS:
        # The performer slowed down or stopped across the gap, and the speeds' ratio blew the scale up.
        return track, Bridge(**report, reason=f"joined, the head would move at {fastest:.0f} m/s")
    R_wc[moved] = R @ track.R_wc[moved]
    segment[moved] = main
    bridge = Bridge(**report, speed_ms=speed, turn_deg=_angle_deg(v_main, v_model * scale),
                    main_from_model=Similarity(scale, R, offset))
    return dataclasses.replace(track, p_wc=p_wc, R_wc=R_wc, segment=segment), bridge


def _straightness(times: np.ndarray, positions: np.ndarray, start_s: float, end_s: float) -> float:
    """Distance over path length between ``start_s`` and ``end_s``, the path sampled every
    0.1 s: about 1 for a walk (the head sways a little), far less for a head standing still."""
    inside = np.flatnonzero((times >= start_s - 1e-9) & (times <= end_s + 1e-9))
    if len(inside) < 2:
        return 0.0
    samples = inside[np.unique(np.searchsorted(times[inside], np.arange(times[inside[0]], times[inside[-1]], 0.1)))]
    path = np.concatenate([positions[samples], positions[inside[-1:]]])
    length = np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
    return float(np.linalg.norm(path[-1] - path[0]) / length) if length > 0 else 0.0


def _fastest_ms(times: np.ndarray, positions: np.ndarray) -> float:
    """The highest speed over SPEED_WINDOW_S anywhere in a track (its units per second)."""
    ends = np.searchsorted(times, times + SPEED_WINDOW_S)
    ok = ends < len(times)
    if not ok.any():
        return 0.0
    span = times[ends[ok]] - times[ok]
    return float((np.linalg.norm(positions[ends[ok]] - positions[ok], axis=1) / np.maximum(span, 1e-9)).max())


def join_models(track: CameraTrack, main: int, gyro: TelemetryStream | None, metres_per_unit: float,
                ) -> tuple[CameraTrack, list[Bridge]]:
    """The track with every model that can be joined moved into ``main``'s coordinates and
    numbered ``main``, and what was done with each other model. ``metres_per_unit`` is the
    aligned model's scale, for the speed bound; without a gyro nothing is joined."""
    others = sorted(set(track.segment[track.tracked].tolist()) - {main})
    if gyro is None:
        return track, [Bridge(m, *_span(track, m), gap_s=np.nan, reason="the video has no camera gyro") for m in others]
    bridges: list[Bridge] = []
    while others:
        tries = [_join(track, main, m, gyro, metres_per_unit) for m in others]
        joined = [(i, b) for i, (_, b) in enumerate(tries) if b.reason is None]
        if not joined:
            bridges += [b for _, b in tries]
            break
        i, bridge = min(joined, key=lambda pair: pair[1].gap_s)
        track = tries[i][0]
        bridges.append(bridge)
        others.remove(bridge.model)
    return track, sorted(bridges, key=lambda b: b.first_s)


def _span(track: CameraTrack, model: int) -> tuple[float, float]:
    times = track.time_s[track.tracked & (track.segment == model)]
    return float(times[0]), float(times[-1])
