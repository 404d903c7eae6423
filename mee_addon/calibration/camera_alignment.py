"""Camera alignment: SLAM coordinates to the world, and the head pose from the camera's.

The camera lies on four board marks (two on the board's y axis, then two on its x axis).
Their SLAM positions must land on the marks' known world positions under one similarity
transform. With noisy poses there is no exact solution, so it is a robust least-squares
problem over every frame of every placement (Cauchy loss: frames where SLAM jumped, however
far, barely pull it), started from the closed-form fit of the placements' means. The scale comes out metric
because the mark positions are measured; ``h0``, the board's height above the floor, puts
the marks at their height. Assumption, beyond the paper: the camera lies upright on the
board (its image's down axis along gravity); that keeps the coplanar marks from admitting
a mirrored, upside-down fit, and it costs nothing to ask of a user.

The head: during the standing-still segment the head is taken to be level and facing the
T-pose's heading (its global rotation is the rest pose, the identity), which gives the
rotation of ``T_head^cam``; its translation is the rig's camera offset on the head.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from itertools import permutations

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation, Slerp

from ..errors import InputError
from ..rotations import kabsch, rotation_between
from ..similarity import Similarity
from ..tracking.main_segment import main_segment
from .segment_ranges import Segment

#: Camera frames SLAM solved or interpolated (status 2 and 1); 0 is lost.
TRACKED = 1
#: Weight (metres per unit of direction error) of the upright-on-the-board term.
UPRIGHT_WEIGHT_M = 0.05
ROBUST_SCALE_M = 0.02
DOWN_WORLD = np.array([0.0, 0.0, -1.0])


@dataclass(frozen=True)
class CameraTrack:
    time_s: np.ndarray
    R_wc: np.ndarray
    p_wc: np.ndarray
    status: np.ndarray
    K: np.ndarray
    #: The SLAM model each frame's pose is in (-1 where lost): separate models have separate
    #: coordinates, so only one can be aligned by the board placements.
    segment: np.ndarray

    @property
    def tracked(self) -> np.ndarray:
        return self.status >= TRACKED

    def only_model(self, model: int) -> CameraTrack:
        """The same track with the frames of every other model marked lost."""
        status = np.where(self.segment == model, self.status, 0).astype(self.status.dtype)
        return dataclasses.replace(self, status=status)


def load_camera_track(path: str | os.PathLike) -> CameraTrack:
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = [np.asarray(data[key]) for key in ("time_s", "R_wc", "p_wc", "status", "K")]
            segment = np.asarray(data["segment"]) if "segment" in data else np.where(arrays[3] >= TRACKED, 0, -1)
    except (OSError, ValueError, KeyError) as exc:
        raise InputError(path, f"is not a readable camera trajectory ({exc})", "Run the SLAM stage again") from exc
    track = CameraTrack(*arrays, segment=segment)
    n = len(track.time_s)
    if track.R_wc.shape != (n, 3, 3) or track.p_wc.shape != (n, 3) or track.status.shape != (n,) or track.segment.shape != (n,):
        raise InputError(path, "has arrays of mismatched shapes", "Run the SLAM stage again")
    if not track.tracked.any():
        raise InputError(path, "has no tracked frame", "Run the SLAM stage again on a video with texture in view")
    return track


def placement_model(track: CameraTrack, segments: list[Segment]) -> int:
    """The SLAM model that holds most of the placements' tracked frames: the one the board aligns."""
    inside = np.zeros(len(track.time_s), dtype=bool)
    for segment in segments:
        inside |= segment.contains(track.time_s)
    model = main_segment(track.segment[inside & track.tracked])
    if model is None:
        raise InputError("camera.npz", "has no tracked frame during the camera placements",
                         "Run SLAM again, or set the placements with --segment mark_N=START:END")
    return model


#: GRAV levels the alignment only where it disagrees by less than this (degrees): more means
#: its axes or the placements are wrong, which a finding says instead. A misread GRAV axis is
#: off by tens of degrees, while four marks in a room with little texture, each placed to
#: 1-5 cm over 30 cm, left the alignment tilted by up to 4 degrees: 3 refused the very
#: correction those takes needed.
GRAV_LEVEL_MAX_DEG = 10.0


def level_with_gravity(world_from_slam: Similarity, R_slam: np.ndarray, grav_cv: np.ndarray,
                       pivot: np.ndarray) -> tuple[Similarity, float]:
    """The alignment tilted about ``pivot`` so that the camera's own gravity sensor points
    straight down, and by how much it was off (degrees).

    Four marks a few tens of centimetres apart fix the alignment's tilt only to a few tenths
    of a degree, which a long walk turns into centimetres; GRAV (``grav_cv``, the camera's
    gravity direction in OpenCV camera axes at the frames of ``R_slam``) averages thousands
    of readings. Only the tilt changes: gravity says nothing about the heading. GoPro does not
    document GRAV's sign, so it is taken as the data says. Beyond GRAV_LEVEL_MAX_DEG the
    alignment is returned as it was.
    """
    down = np.einsum("tij,tj->ti", world_from_slam.rotations(R_slam), grav_cv).mean(axis=0)
    down = down / np.linalg.norm(down) * (1.0 if down[2] <= 0 else -1.0)
    tilt = float(np.degrees(np.arccos(np.clip(-down[2], -1.0, 1.0))))
    if tilt > GRAV_LEVEL_MAX_DEG:
        return world_from_slam, tilt
    level = rotation_between(down, np.array([0.0, 0.0, -1.0]))
    return Similarity(world_from_slam.scale, level @ world_from_slam.R, level @ (world_from_slam.t - pivot) + pivot), tilt


@dataclass(frozen=True)
class Placement:
    """The tracked frames of one camera placement."""

    p_wc: np.ndarray  # (n, 3) SLAM coordinates
    R_wc: np.ndarray  # (n, 3, 3)


#: Placements with tracked frames the alignment needs: any three of the four marks are off one
#: line, so three still fix the similarity, less surely; a SLAM gap on one mark need not stop it.
MIN_PLACEMENTS = 3


def placements(track: CameraTrack, segments: list[Segment]) -> list[Placement | None]:
    """Each placement's tracked frames, None for one with fewer than three; an error naming
    every such placement, so one run says all there is to set, when fewer than
    MIN_PLACEMENTS are left."""
    found: list[Placement | None] = []
    for segment in segments:
        chosen = segment.contains(track.time_s, 0.2) & track.tracked
        found.append(Placement(track.p_wc[chosen], track.R_wc[chosen]) if chosen.sum() >= 3 else None)
    if sum(place is not None for place in found) < MIN_PLACEMENTS:
        lost = [n for n, place in enumerate(found, start=1) if place is None]
        spans = ", ".join(f"{n} ({segments[n - 1].start:.2f}-{segments[n - 1].end:.2f} s)" for n in lost)
        fixes = " and ".join(f"--segment mark_{n}=START:END" for n in lost)
        raise InputError("camera.npz", f"has no tracked frame in camera placement{'s' if len(lost) > 1 else ''} {spans}",
                         f"Set {'them' if len(lost) > 1 else 'it'} with {fixes}, or run SLAM again")
    return found


def mark_targets(marks_m: np.ndarray, board_height_m: float, camera_above_mark_m: float) -> np.ndarray:
    """World positions of the camera centre on each mark: the world origin is on the floor
    below the board's origin, whose axes are the world's."""
    return np.asarray(marks_m, dtype=np.float64) + [0.0, 0.0, board_height_m + camera_above_mark_m]


def closed_form(source: np.ndarray, target: np.ndarray) -> Similarity:
    """Least-squares similarity of paired points (Umeyama), exact only without noise."""
    src_c, dst_c = source - source.mean(0), target - target.mean(0)
    R = kabsch(src_c, dst_c)
    scale = float(np.sum(dst_c * (src_c @ R.T)) / np.sum(src_c**2))
    return Similarity(scale, R, target.mean(0) - scale * source.mean(0) @ R.T)


def _upright_error(R: np.ndarray, downs: np.ndarray) -> np.ndarray:
    return (downs @ R.T - DOWN_WORLD).ravel()


def fit_similarity(places: list[Placement], targets: np.ndarray) -> tuple[Similarity, np.ndarray]:
    """The robust fit, and each placement's median distance from its mark (metres)."""
    means = np.array([p.p_wc.mean(0) for p in places])
    start = closed_form(means, targets)
    points = np.concatenate([p.p_wc for p in places])
    goals = np.concatenate([np.broadcast_to(t, p.p_wc.shape) for p, t in zip(places, targets, strict=True)])
    downs = np.concatenate([p.R_wc[:, :, 1] for p in places])

    def residuals(x: np.ndarray) -> np.ndarray:
        R = Rotation.from_rotvec(x[:3]).as_matrix()
        moved = np.exp(x[3]) * points @ R.T + x[4:]
        return np.concatenate([(moved - goals).ravel(), UPRIGHT_WEIGHT_M * _upright_error(R, downs)])

    x0 = np.concatenate([Rotation.from_matrix(start.R).as_rotvec(), [np.log(start.scale)], start.t])
    solution = least_squares(residuals, x0, loss="cauchy", f_scale=ROBUST_SCALE_M)
    x = solution.x
    fit = Similarity(float(np.exp(x[3])), Rotation.from_rotvec(x[:3]).as_matrix(), x[4:].copy())
    errors = np.array([np.median(np.linalg.norm(fit.points(p.p_wc) - t, axis=1)) for p, t in zip(places, targets, strict=True)])
    return fit, errors


def placement_order(places: list[Placement], targets: np.ndarray) -> tuple[tuple[int, ...], float, float]:
    """Which mark each placement was on, by the order that fits best; with the costs of the
    best order and of the protocol's own (mean squared metres)."""
    means = np.array([p.p_wc.mean(0) for p in places])
    downs = np.array([p.R_wc[:, :, 1].mean(0) for p in places])

    def cost(order: tuple[int, ...]) -> float:
        goal = targets[list(order)]
        fit = closed_form(means, goal)
        error = np.sum((fit.points(means) - goal) ** 2) + UPRIGHT_WEIGHT_M**2 * np.sum(_upright_error(fit.R, downs) ** 2)
        return float(error / len(order))

    costs = {order: cost(order) for order in permutations(range(len(places)))}
    best = min(costs, key=costs.get)
    return best, costs[best], costs[tuple(range(len(places)))]


def track_at(track: CameraTrack, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Camera poses at ``times`` from the tracked frames: slerp and linear, ends held."""
    keep = track.tracked
    t = track.time_s[keep]
    clamped = np.clip(times, t[0], t[-1])
    if len(t) == 1:
        return np.repeat(track.R_wc[keep], len(times), 0), np.repeat(track.p_wc[keep], len(times), 0)
    R = Slerp(t, Rotation.from_matrix(track.R_wc[keep]))(clamped).as_matrix()
    p = np.stack([np.interp(clamped, t, column) for column in track.p_wc[keep].T], axis=1)
    return R, p


def head_in_camera_rotation(R_wc_world_still: np.ndarray) -> np.ndarray:
    """``R_head_cam`` from the camera's world rotations while the head is level and faces the
    T-pose's heading (head rotation = identity), averaged over the segment."""
    return Rotation.from_matrix(R_wc_world_still).mean().as_matrix()


def head_poses(R_wc: np.ndarray, p_wc: np.ndarray, R_head_cam: np.ndarray,
               camera_in_head_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World head rotations and positions from world camera poses and ``T_head^cam``."""
    R_wh = R_wc @ R_head_cam.T
    return R_wh, p_wc - R_wh @ np.asarray(camera_in_head_m)
