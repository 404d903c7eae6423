"""Models that follow one another in time, joined by following the first into the second.

Where COLMAP cannot carry its map on (a walk up to a painted wall, a turn towards a plain
facade), it starts a new model in coordinates of its own for the frames after, and the two
share no keyframe, so ``merge`` cannot join them. Calibration could then only guess how the
new model sits in the board's (``model_bridge``: the gyro for its turn, the walk's speed for
its scale), and the speed of a walk turning left into a wall put a room take's last 2.8 s
half a metre off.

The two models' frames meet in time, though, and ``extend``'s visual odometry can follow the
first model's keyframe before the boundary on into the second's first second and a half, and
the second's first keyframe back into the first's last: those frames are then posed in both
models' coordinates at once, and the similarity between the two sets of poses (rotation from
the cameras' orientations, scale and offset from their centres, as ``merge`` fits shared
keyframes) says where the second model lies. It is used only where it carries the frames onto
each other (``merge``'s tolerances), so a model the odometry could not follow far, or that
bends against it, is left for calibration as before. Where the wall that split the models
starves the odometry too (that room take: 13 frames followed in all), nothing is joined.
"""

from __future__ import annotations

import dataclasses
import os

import cv2
import numpy as np
import pycolmap

from ..capture.video import TelemetryStream, iter_frames
from ..similarity import Similarity
from .extend import LEAD_SECONDS, MAX_SECONDS, NO_GYRO, Plan, follow_from, gyro_turns, mapped_keyframe
from .merge import Poses, fit_poses
from .register import KeyView, Registration
from .rolling_shutter import RollingShutter
from .trajectory import build_trajectory

#: How far (seconds) the first model is followed into the second: long enough for the head to
#: move a stride (the scale comes from the centres' spread), short enough for the odometry's
#: drift to stay a few per cent of it.
OVERLAP_S = 1.5
#: The frames posed in both coordinates must span this long (seconds) or nothing is joined.
MIN_OVERLAP_S = 0.3


@dataclasses.dataclass(frozen=True)
class _Boundary:
    """Where one segment's run of frames ends and another's begins."""

    before: int  # segment of the earlier run
    after: int  # segment of the later run
    last: int  # the earlier run's last frame
    first: int  # the later run's first frame
    after_end: int  # the later run's last frame
    before_start: int  # the earlier run's first frame


def _boundaries(segment: np.ndarray) -> list[_Boundary]:
    """Consecutive runs of posed frames in different segments, lost frames between them skipped."""
    posed = np.flatnonzero(segment >= 0)
    if len(posed) == 0:
        return []
    cuts = np.flatnonzero(np.diff(segment[posed]) != 0)
    starts = np.concatenate([[0], cuts + 1])
    ends = np.concatenate([cuts, [len(posed) - 1]])
    runs = [(int(segment[posed[a]]), int(posed[a]), int(posed[b])) for a, b in zip(starts, ends, strict=True)]
    return [_Boundary(s0, s1, e0, f1, e1, f0) for (s0, f0, e0), (s1, f1, e1) in zip(runs, runs[1:], strict=False)]


def _poses(reg: Registration, frames: np.ndarray) -> Poses:
    """(R_wc, centre) of registered frames, keyed as ``merge`` keys keyframes."""
    return {str(i): (reg.R_cw[i].T, -reg.R_cw[i].T @ reg.t_cw[i]) for i in frames}


def _carried(R_cw: np.ndarray, t_cw: np.ndarray, sim: Similarity) -> tuple[np.ndarray, np.ndarray]:
    """World-to-camera poses (..., 3, 3), (..., 3) in the coordinates ``sim`` takes them to."""
    R_wc = sim.rotations(np.swapaxes(R_cw, -1, -2))
    centre = sim.points(-np.einsum("...ji,...j->...i", R_cw, t_cw))
    new_R_cw = np.swapaxes(R_wc, -1, -2)
    return new_R_cw, -np.einsum("...ij,...j->...i", new_R_cw, centre)


def _moved_view(view: KeyView, sim: Similarity) -> KeyView:
    """A keyframe's pose and points in the coordinates ``sim`` takes them to."""
    R_cw, t_cw = _carried(view.pose.rotation.matrix(), np.asarray(view.pose.translation), sim)
    return dataclasses.replace(view, pose=pycolmap.Rigid3d(pycolmap.Rotation3d(R_cw), t_cw), xyz=sim.points(view.xyz))


def _needed_frames(boundaries: list[_Boundary], fps: float) -> set[int]:
    """The frames either direction of following may read at any boundary."""
    reach = int(round(MAX_SECONDS * fps))
    return {i for b in boundaries for i in range(max(0, b.last - reach), b.first + reach + 1)}


def _followed(frames: dict[int, np.ndarray], b: _Boundary, forward: bool, reg: Registration, views: dict[int, KeyView],
              cameras: list[pycolmap.Camera], segment_of: np.ndarray, fps: float, gyro: TelemetryStream | None,
              no_gyro: str, shutter: RollingShutter | None) -> tuple[Poses, Poses, dict]:
    """One side of ``b`` followed into the other on a copy of ``reg``: the frames posed in both
    coordinates, as (the later segment's poses, the earlier's), and what was done."""
    source, target = (b.before, b.after) if forward else (b.after, b.before)
    edge, step = (b.last, -1) if forward else (b.first, 1)
    anchor = mapped_keyframe(views, segment_of, build_trajectory(reg, fps), edge, step, int(round(LEAD_SECONDS * fps)))
    note: dict = {"direction": "forward" if forward else "backward"}
    reach, overlap = int(round(MAX_SECONDS * fps)), int(round(OVERLAP_S * fps))
    if anchor is None or abs(anchor - edge) > reach - overlap:
        return {}, {}, {**note, "frames": 0, "reason": f"no mapped keyframe within {MAX_SECONDS - OVERLAP_S:g} s of the boundary"}
    if forward:
        order = list(range(anchor, min(b.after_end, b.first + overlap - 1, anchor + reach) + 1))
    else:
        order = list(range(anchor, max(b.before_start, b.last - overlap + 1, anchor - reach) - 1, -1))
    trial = dataclasses.replace(reg, R_cw=reg.R_cw.copy(), t_cw=reg.t_cw.copy(), segment=reg.segment.copy(),
                                solved=reg.solved.copy(), inliers=reg.inliers.copy())
    other = np.zeros(len(reg.solved), bool)
    other[order] = reg.segment[order] != source
    trial.solved[other] = False
    trial.segment[other] = -1
    view = views[anchor]
    turns, gyro_note = gyro_turns(gyro, reg, reg.solved, source, Plan(order, (order[0], order[-1])), fps, no_gyro)
    follow_from(frames, order, view, source, trial, other, cameras[view.model], fps, turns, shutter)
    both = np.flatnonzero(other & trial.solved & reg.solved & (reg.segment == target))
    note = {**note, "from": anchor, "gyro": gyro_note["gyro"], "frames": int(len(both))}
    ours, theirs = _poses(trial, both), _poses(reg, both)
    return (theirs, ours, note) if forward else (ours, theirs, note)


def _joined(frames: dict[int, np.ndarray], b: _Boundary, reg: Registration, views: dict[int, KeyView],
            cameras: list[pycolmap.Camera], segment_of: np.ndarray, fps: float, gyro: TelemetryStream | None,
            no_gyro: str, shutter: RollingShutter | None) -> tuple[pycolmap.Sim3d | None, dict]:
    """The earlier segment's coordinates from the later one's at ``b`` (None where they cannot
    be told), from the frames followed across it both ways, and the record. Both ways are
    pooled: towards a blank wall each may hold only a few frames, and the two together span
    the boundary."""
    later, earlier, notes = {}, {}, []
    for forward in (True, False):
        a, e, note = _followed(frames, b, forward, reg, views, cameras, segment_of, fps, gyro, no_gyro, shutter)
        later.update(a)
        earlier.update(e)
        notes.append(note)
    record = {"segment": b.after, "into": b.before, "followed": notes, "frames_compared": len(later)}
    keys = sorted(later, key=int)
    span_s = (int(keys[-1]) - int(keys[0])) / fps if keys else 0.0
    if span_s < MIN_OVERLAP_S:
        return None, {**record, "reason": f"the frames posed in both models span less than {MIN_OVERLAP_S:g} s"}
    fit = fit_poses(later, earlier)
    if fit is None or not fit[1]:
        return None, {**record, "reason": "the frames posed in both models disagree beyond one similarity"}
    return fit[0], {**record, "scale": round(float(fit[0].scale), 5)}


def join_by_following(video: str | os.PathLike, size: tuple[int, int], reg: Registration, views: dict[int, KeyView],
                      models: list[pycolmap.Reconstruction], cameras: list[pycolmap.Camera], segment_of: np.ndarray,
                      fps: float, gyro: TelemetryStream | None = None, no_gyro: str = NO_GYRO,
                      shutter: RollingShutter | None = None) -> list[dict]:
    """Join, in place, each segment that follows another in time into its coordinates where the
    earlier one can be followed into it (or the later one back into the earlier): ``reg``'s
    poses and segments, ``models`` (transformed, so their points stay with their cameras) and
    ``segment_of``; what was tried at each boundary, for the stage's record."""
    boundaries = _boundaries(np.where(reg.solved, reg.segment, -1))
    if not boundaries:
        return []
    wanted = _needed_frames(boundaries, fps)
    frames: dict[int, np.ndarray] = {}
    for index, _, image in iter_frames(video, size=size):
        if index in wanted:
            frames[index] = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        if index >= max(wanted):
            break
    records = []
    for b in boundaries:
        # Segments renumbered by an earlier join on this pass are read afresh.
        before, after = int(reg.segment[b.last]), int(reg.segment[b.first])
        if before == after:
            continue
        b = dataclasses.replace(b, before=before, after=after)
        sim, record = _joined(frames, b, reg, views, cameras, segment_of, fps, gyro, no_gyro, shutter)
        records.append(record)
        if sim is not None:
            moving, staying = b.after, b.before
            which = reg.segment == moving
            into = Similarity(float(sim.scale), sim.rotation.matrix(), np.asarray(sim.translation))
            reg.R_cw[which], reg.t_cw[which] = _carried(reg.R_cw[which], reg.t_cw[which], into)
            reg.segment[which] = staying
            for k in np.flatnonzero(segment_of == moving):
                models[k].transform(sim)
            for i, view in views.items():
                if segment_of[view.model] == moving:
                    views[i] = _moved_view(view, into)
            segment_of[segment_of == moving] = staying
    return records
