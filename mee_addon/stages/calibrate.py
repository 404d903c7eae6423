"""``calibrate``: watch frames, watch clocks and the camera's SLAM frame tied to the world and
the video (supplement section 3.2), from the protocol recorded at the start of the take.

Reads ``imu_left.npz``, ``imu_right.npz`` and ``import.json`` (the import stage), the video,
``take.json`` (board measures, the user's segment ranges and watch swap) and, once SLAM has
run, ``camera.npz``. Writes ``calibration.json`` (everything found, and every finding for the
user), ``calibrated.npz`` (what motion estimation reads, on the video's frame times) and PNG
plots of the signals, the sync and (with a camera track) the alignment. Nothing is written until everything has been computed, so a failure leaves the
previous calibration as it was.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from .. import atomic
from ..calibration import camera_alignment as align
from ..calibration import checks, plots
from ..calibration.imu_calibration import WatchCalibration, calibrate_watch, world_acceleration, wrist_rotations
from ..calibration.segment_ranges import Segment, manual_segments
from ..calibration.segments import (
    BLEND_S,
    MARKS,
    NOMINAL_S,
    BoardSearch,
    find_board,
    find_camera_placements,
    find_head_still,
    find_rest,
    find_tpose,
    watch_signals,
)
from ..calibration.time_sync import (
    MAX_CORRECTION_S,
    ClockSync,
    imu_swing_tops,
    refine_offset,
    video_swing_tops,
)
from ..calibration.video_signals import VideoSignals, measure_video
from ..capture.frame_telemetry import telemetry_at_frames
from ..capture.imu_stream import ImuStream, load_imu_npz, resample, smooth_acceleration
from ..capture.stabilisation import default_axes
from ..errors import InputError
from ..estimation.dataset import acceleration_window
from ..progress import Report
from ..synth import protocol as proto
from ..synth.head_camera import ABOVE_MARK_M
from ..synth.rig import CAMERA_IN_HEAD
from ..take import read_take
from .record import record_stage

SIDES = ("left", "right")
SIGNALS_PNG, SYNC_PNG, CAMERA_PNG = "calibration_signals.png", "calibration_sync.png", "calibration_camera.png"
#: How far beyond the expected swing time the video and the watches are searched.
SWING_PAD_S = 1.0


def _read_import(folder: Path) -> dict:
    path = folder / "import.json"
    if not path.exists():
        raise InputError(folder, "has not been imported (no import.json)", "Run the import stage first")
    return json.loads(path.read_text(encoding="utf-8"))


def _at_frames(stream: ImuStream, offset_s: float, times: np.ndarray) -> tuple[ImuStream, np.ndarray]:
    """The stream at the video's frame times; frames beyond the recording hold its end values."""
    watch_t = times + offset_s
    held = (watch_t < stream.time_s[0]) | (watch_t > stream.time_s[-1])
    return resample(stream, np.clip(watch_t, stream.time_s[0], stream.time_s[-1])), held


def _swing_segment(tops: np.ndarray) -> Segment:
    period = float(np.median(np.diff(tops))) if len(tops) > 1 else NOMINAL_S["swing"] / proto.SWINGS
    return Segment(float(tops[0] - period / 2), float(tops[-1] + period / 2), min(1.0, len(tops) / proto.SWINGS))


class _Run:
    """One calibration of one take: the inputs, and each step's results as it goes."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.take = read_take(folder)
        imported = _read_import(folder)
        self.swap = bool(self.take.get("swap_watches", False))
        source = dict(zip(SIDES, SIDES[::-1] if self.swap else SIDES, strict=True))
        self.streams = {side: load_imu_npz(folder / f"imu_{source[side]}.npz") for side in SIDES}
        self.coarse = {side: float(imported["watches"][source[side]]["coarse_clock_offset_s"]) for side in SIDES}
        self.files = {side: imported["watches"][source[side]]["file"] for side in SIDES}
        self.fps = float(imported["video"]["fps"])
        self.times = np.arange(int(imported["video"]["frames"])) / self.fps
        self.manual = manual_segments(self.take)
        self.findings: list[checks.Finding] = []
        self.alignment_plot: tuple = ()
        self.board_search: BoardSearch | None = None
        self.watch_files = f"{self.files['left']} and {self.files['right']}"

    def _segment(self, name: str, detected: Segment | None, searched: str) -> Segment:
        if name in self.manual:
            return self.manual[name]
        if detected is None:
            raise checks.missing_segment(self.watch_files, name, searched)
        return detected

    def watch_segments(self) -> tuple[Segment, Segment, tuple[float, float]]:
        """Board, T-pose (coarse clock) and the swing search window."""
        signals = {side: watch_signals(self.streams[side], self.coarse[side], self.times) for side in SIDES}
        self.board_search = find_board(signals["left"], signals["right"])
        board = self._segment("board", self.board_search and self.board_search.segment,
                              "both watches lying flat and still at the start")
        after_board = self.board_search.flat[1] if self.board_search and "board" not in self.manual else board.end
        tpose = self._segment("tpose", find_tpose(signals["left"], signals["right"], after_board),
                              f"both wrists still with the forearms level after {after_board:.1f} s")
        if "swing" in self.manual:
            swing = self.manual["swing"]
            return board, tpose, (swing.start - SWING_PAD_S, swing.end + SWING_PAD_S)
        rest = find_rest(signals["left"], signals["right"], tpose.end)
        if rest is None:
            raise checks.missing_segment(self.watch_files, "still", f"both wrists still for 6 s after the T-pose at {tpose.end:.1f} s")
        return board, tpose, (rest[1] - SWING_PAD_S, rest[1] + NOMINAL_S["swing"] + SWING_PAD_S)

    def sync(self, video: VideoSignals, window: tuple[float, float]) -> dict[str, ClockSync]:
        video_tops = video_swing_tops(video, *window, proto.SWINGS)
        syncs = {}
        for side in SIDES:
            sync = refine_offset(self.coarse[side], imu_swing_tops(self.streams[side], self.coarse[side], video_tops), video_tops)
            if sync is None:
                raise checks.missing_segment(
                    f"{self.files[side]} and {self.take['video']}", "swing",
                    f"arm swings seen by both the watch and the video between {window[0]:.1f} and {window[1]:.1f} s")
            syncs[side] = sync
            self.findings += checks.sync_quality(sync, side, proto.SWINGS)
        return syncs

    def camera_segments(self, video: VideoSignals, tpose: Segment, swing: Segment) -> dict[str, Segment]:
        found = dict(zip(MARKS, find_camera_placements(video, tpose.end, swing.start), strict=False))
        segments = {name: self.manual.get(name, found.get(name)) for name in MARKS}
        segments = {name: s for name, s in segments.items() if s is not None}
        last = max((s.end for s in segments.values()), default=tpose.end)
        still = self.manual.get("still") or find_head_still(video, last, swing.start)
        return {**segments, **({"still": still} if still else {})}


def _camera(state: _Run, segments: dict[str, Segment], performance_start: int) -> tuple[dict, dict[str, np.ndarray]]:
    """Camera alignment and head poses, or why they were left out."""
    path = state.folder / "camera.npz"
    if not path.exists():
        return {"skipped": "no camera.npz yet (the SLAM stage has not run): calibrated.npz has no head_rot/head_pos; "
                           "run calibrate again after SLAM"}, {}
    missing = [name for name in (*MARKS, "still") if name not in segments]
    if missing:
        error = checks.missing_segment(state.take["video"], missing[0], "in the video between the T-pose and the swing")
        state.findings.append(checks.Finding("missing_segment", "error", f"{error}; camera alignment was skipped"))
        return {"skipped": f"segments {missing} not found"}, {}
    board = state.take["board"]
    rig = state.take.get("camera_rig", {})
    targets = align.mark_targets(np.array(board["camera_marks_m"]), float(board["height_m"]),
                                 float(rig.get("camera_above_mark_m", ABOVE_MARK_M)))
    marks = [segments[name] for name in MARKS]
    track = align.load_camera_track(path)
    model = align.placement_model(track, marks)
    track = track.only_model(model)
    performance = state.times >= performance_start / state.fps
    state.findings += checks.camera_coverage(np.interp(state.times[performance], track.time_s, track.tracked.astype(float)) > 0.5)
    places = align.placements(track, marks)
    order, best_cost, protocol_cost = align.placement_order(places, targets)
    out_of_order = checks.placement_order(order, best_cost, protocol_cost)
    state.findings += out_of_order
    used = order if out_of_order else tuple(range(len(MARKS)))
    world_from_slam, errors = align.fit_similarity(places, targets[list(used)])
    state.alignment_plot = ([p.p_wc for p in places], [world_from_slam.points(p.p_wc) for p in places], targets,
                          [mark + 1 for mark in used])
    R_slam, p_slam = align.track_at(track, state.times)
    tracked = np.interp(state.times, track.time_s, track.tracked.astype(float)) > 0.5
    grav = _camera_gravity(state, path)
    in_still = segments["still"].contains(state.times, 0.5)
    levelled = None
    if grav is not None and (in_still & tracked).any():
        still = in_still & tracked
        world_from_slam, tilt = align.level_with_gravity(world_from_slam, R_slam[still], grav[still], targets.mean(axis=0))
        levelled = {"tilt_deg": round(tilt, 3), "applied": tilt <= align.GRAV_LEVEL_MAX_DEG}
    R_wc, p_wc = world_from_slam.rotations(R_slam), world_from_slam.points(p_slam)
    R_head_cam = align.head_in_camera_rotation(R_wc[in_still])
    camera_in_head = np.asarray(rig.get("camera_in_head_m", CAMERA_IN_HEAD), dtype=np.float64)
    head_rot, head_pos = align.head_poses(R_wc, p_wc, R_head_cam, camera_in_head)
    summary = {"source": "camera.npz", "slam_model": model, "world_from_slam": world_from_slam.to_json(), "h0_m": float(board["height_m"]),
               "placement_order": [mark + 1 for mark in used], "placement_errors_cm": (100 * errors).round(2).tolist(),
               "T_head_cam": {"R": R_head_cam.tolist(), "t": camera_in_head.tolist()}}
    if grav is not None and tracked.any():
        summary["vertical_vs_grav"], findings = checks.vertical_against_gravity(R_wc, grav, tracked)
        summary["vertical_vs_grav"]["levelled_by_grav"] = levelled
        state.findings += findings
    return summary, {"head_rot": head_rot, "head_pos": head_pos}


def _camera_gravity(state: _Run, camera_npz: Path) -> np.ndarray | None:
    """The camera's GRAV per frame in OpenCV camera axes (as the SLAM stage read them off the
    pixels), or None where the video carries none."""
    grav = telemetry_at_frames(state.folder / state.take["video"], len(state.times), state.fps).grav
    if grav is None:
        return None
    with np.load(camera_npz) as camera:
        axes = camera["telemetry_axes"] if "telemetry_axes" in camera.files else default_axes()
    return grav @ axes.T


def _wrists(state: _Run, syncs: dict[str, ClockSync], board: Segment, tpose: Segment):
    """Per side: the calibration, raw and calibrated signals at the frames, held frames."""
    out = {}
    for side in SIDES:
        stream, offset = state.streams[side], syncs[side].offset_s
        calibration = calibrate_watch(stream, offset, board, tpose)
        at, held = _at_frames(stream, offset, state.times)
        raw = {"acc": at.accel_ms2, "rot": at.rotation.as_matrix()}
        calibrated = {"acc": smooth_acceleration(world_acceleration(at.accel_ms2, calibration), acceleration_window(state.fps)),
                      "rot": wrist_rotations(at.quat_xyzw, calibration)}
        out[side] = (calibration, raw, calibrated, held)
    return out


def _watch_json(state: _Run, side: str, calibration: WatchCalibration, sync: ClockSync, held: np.ndarray) -> dict:
    return {"file": state.files[side], "R_r_g": calibration.R_ref_world.tolist(), "R_S_j": calibration.R_device_wrist.tolist(),
            "board_spread_deg": round(calibration.board_spread_deg, 3), "tpose_spread_deg": round(calibration.tpose_spread_deg, 3),
            "sync": sync.to_json(), "held_frames": int(held.sum())}


def run(take_dir: Path, report: Report) -> dict:
    start_time = time.perf_counter()
    state = _Run(Path(take_dir))
    report(0.05, "finding the protocol in the watch signals")
    board, tpose, window = state.watch_segments()
    report(0.15, "reading the video")
    video = measure_video(state.folder / state.take["video"], until_s=window[1] + MAX_CORRECTION_S)
    report(0.6, "synchronising clocks")
    syncs = state.sync(video, window)
    # Segments found in the watch signals move from the wall clock's timeline to the video's.
    shift = float(np.mean([state.coarse[side] - syncs[side].offset_s for side in SIDES]))
    board, tpose = (s.shifted(shift) if s.source == "detected" else s for s in (board, tpose))
    tops = np.unique(np.concatenate([syncs[side].video_tops_s for side in SIDES]))
    swing = state.manual.get("swing") or _swing_segment(tops)
    segments = {"board": board, "tpose": tpose, **state.camera_segments(video, tpose, swing), "swing": swing}
    performance_start = int(round((swing.end + BLEND_S) * state.fps))
    report(0.7, "calibrating the watches")
    wrists = _wrists(state, syncs, board, tpose)
    if state.board_search is not None and "board" not in state.manual:
        search = state.board_search.shifted(shift)
        for side in SIDES:
            state.findings += checks.board_moved(state.streams[side], syncs[side].offset_s, search, side)
    state.findings += checks.watches_swapped(wrists["left"][0], wrists["right"][0], (state.files["left"], state.files["right"]))
    state.findings += checks.low_confidence(segments)
    report(0.8, "aligning the camera")
    camera, head = _camera(state, segments, performance_start)
    report(0.9, "writing results and plots")
    plots.plot_signals(state.folder / SIGNALS_PNG, state.times, {s: wrists[s][1] for s in SIDES}, {s: wrists[s][2] for s in SIDES},
                       video.time_s, video.change, video.hands, segments)
    plots.plot_sync(state.folder / SYNC_PNG, (swing.start - 0.5, swing.end + 0.5), video.time_s, video.hands,
                    {s: (state.streams[s].time_s, -smooth_acceleration(state.streams[s].accel_ms2[:, 2]), state.coarse[s], syncs[s].offset_s)
                     for s in SIDES},
                    tops, "sync: " + "; ".join(f"{s} {1000 * (syncs[s].offset_s - state.coarse[s]):+.0f} ms, residual "
                                               f"{1000 * syncs[s].residual_s:.1f} ms" for s in SIDES))
    if head:
        plots.plot_alignment(state.folder / CAMERA_PNG, *state.alignment_plot)
    atomic.write_npz(
        state.folder / "calibrated.npz", time_s=state.times,
        wrist_rot=np.stack([wrists[s][2]["rot"] for s in SIDES], axis=1),
        wrist_acc=np.stack([wrists[s][2]["acc"] for s in SIDES], axis=1),
        performance_start=np.array(performance_start), **head,
    )
    summary = {
        "segments": {name: segment.to_json() for name, segment in segments.items()},
        "performance_start": performance_start, "swap_watches": state.swap,
        "watches": {s: _watch_json(state, s, wrists[s][0], syncs[s], wrists[s][3]) for s in SIDES},
        "camera": camera, "findings": [finding.to_json() for finding in state.findings],
        "plots": [SIGNALS_PNG, SYNC_PNG, *([CAMERA_PNG] if head else [])],
    }
    atomic.write_json(state.folder / "calibration.json", summary)
    inputs = ["imu_left.npz", "imu_right.npz", "import.json", "take.json", state.take["video"], "camera.npz"]
    record_stage(state.folder, "calibrate", inputs=inputs, outputs=["calibration.json", "calibrated.npz", *summary["plots"]],
                 seconds=time.perf_counter() - start_time, findings=len(state.findings))
    report(1.0, "calibrated")
    return {"performance_start": performance_start, "findings": [finding.message for finding in state.findings]}
