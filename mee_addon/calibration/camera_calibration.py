"""The head camera tied to the world: the SLAM track aligned by the board placements
(``camera_alignment``), levelled by the camera's own gravity sensor where it has one, and
turned into the head's pose at every frame of the video. GRAV is read in the convention
``grav_axes`` found against the camera's accelerometer, where the video has one.

Needs the SLAM stage's ``camera.npz`` and all four placements and the stillness; without
them the result says why it was skipped, so the watches' calibration still stands alone.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..artefacts import Finding
from ..capture.frame_telemetry import FrameTelemetry
from ..capture.stabilisation import default_axes
from ..protocol import ABOVE_MARK_M, BOARD, CAMERA_IN_HEAD, MARKS
from ..take import Board, CameraRig
from . import camera_alignment as align
from . import checks
from .camera_path import with_accelerometer
from .camera_turns import gyro_turned
from .grav_axes import GravAxes
from .lost_ends import carry_lost_end
from .model_bridge import join_models
from .segment_ranges import Segment
from .track_jumps import made_by_jumps, settle_jumps, split_at_jumps


@dataclass(frozen=True)
class AlignmentPlot:
    """What ``plots.plot_alignment`` draws: each placement's camera centres before and after."""

    slam_points: list[np.ndarray]
    world_points: list[np.ndarray]
    targets: np.ndarray  # (4, 3) the marks' camera centres, world
    order: list[int]  # the mark (1-4) each placement was fitted to
    numbers: list[int]  # each placement's number in the protocol (1-4): one SLAM lost is left out


@dataclass(frozen=True)
class CameraResult:
    summary: dict  # calibration.json's ``camera``: the alignment, or why it was skipped
    findings: list[Finding] = field(default_factory=list)
    head_rot: np.ndarray | None = None  # (T, 3, 3) world head rotation at the video's frames
    head_pos: np.ndarray | None = None  # (T, 3)
    plot: AlignmentPlot | None = None

    @property
    def aligned(self) -> bool:
        return self.head_rot is not None


def camera_gravity(telemetry: FrameTelemetry, axes: GravAxes | None, camera_npz: Path) -> np.ndarray | None:
    """The camera's gravity direction per frame in OpenCV camera axes, or None where the video
    carries no GRAV: down by the convention read off ACCL (``axes``), else in the axes the SLAM
    stage read CORI and IORI in, which the checks then take either way up as the data says."""
    if telemetry.grav is None:
        return None
    if axes is not None:
        return axes.down(telemetry.grav)
    with np.load(camera_npz) as camera:
        quaternion_axes = camera["telemetry_axes"] if "telemetry_axes" in camera.files else default_axes()
    return telemetry.grav @ quaternion_axes.T


def calibrate_camera(camera_npz: Path | None, video: Path, segments: dict[str, Segment], times: np.ndarray, fps: float,
                     performance_start: int, board: Board | None, rig: CameraRig, telemetry: FrameTelemetry,
                     axes: GravAxes | None, stabilised: bool | None) -> CameraResult:
    """The alignment and head poses at the video's frame ``times``. ``board`` None is the
    protocol's board; the rig's unmeasured values are the protocol's defaults; ``telemetry``
    is the video's, with GRAV's convention ``axes`` where it could be read; ``stabilised``
    whether the file says the camera stabilised the picture (import.json)."""
    if camera_npz is None:
        return CameraResult({"skipped": "no camera.npz yet (the SLAM stage has not run): calibrated.npz has no "
                                        "head_rot/head_pos; run calibrate again after SLAM"})
    missing = [name for name in (*MARKS, "still") if name not in segments]
    if missing:
        error = checks.missing_segment(video.name, missing[0], "in the video between the T-pose and the swing")
        return CameraResult({"skipped": f"segments {missing} not found"},
                            [Finding("missing_segment", "error", f"{error}; camera alignment was skipped")])
    board = board or BOARD
    above = ABOVE_MARK_M if rig.camera_above_mark_m is None else rig.camera_above_mark_m
    camera_in_head = CAMERA_IN_HEAD if rig.camera_in_head_m is None else rig.camera_in_head_m
    targets = align.mark_targets(board.camera_marks_m, board.height_m, above)
    marks = [segments[name] for name in MARKS]
    every_model = align.load_camera_track(camera_npz)
    model = align.placement_model(every_model, marks)
    found = align.placements(every_model.only_model(model), marks)
    present = tuple(mark for mark, place in enumerate(found) if place is not None)
    places = [place for place in found if place is not None]
    order, best_cost, protocol_cost = align.placement_order(places, targets[list(present)])
    order = tuple(present[k] for k in order)
    findings = checks.placement_order(order, present, best_cost, protocol_cost)
    used = order if findings else present
    findings += checks.untracked_placements([mark for mark in range(len(MARKS)) if mark not in present])
    world_from_slam, errors = align.fit_similarity(places, targets[list(used)])
    plot = AlignmentPlot([p.p_wc for p in places], [world_from_slam.points(p.p_wc) for p in places], targets,
                         [mark + 1 for mark in used], [mark + 1 for mark in present])
    on_board = np.any([mark.contains(every_model.time_s) for mark in marks], axis=0)
    every_model, jumps = split_at_jumps(every_model, model, world_from_slam.scale, on_board)
    track, bridges = join_models(every_model, model, telemetry.gyro, world_from_slam.scale)
    track, jumps = settle_jumps(track, model, jumps, bridges)
    track = track.only_model(model)
    jump_records = [jump.to_json() for jump in jumps]
    findings += checks.track_jumps(jump_records)
    # A part split off at a jump is reported with its jump; the bridges left are COLMAP's restarts.
    split_off = made_by_jumps(jumps)
    bridges = [bridge.to_json() for bridge in bridges if bridge.model not in split_off]
    performance = times >= performance_start / fps
    findings += checks.camera_coverage(np.interp(times[performance], track.time_s, track.tracked.astype(float)) > 0.5)
    findings += checks.joined_models(bridges)
    R_slam, p_slam, carried = carry_lost_end(track, times, *align.track_at(track, times), telemetry.gyro,
                                             world_from_slam.R.T @ [0.0, 0.0, 1.0], world_from_slam.scale)
    findings += checks.lost_end_carried(carried, float(times[-1]))
    tracked = np.interp(times, track.time_s, track.tracked.astype(float)) > 0.5
    R_slam, gyro_turns = gyro_turned(times, R_slam, tracked, telemetry.gyro)
    grav = camera_gravity(telemetry, axes, camera_npz)
    in_still = segments["still"].contains(times, 0.5)
    levelled = None
    if grav is not None and (in_still & tracked).any():
        still = in_still & tracked
        world_from_slam, tilt = align.level_with_gravity(world_from_slam, R_slam[still], grav[still], targets.mean(axis=0))
        levelled = {"tilt_deg": round(tilt, 3), "applied": tilt <= align.GRAV_LEVEL_MAX_DEG}
    R_wc, p_wc = world_from_slam.rotations(R_slam), world_from_slam.points(p_slam)
    p_wc, accelerometer = with_accelerometer(p_wc, R_wc, telemetry.accl, times, stabilised)
    R_head_cam = align.head_in_camera_rotation(R_wc[in_still])
    camera_in_head = np.asarray(camera_in_head, dtype=np.float64)
    head_rot, head_pos = align.head_poses(R_wc, p_wc, R_head_cam, camera_in_head)
    summary = {"source": "camera.npz", "slam_model": model, "world_from_slam": world_from_slam.to_json(), "h0_m": board.height_m,
               "placement_order": [mark + 1 for mark in used], "placement_errors_cm": (100 * errors).round(2).tolist(),
               "T_head_cam": {"R": R_head_cam.tolist(), "t": camera_in_head.tolist()}, "other_models": bridges,
               "lost_end_carried": carried, "jumps": jump_records, "accelerometer": accelerometer,
               "gyro_turns": gyro_turns}
    if grav is not None and tracked.any():
        summary["vertical_vs_grav"], grav_findings = checks.vertical_against_gravity(R_wc, grav, tracked)
        summary["vertical_vs_grav"]["levelled_by_grav"] = levelled
        summary["vertical_vs_grav"]["grav_axes_from"] = "ACCL at rest" if axes is not None else "CORI/IORI axes (no ACCL)"
        findings += grav_findings
    return CameraResult(summary, findings, head_rot, head_pos, plot)
