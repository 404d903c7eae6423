"""``calibrate``: watch frames, watch clocks and the camera's SLAM frame tied to the world and
the video (supplement section 3.2), from the protocol recorded at the start of the take.

Reads ``imu_left.npz``, ``imu_right.npz`` and ``import.json`` (the import stage), the video
and its telemetry, ``take.json`` (board measures, the user's segment ranges, watch swap and
hand detector) and, once SLAM has run, ``camera.npz``. Writes ``calibration.json`` (everything found, and every finding for the
user), ``calibrated.npz`` (what motion estimation reads, on the video's frame times) and PNG
plots of the signals, the sync and (with a camera track) the alignment. Each step is a
function of ``mee_addon.calibration`` returning its own result; this module runs them in the
order the protocol is performed and puts the results together.
"""

from __future__ import annotations

import numpy as np

from ..artefacts import Finding, read_import
from ..calibration import checks
from ..calibration.camera_calibration import calibrate_camera
from ..calibration.clock_choice import WatchClock, watch_clocks
from ..calibration.detector_choice import make_detector
from ..calibration.grav_axes import grav_axes
from ..calibration.plots import draw_plots
from ..calibration.result import Calibration
from ..calibration.segment_ranges import Segment, manual_segments
from ..calibration.segment_search import WatchSegments, find_watch_segments, performance_start, protocol_segments
from ..calibration.swing_sync import sync_watches
from ..calibration.time_sync import MAX_CORRECTION_S
from ..calibration.video_signals import measure_video
from ..calibration.watches import Watch, load_watches
from ..calibration.wrists import WristResult, calibrate_wrist
from ..capture.frame_telemetry import telemetry_at_frames
from ..take import TAKE_FILE
from .stage import StageRun

CAMERA_NPZ = "camera.npz"


def _watch_findings(watches: dict[str, Watch], clocks: dict[str, WatchClock], found: WatchSegments,
                    wrists: dict[str, WristResult], segments: dict[str, Segment], times: np.ndarray) -> list[Finding]:
    """What the watches' calibration says went wrong in the protocol (``found`` on the video's clock)."""
    moved = [finding for side, watch in watches.items() if found.board_search is not None
             for finding in checks.board_moved(watch.stream, clocks[side].offset_s, found.board_search, side)]
    swapped = checks.watches_swapped(wrists["left"].calibration, wrists["right"].calibration,
                                     (watches["left"].file, watches["right"].file))
    missing = [finding for side, wrist in wrists.items()
               for finding in checks.watch_samples_missing(side, wrist.unmeasured, wrist.held, times)]
    return [*moved, *swapped, *missing, *checks.low_confidence(segments)]


def run(run: StageRun) -> dict:
    take = run.take
    imported = read_import(take.folder)
    watches = load_watches(take, imported)
    fps = imported.video.fps
    times = np.arange(imported.video.frames) / fps
    manual = manual_segments(take.spec)
    run.report(0.05, "finding the protocol in the watch signals")
    found = find_watch_segments(watches, times, manual)
    run.report(0.15, "reading the video")
    detector = make_detector(take.spec.hand_detector, str(take.path(TAKE_FILE)))
    video = measure_video(run.use(take.video_path), until_s=found.swing_window[1] + MAX_CORRECTION_S, detector=detector,
                          hands_from_s=found.swing_window[0] - MAX_CORRECTION_S)
    telemetry = telemetry_at_frames(take.video_path, len(times), fps)
    run.report(0.6, "synchronising clocks")
    sync = sync_watches(watches, video, found.swing_window, take.spec.video)
    found = found.shifted(sync.clock_shift_s)
    segments = protocol_segments(found, manual.get("swing") or sync.swing(), video, manual)
    start = performance_start(segments["swing"], fps)
    clocks, clock_findings = watch_clocks(watches, sync, telemetry.gyro, segments)
    run.report(0.7, "calibrating the watches")
    wrists = {side: calibrate_wrist(watch.stream, clocks[side].offset_s, segments["board"], segments["tpose"], times, fps)
              for side, watch in watches.items()}
    run.report(0.8, "aligning the camera")
    gravity = grav_axes(telemetry.grav, telemetry.accl, telemetry.gyro, times)
    camera = calibrate_camera(take.path(CAMERA_NPZ) if take.has(CAMERA_NPZ) else None, take.video_path, segments, times, fps,
                              start, take.spec.board, take.spec.camera_rig, telemetry, gravity,
                              imported.video.stabilised)
    findings = [*sync.findings, *clock_findings, *_watch_findings(watches, clocks, found, wrists, segments, times),
                *camera.findings]
    calibration = Calibration(times, segments, start, take.spec.swap_watches, watches, sync, clocks, wrists, camera, gravity,
                              video, telemetry.gyro, findings)
    run.report(0.9, "writing results and plots")
    plots = draw_plots(calibration, run.output)
    run.write_npz("calibrated.npz", **calibration.arrays())
    run.write_json("calibration.json", calibration.to_json(plots))
    for finding in findings:
        run.warn(finding.message)
    run.report(1.0, "calibrated")
    return {"performance_start": start, "performance_start_s": round(start / fps, 3),
            "findings": [finding.message for finding in findings]}
