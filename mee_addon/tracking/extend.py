"""Frames past the ends of the map, posed by visual odometry from the nearest mapped keyframe.

COLMAP leaves a keyframe out when it sees too few of the map's points: the head walks up to
a painted wall, or looks at a close stretch of repeated tiles. The registration only follows
the mapped keyframes' points, so every frame after the last such keyframe was lost. Five of
the eight synthetic takes of docs/camera-tracking.md lost the end of their performance so
(a sixth of it to two thirds), where calibration's carry on the gyro and the last step was
then 0.1-1.3 m off: a walk turning left into a painted wall scored 32.9 cm for that.

Here the points are followed on, frame by frame, from the mapped keyframe before a lost span
(and, for what is still lost, backwards from the one after it): the map points they carry
pose each frame by PnP, and corners found on the way are triangulated once two posed frames
see them from directions ``MIN_PARALLAX_DEG`` apart, so the track goes on where the map has
no points left. Drift grows with every frame, so a span is followed for at most
``MAX_SECONDS`` and stops at the first frame that cannot be placed.

PnP's rotation drifts most (5.4° in 1.5 s on a street walk turning into a wall). Where the
video carries the camera's gyro and it turns with the picture beside the span (its lag and
bias fitted against the mapped frames there, ``camera_gyro.fit_gyro``), the gyro carries the
last mapped frame's rotation on, each followed frame's rotation is kept within
``GYRO_REACH_DEG`` of it and its position solved for that rotation (``gyro_pose``); a frame
with too few points for PnP then still gets a position from the gyro's rotation.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np
import pycolmap
from scipy.spatial.transform import Rotation

from ..camera_gyro import MAX_LAG_S, GyroPath, fit_gyro, gyro_covers
from ..capture.frame_telemetry import camera_imu
from ..capture.video import TelemetryStream, iter_frames
from ..rotations import matrix_angle
from .gyro_pose import solve_translation
from .keyframes import corner_spacing, detect_corners, track
from .register import MAX_ERROR_PX, MIN_INLIERS, KeyView, Registration, solve_pnp
from .rolling_shutter import RollingShutter, unrolled
from .trajectory import LOST, Trajectory, build_trajectory, runs

#: Longest stretch (seconds) followed past a map's end: beyond it the drift of chained
#: frame-to-frame poses is no better than the guess that fills a lost span.
MAX_SECONDS = 4.0
#: How far before a lost span (seconds) the following starts, on frames already posed: the map
#: has few points left where it ends (29 and 71 on two room takes), so the corners found on
#: the way in, triangulated from those posed frames, are what carries the track on.
LEAD_SECONDS = 1.0
#: Two views of a new corner this far apart in direction fix its depth well enough. At 2°
#: the street walks' followed heads drifted 0.4-0.9 m in 1.5 s (scale drifts with the depths).
MIN_PARALLAX_DEG = 4.0
#: A corner followed forward and back that lands further than this from where it started is dropped.
MAX_ROUND_TRIP_PX = 0.5
#: Fewer live points than this and new corners are looked for.
REFILL_BELOW = 200
#: The gyro turns followed frames on only where, beside the span, it agrees with the mapped
#: frames' rotations to this (median over half-second stretches, its bias removed). A picture
#: stabilised in the camera turns less than the camera does, and a gyro read in the wrong axes
#: disagrees by far more; there PnP poses the frames, as without a gyro.
MAX_GYRO_DISAGREEMENT_DEG = 1.0
#: How far (degrees) a followed frame's rotation may stray from the gyro's, carried on from the
#: last mapped frame. PnP alone drifted 5.4° in 1.5 s on a street walk; the gyro over the same
#: stretch drifts a few tenths, and replacing PnP's rotation outright cost the clean walk's
#: frames 2 cm, so PnP keeps what it finds within this of the gyro.
GYRO_REACH_DEG = 0.5


@dataclass
class _Points:
    """Points followed by KLT: where they are now (OpenCV pixels), their world position where
    known (NaN otherwise), and, for the unknown ones, the first view of them."""

    xy: np.ndarray  # (N, 2)
    xyz: np.ndarray  # (N, 3)
    first_ray: np.ndarray  # (N, 3) unit direction in the world of the first view
    first_centre: np.ndarray  # (N, 3) camera centre of the first view

    def keep(self, mask: np.ndarray) -> None:
        self.xy, self.xyz = self.xy[mask], self.xyz[mask]
        self.first_ray, self.first_centre = self.first_ray[mask], self.first_centre[mask]

    def add(self, xy: np.ndarray, rays: np.ndarray, centre: np.ndarray) -> None:
        self.xy = np.concatenate([self.xy, xy])
        self.xyz = np.concatenate([self.xyz, np.full((len(xy), 3), np.nan)])
        self.first_ray = np.concatenate([self.first_ray, rays])
        self.first_centre = np.concatenate([self.first_centre, np.broadcast_to(centre, (len(xy), 3))])


def _world_rays(camera: pycolmap.Camera, xy: np.ndarray, R_cw: np.ndarray) -> np.ndarray:
    """Unit world directions of the rays through OpenCV pixels ``xy`` of a camera turned ``R_cw``."""
    normalised = camera.cam_from_img(xy + 0.5)
    rays = np.concatenate([normalised, np.ones((len(xy), 1))], axis=1) @ R_cw
    return rays / np.linalg.norm(rays, axis=1, keepdims=True)


def _triangulate(first_ray: np.ndarray, first_centre: np.ndarray, rays: np.ndarray, centre: np.ndarray,
                 max_miss_rad: float) -> np.ndarray:
    """World positions of points first seen along ``first_ray`` from ``first_centre`` and now
    along ``rays`` from ``centre``: the
    midpoint of the rays' closest approach; NaN where the two views are too close in
    direction, the point would lie behind either camera, or the rays pass further apart than
    ``max_miss_rad`` seen from the first view (the current one is checked in pixels after)."""
    out = np.full((len(rays), 3), np.nan)
    a, b = first_ray, rays
    cos = np.clip(np.sum(a * b, axis=1), -1.0, 1.0)
    wide = np.degrees(np.arccos(cos)) >= MIN_PARALLAX_DEG
    d = centre - first_centre
    denom = 1.0 - cos ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (np.sum(a * d, axis=1) - cos * np.sum(b * d, axis=1)) / denom  # along the first ray
        u = (cos * np.sum(a * d, axis=1) - np.sum(b * d, axis=1)) / denom  # along the second
    near = first_centre + s[:, None] * a
    miss = np.linalg.norm(near - (centre + u[:, None] * b), axis=1)
    good = wide & (s > 0) & (u > 0)
    good[good] &= miss[good] / s[good] < 2.0 * max_miss_rad
    out[good] = 0.5 * (near[good] + centre + u[good, None] * b[good])
    return out


def _reprojection_px(camera: pycolmap.Camera, R_cw: np.ndarray, t_cw: np.ndarray, xyz: np.ndarray, xy: np.ndarray) -> np.ndarray:
    cam = xyz @ R_cw.T + t_cw
    return np.linalg.norm(camera.img_from_cam(cam) - (xy + 0.5), axis=1)


def _refill(points: _Points, gray: np.ndarray, camera: pycolmap.Camera, R_cw: np.ndarray, centre: np.ndarray,
            seen: Callable[[np.ndarray], np.ndarray]) -> None:
    """New corners away from the live points, to be triangulated later; ``seen`` moves them to
    where a global shutter would have seen them."""
    mask = np.full(gray.shape, 255, np.uint8)
    radius = corner_spacing(gray)
    for x, y in points.xy.astype(int):
        mask[max(0, y - radius):y + radius + 1, max(0, x - radius):x + radius + 1] = 0
    corners = detect_corners(gray, mask).reshape(-1, 2).astype(np.float64)
    if len(corners):
        points.add(corners, _world_rays(camera, seen(corners), R_cw), centre)


def _followed(prev: np.ndarray, cur: np.ndarray, points: _Points) -> np.ndarray:
    """Move ``points`` on to ``cur`` by KLT; which of them came back to where they were when
    followed back (a corner that slid along an edge or onto a look-alike tile does not)."""
    start = points.xy.astype(np.float32).reshape(-1, 1, 2)
    moved, ok = track(prev, cur, start)
    back, ok_back = track(cur, prev, moved)
    points.xy = moved.reshape(-1, 2).astype(np.float64)
    return ok & ok_back & (np.linalg.norm((back - start).reshape(-1, 2), axis=1) < MAX_ROUND_TRIP_PX)


@dataclass(frozen=True)
class _GyroTurns:
    """The camera's gyro carrying the rotation on from the last mapped frame: integrated once
    over the plan's frames, its lag and bias fitted beside the span."""

    path: GyroPath

    def turned(self, R_cw: np.ndarray, from_s: float, to_s: float) -> np.ndarray:
        """The cam_from_world rotation at ``to_s`` of a camera turned ``R_cw`` at ``from_s``."""
        return self.path.between(np.array([from_s]), np.array([to_s]))[0].T @ R_cw


def _within(R_cw: np.ndarray, expected: np.ndarray, reach_deg: float) -> np.ndarray:
    """``R_cw`` brought to ``reach_deg`` of ``expected`` (where it is further) along the shortest turn between them."""
    turn = Rotation.from_matrix(R_cw @ expected.T).as_rotvec()
    angle = np.degrees(np.linalg.norm(turn))
    if angle <= reach_deg:
        return R_cw
    return Rotation.from_rotvec(turn * reach_deg / angle).as_matrix() @ expected


def _pose(xy: np.ndarray, xyz: np.ndarray, camera: pycolmap.Camera, expected: np.ndarray | None,
          seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(R_cw, t_cw, inliers among the points) of one followed frame seeing the world points
    ``xyz`` at OpenCV pixels ``xy``, by PnP. Where the gyro
    says what the rotation should be (``expected``), PnP's is kept within GYRO_REACH_DEG of it and
    the position solved for that rotation; where PnP finds too few inliers, the gyro's rotation
    and the position alone (three unknowns need fewer points). None where too few points fit."""
    found = solve_pnp(xy + 0.5, xyz, camera, MIN_INLIERS)
    pnp = None if found is None else (found[0].rotation.matrix(), np.asarray(found[0].translation), found[1])
    if expected is None:
        return pnp
    if pnp is not None:
        turn_deg = np.degrees(matrix_angle(pnp[0], expected))
        if turn_deg <= GYRO_REACH_DEG:
            return pnp
    tries = [expected] if pnp is None else [_within(pnp[0], expected, GYRO_REACH_DEG), expected]
    for R in tries:
        moved = solve_translation(xy + 0.5, xyz, camera, R, seed)
        if moved is not None:
            return R, *moved
    return pnp  # no position fits near the gyro's rotation: PnP's own pose rather than a lost frame


def follow_from(frames: dict[int, np.ndarray], order: list[int], view: KeyView, segment: int, reg: Registration,
                lost: np.ndarray, camera: pycolmap.Camera, fps: float, turns: _GyroTurns | None,
                shutter: RollingShutter | None) -> None:
    """Pose the ``lost`` frames of ``order`` (video indices from the mapped keyframe ``order[0]``
    outwards) in ``reg``, as ``segment``, until a frame cannot be posed. Frames that are neither
    posed nor lost (left to interpolation: between two strides of a 60 fps take's registration, or
    a short gap) are posed to triangulate from, and left to the interpolation. With ``turns``
    each frame's rotation stays near the last mapped frame's turned on by the gyro (``_pose``).
    ``shutter`` is undone in what is solved; KLT follows the image."""

    def seen_at(index: int) -> Callable[[np.ndarray], np.ndarray]:  # OpenCV pixels, as ``_Points`` holds them
        return lambda xy: unrolled(shutter, xy + 0.5, camera, index) - 0.5

    points = _Points(view.xy - 0.5, view.xyz.copy(), np.zeros((len(view.xy), 3)), np.zeros((len(view.xy), 3)))
    R_cw, t_cw = view.pose.rotation.matrix(), np.asarray(view.pose.translation)
    mapped_R_cw, mapped_s = R_cw, order[0] / fps  # the last frame the map posed: the gyro carries on from it
    _refill(points, frames[order[0]], camera, R_cw, -R_cw.T @ t_cw, seen_at(order[0]))
    for prev, index in zip(order, order[1:], strict=False):
        points.keep(_followed(frames[prev], frames[index], points))
        seen = seen_at(index)
        xy = seen(points.xy)
        known = np.isfinite(points.xyz[:, 0])
        if reg.solved[index]:
            if reg.segment[index] != segment:
                return  # the other side's track, in another model's coordinates
            R_cw, t_cw = reg.R_cw[index], reg.t_cw[index]
            mapped_R_cw, mapped_s = R_cw, index / fps
        else:
            expected = None if turns is None else turns.turned(mapped_R_cw, mapped_s, index / fps)
            found = _pose(xy[known], points.xyz[known], camera, expected, seed=index)
            if found is None:
                if lost[index]:
                    return
                continue  # a frame left to interpolation: no loss, and nothing to triangulate from
            R_cw, t_cw, inliers = found
            if lost[index]:
                reg.R_cw[index], reg.t_cw[index] = R_cw, t_cw
                reg.segment[index], reg.solved[index], reg.inliers[index] = segment, True, int(inliers.sum())
            outlier = np.zeros(len(points.xy), bool)
            outlier[np.flatnonzero(known)[~inliers]] = True
            points.keep(~outlier)
            xy = xy[~outlier]
            known = np.isfinite(points.xyz[:, 0])
        centre = -R_cw.T @ t_cw
        unknown = np.flatnonzero(~known)
        if len(unknown):
            rays = _world_rays(camera, xy[unknown], R_cw)
            found_xyz = _triangulate(points.first_ray[unknown], points.first_centre[unknown], rays, centre,
                                     MAX_ERROR_PX / camera.mean_focal_length())
            fits = np.isfinite(found_xyz[:, 0])
            fits[fits] = _reprojection_px(camera, R_cw, t_cw, found_xyz[fits], xy[unknown][fits]) < MAX_ERROR_PX
            points.xyz[unknown[fits]] = found_xyz[fits]
        if len(points.xy) < REFILL_BELOW:
            _refill(points, frames[index], camera, R_cw, centre, seen)


def mapped_keyframe(views: dict[int, KeyView], segment_of: np.ndarray, traj: Trajectory, edge: int, step: int,
                    lead: int) -> int | None:
    """The mapped keyframe to follow a lost span from: within the unbroken run of posed frames
    of one segment that ends at ``edge`` (``step`` -1: the run lies before it), the nearest
    ``lead`` frames or more from it, else the farthest there is; None where that run holds none."""
    segment, k = traj.segment[edge], edge
    while 0 <= k + step < len(traj.segment) and traj.segment[k + step] == segment:
        k += step
    near, far = sorted((edge, k))
    inside = [i for i, view in views.items() if near <= i <= far and segment_of[view.model] == segment]
    if not inside:
        return None
    distant = [i for i in inside if abs(i - edge) >= lead]
    return min(distant, key=lambda i: abs(i - edge)) if distant else max(inside, key=lambda i: abs(i - edge))


@dataclass(frozen=True)
class Plan:
    """One direction of following into one lost span: frames from the anchor keyframe outwards."""

    order: list[int]
    span: tuple[int, int]

    @property
    def needs_up_to(self) -> int:
        return max(self.order[0], self.order[-1])


def _plans(views: dict[int, KeyView], segment_of: np.ndarray, traj: Trajectory, fps: float) -> list[Plan]:
    """Forward into each lost span from before it, then backward from after it, at most
    MAX_SECONDS into it each way; forward only to the span's middle where a keyframe after it
    can follow the rest, so neither side drifts further than it must (a 2 s gap in a street
    walk: 6.6 cm at the far end followed from one side)."""
    reach, lead = int(round(MAX_SECONDS * fps)), int(round(LEAD_SECONDS * fps))
    plans = []
    for first, last in traj.spans(LOST):
        before = mapped_keyframe(views, segment_of, traj, first - 1, -1, lead) if first > 0 else None
        after = mapped_keyframe(views, segment_of, traj, last + 1, 1, lead) if last < len(traj.status) - 1 else None
        if before is not None:
            end = min(last, first + reach - 1, (first + last) // 2 if after is not None else last)
            plans.append(Plan(list(range(before, end + 1)), (first, last)))
        if after is not None:
            plans.append(Plan(list(range(after, max(first, last - reach + 1) - 1, -1)), (first, last)))
    return sorted(plans, key=lambda plan: plan.needs_up_to)


NO_GYRO = "the video has no camera gyro (or none in known axes)"
STABILISED = ("the picture was stabilised in the camera, so it does not turn as the camera does (the gyro "
              "measures the camera)")


def gyro_to_follow(streams: dict[str, TelemetryStream], stabilised: bool | None) -> tuple[TelemetryStream | None, str | None]:
    """The video's gyro for following, or None and why not. A picture the camera stabilised
    (HyperSmooth) turns less than the camera its gyro measures; where the file does not say,
    the disagreement check beside each span (``MAX_GYRO_DISAGREEMENT_DEG``) is what refuses it."""
    gyro = camera_imu(streams, "GYRO")
    if gyro is None:
        return None, NO_GYRO
    if stabilised:
        return None, STABILISED
    return gyro, None


def gyro_turns(gyro: TelemetryStream | None, reg: Registration, mapped: np.ndarray, segment: int, plan: Plan,
               fps: float, no_gyro: str = NO_GYRO) -> tuple[_GyroTurns | None, dict]:
    """The gyro for one plan, its lag and bias fitted against the segment's ``mapped`` frames
    (posed before any following, so no followed frame judges the gyro) around the anchor, or
    None where it cannot be trusted there; and what was decided, for the record."""
    anchor_s = plan.order[0] / fps
    note: dict = {"span": list(plan.span), "from": plan.order[0], "gyro": False}
    if gyro is None:
        return None, {**note, "reason": no_gyro}
    if not gyro_covers(gyro, min(plan.order) / fps - MAX_LAG_S, max(plan.order) / fps + MAX_LAG_S):
        return None, {**note, "reason": "the camera gyro has no readings (or unreadable ones) here"}
    posed = np.flatnonzero(mapped & (reg.segment == segment))
    times, R_wc = posed / fps, np.transpose(reg.R_cw[posed], (0, 2, 1))
    fit = fit_gyro(gyro, times, R_wc, anchor_s)
    if fit is None:
        return None, {**note, "reason": "too few posed frames beside the span, or no gyro readings there, to check "
                                        "the gyro against"}
    off = fit.disagreement_deg
    note = {**note, "gyro_disagreement_deg": round(off, 3), "gyro_lag_ms": round(1000 * fit.lag_s, 1),
            "gyro_bias_deg_s": np.round(np.degrees(fit.bias), 3).tolist()}
    if off > MAX_GYRO_DISAGREEMENT_DEG:
        return None, {**note, "reason": f"the gyro and the mapped frames beside the span turn {off:.2f}° apart in half "
                                        "a second (a picture stabilised in the camera, or a map already off there)"}
    return _GyroTurns(fit.path(gyro, min(plan.order) / fps, max(plan.order) / fps)), {**note, "gyro": True}


def extend_past_map(video: str | os.PathLike, size: tuple[int, int], reg: Registration, views: dict[int, KeyView],
                    cameras: list[pycolmap.Camera], segment_of: np.ndarray, fps: float,
                    gyro: TelemetryStream | None = None, no_gyro: str = NO_GYRO,
                    shutter: RollingShutter | None = None) -> tuple[list[tuple[int, int]], list[dict]]:
    """Pose, in ``reg`` (its segments already merged: ``segment_of`` maps each model to its
    segment), the frames of each lost span that the mapped keyframes on either side can be
    followed into; the runs of frames posed so, and per direction followed whether the camera's
    ``gyro`` (camera axes, on the video's clock) turned the frames on, and why not (``no_gyro``:
    why there is none). ``shutter`` is undone in each frame's keypoints (``register_frames``).

    The video is decoded once, and each plan runs as soon as its last frame is in, so only the
    frames of the plans still to run are held (five seconds of frames a direction). Where the
    forward and the backward following meet inside a span, the poses are each side's own."""
    traj = build_trajectory(reg, fps)
    lost = traj.status == LOST
    plans = _plans(views, segment_of, traj, fps)
    if not plans:
        return [], []
    wanted = {index for plan in plans for index in plan.order}
    before_solved = reg.solved.copy()
    frames: dict[int, np.ndarray] = {}
    notes = []
    for index, _, image in iter_frames(video, size=size):
        if index in wanted:
            frames[index] = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        while plans and plans[0].needs_up_to == index:
            plan = plans.pop(0)
            still = [i for i in range(plan.span[0], plan.span[1] + 1) if lost[i] and not reg.solved[i]]
            if still:
                backward = plan.order[0] > plan.span[1]  # only as far as the forward one left off
                order = [i for i in plan.order if i >= still[0]] if backward else plan.order
                view = views[plan.order[0]]
                segment = int(segment_of[view.model])
                turns, note = gyro_turns(gyro, reg, before_solved, segment, plan, fps, no_gyro)
                notes.append(note)
                follow_from(frames, order, view, segment, reg, lost, cameras[view.model], fps, turns, shutter)
            needed = min((min(p.order) for p in plans), default=index + 1)
            frames = {i: frame for i, frame in frames.items() if i >= needed}
        if not plans:
            break
    return runs(reg.solved & ~before_solved), notes
