"""``slam``: the camera trajectory of a video, written as ``camera.npz`` and ``points.ply``.

Runs the three passes (keyframes, map, registration) at a working width of about 640
pixels, whatever the video's size: SIFT and KLT cost grows with the pixel count and 640
pixels keep sub-centimetre accuracy on the synthetic rooms. Intrinsics and results are
reported at the video's own resolution.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pycolmap

from .. import atomic
from ..capture.video import VideoInfo, probe_video
from ..errors import InputError
from ..progress import Report, silent
from .body_orientation import BodyOrientation, undo_stabilisation
from .colmap_map import Intrinsics, MapOptions, build_map, keyframe_observations, keyframe_poses
from .keyframes import MIN_CORNERS, KeyframeOptions, Keyframes, select_keyframes
from .merge import merge_overlapping
from .ply import write_ply
from .register import KeyView, register_frames
from .trajectory import INTERPOLATED, LOST, SOLVED, Trajectory, build_trajectory

WORK_WIDTH = 640
#: A map needs a few keyframes with parallax between them: about half a second of video.
MIN_FRAMES = 15
#: GoPro-like lenses see about this much horizontally; the prior COLMAP refines.
PRIOR_HFOV_DEG = 90.0
#: A map holding fewer of the keyframes than this is tried again with denser keyframes.
MIN_MAP_COVERAGE = 0.8
#: Frames a second placed by PnP; above it the frames between are interpolated (60 fps: every other).
REGISTER_FPS = 30.0
#: Below this fraction of frames with a pose the result is not a trajectory.
MIN_REGISTERED = 0.2
_TEXTURE_FIX = ("Film a scene with visible detail (not bare walls) in good light, keep the lens uncovered, "
                "and turn the head more slowly")


@dataclass(frozen=True)
class SolveOptions:
    width: int = WORK_WIDTH
    threads: int | None = None  # None: every core
    keyframes: KeyframeOptions = KeyframeOptions()
    features: int = 1024
    overlap: int = 4
    tracked_points: int = 150  # 3D points followed from each keyframe into its neighbours
    register_fps: float = REGISTER_FPS  # frames a second placed by PnP, the rest interpolated


def parse_intrinsics(text: str) -> dict[str, float]:
    """``fx,fy,cx,cy`` in pixels of the video, as the CLI takes them."""
    try:
        fx, fy, cx, cy = (float(v) for v in text.split(","))
    except ValueError as exc:
        raise InputError(None, f"--intrinsics {text!r} is not four numbers", "Give fx,fy,cx,cy in pixels, e.g. 320,320,320,180") from exc
    return {"fx": fx, "fy": fy, "cx": cx, "cy": cy}


def _working_intrinsics(known: dict[str, float] | None, scale: float, size: tuple[int, int]) -> Intrinsics:
    if known is not None:
        return Intrinsics(known["fx"] * scale, known["fy"] * scale, known["cx"] * scale, known["cy"] * scale, True)
    f = size[0] / 2 / math.tan(math.radians(PRIOR_HFOV_DEG) / 2)
    return Intrinsics(f, f, size[0] / 2, size[1] / 2, False)


def _camera_report(camera: pycolmap.Camera, scale: float, known: bool) -> tuple[np.ndarray, dict]:
    """K at the video's resolution and the camera as the stage reports it."""
    K = camera.calibration_matrix().copy()
    K[:2] /= scale
    params = dict(zip(camera.params_info.replace(" ", "").split(","), (float(p) for p in camera.params), strict=True))
    return K, {"model": camera.model.name, "params_at_working_size": params, "estimated": not known,
               "hfov_deg": math.degrees(2 * math.atan(camera.width / 2 / camera.calibration_matrix()[0, 0]))}


def solve_video(video: str | os.PathLike, out_dir: str | os.PathLike, intrinsics: dict[str, float] | None = None,
                options: SolveOptions = SolveOptions(), report: Report = silent,
                token: pycolmap.CancellationToken | None = None) -> dict:
    """Track ``video`` and write ``camera.npz`` and ``points.ply`` into ``out_dir``.

    ``camera.npz`` holds DESIGN.md's keys (time_s, R_wc, p_wc, status, K) plus ``segment``
    (N int16: the set of coordinates a pose is in, -1 where lost; partial models that share
    keyframes are merged into one segment, the others keep their own coordinates) and
    ``inliers`` (N int32: PnP inliers, or a keyframe's 3D observations).

    ``intrinsics`` (fx, fy, cx, cy in the video's pixels) fix the camera; without them they
    are estimated from a 90-degree prior. Returns what the stage records: counts, fractions,
    lost spans, segments, intrinsics and seconds per pass.
    """
    info = probe_video(video)
    if info.frames < MIN_FRAMES:
        raise InputError(video, f"has {info.frames} frames; camera tracking needs at least {MIN_FRAMES}",
                         "Record at least a second of video while moving the head")
    out = Path(out_dir)
    atomic.check_writable_dir(out / "camera.npz")
    width = min(options.width, info.width)
    size = (width, int(round(info.height * width / info.width / 2)) * 2)
    scale = width / info.width
    cam0 = _working_intrinsics(intrinsics, scale, size)
    threads = options.threads or os.cpu_count() or 1
    cv2.setNumThreads(threads)
    seconds: dict[str, float] = {}
    attempts = [options.keyframes, denser(options.keyframes)]
    for attempt, keyframe_options in enumerate(attempts, start=1):
        keys, models = _map_keyframes(video, size, info, cam0, keyframe_options,
                                      MapOptions(options.features, options.overlap, threads), seconds, report, token)
        coverage = models[0].num_reg_images() / len(keys.names) if models else 0.0
        if coverage >= MIN_MAP_COVERAGE or attempt == len(attempts):
            break
        report(0.0, f"the map holds {100 * coverage:.0f}% of the keyframes: again with keyframes closer together")
    clock = time.perf_counter()
    if not models:
        raise InputError(video, f"none of its {len(keys.names)} keyframes could be mapped (median "
                         f"{int(np.median(keys.corners))} corners a keyframe): too little texture or motion", _TEXTURE_FIX)
    segment_of = np.array(merge_overlapping(models))
    frame_of = dict(zip(keys.names, keys.indices.tolist(), strict=True))
    views: dict[int, KeyView] = {}
    for number, model in enumerate(models):
        poses = keyframe_poses(model)
        for name, (xy, xyz) in keyframe_observations(model, options.tracked_points).items():
            views.setdefault(frame_of[name], KeyView(number, poses[name], xy, xyz))
    cameras = [next(iter(m.cameras.values())) for m in models]
    stride = registration_stride(info.fps, options.register_fps)
    reg = register_frames(video, size, keys, views, cameras, threads, lambda f, m: report(0.7 + 0.28 * f, m), stride)
    seconds["register"] = time.perf_counter() - clock
    reg.segment = np.where(reg.segment >= 0, segment_of[reg.segment], -1)
    traj = build_trajectory(reg, info.fps)
    registered = float(np.mean(traj.status != LOST))
    if registered < MIN_REGISTERED:
        spans = traj.spans(LOST)
        raise InputError(video, f"only {100 * registered:.0f}% of frames could be tracked (lost: "
                         f"{_describe(spans)}): too little texture", _TEXTURE_FIX, frame=spans[0][0])
    K, camera = _camera_report(cameras[0], scale, intrinsics is not None)
    body = undo_stabilisation(video, traj, info.fps)
    _write(out, traj, K, models, segment_of, reg.inliers, body)
    report(1.0, "camera solved")
    return {
        "frames": info.frames, "fps": info.fps, "working_size": list(size), "keyframes": len(keys.names),
        "mapped_keyframes": len(views), "blank_frames": len(keys.blank), "map_attempts": attempt, "models": len(models),
        "models_merged": int(np.sum(segment_of != np.arange(len(models)))),
        "solved_fraction": float(np.mean(traj.status == SOLVED)),
        "interpolated_fraction": float(np.mean(traj.status == INTERPOLATED)), "registered_fraction": registered,
        "registration_stride": stride, "lost_spans": traj.spans(LOST), "segments": traj.segments(), "camera": camera,
        "K": K.tolist(), "pass_seconds": {k: round(v, 2) for k, v in seconds.items()}, "threads": threads,
        "stabilisation": {"stabilised": info.stabilised, **body.record},
    }


def registration_stride(fps: float, register_fps: float = REGISTER_FPS) -> int:
    """Every how many frames PnP places one: about ``register_fps`` of them a second."""
    return max(1, int(round(fps / register_fps)))


def denser(options: KeyframeOptions) -> KeyframeOptions:
    """Keyframes about twice as close: the retry when the map breaks up, as it does where the
    scene is far away (a drone's view) and views far apart share too few triangulable points."""
    return dataclasses.replace(options, max_flow=options.max_flow / 2, max_gap_s=max(options.max_gap_s / 2, options.min_gap_s))


def _map_keyframes(video: str | os.PathLike, size: tuple[int, int], info: VideoInfo, cam0: Intrinsics,
                   keyframe_options: KeyframeOptions, map_options: MapOptions, seconds: dict[str, float],
                   report: Report, token: pycolmap.CancellationToken | None) -> tuple[Keyframes, list[pycolmap.Reconstruction]]:
    """Passes 1 and 2: keyframes chosen and mapped; adds each step's seconds to ``seconds``."""
    clock = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="mee_slam.") as tmp:
        work = Path(tmp)
        (work / "images").mkdir()
        keys = select_keyframes(video, size, work / "images", info.frames, info.fps, keyframe_options,
                                lambda f, m: report(0.2 * f, m))
        seconds["keyframes"] = seconds.get("keyframes", 0.0) + time.perf_counter() - clock
        if len(keys.names) < 2:
            raise InputError(video, f"shows almost no texture: {len(keys.blank)} frames had fewer than {MIN_CORNERS} "
                             "corners", _TEXTURE_FIX, frame=int(keys.blank[0]) if len(keys.blank) else None)
        models, map_seconds = build_map(work / "images", keys.names, cam0, work, map_options,
                                        lambda f, m: report(0.2 + 0.5 * f, m), token)
    for step, value in map_seconds.items():
        seconds[step] = seconds.get(step, 0.0) + value
    return keys, models


def _describe(spans: list[tuple[int, int]], limit: int = 5) -> str:
    text = ", ".join(f"frames {a}-{b}" for a, b in spans[:limit])
    return text + (f" and {len(spans) - limit} more spans" if len(spans) > limit else "")


def _write(out: Path, traj: Trajectory, K: np.ndarray, models: list[pycolmap.Reconstruction], segment_of: np.ndarray,
           inliers: np.ndarray, body: BodyOrientation) -> None:
    """``R_wc`` is the camera body's orientation; where that differs from the picture's (a
    stabilised video) ``R_wc_image`` keeps the picture's, for overlays on the footage."""
    xyz, rgb, seg = [], [], []
    for number, model in enumerate(models):
        for point in model.points3D.values():
            xyz.append(point.xyz)
            rgb.append(point.color)
            seg.append(segment_of[number])
    write_ply(out / "points.ply", np.array(xyz).reshape(-1, 3), np.array(rgb).reshape(-1, 3), np.array(seg, np.int16))
    extra = {"telemetry_axes": body.axes}
    if body.R_wc_body is not None:
        extra["R_wc_image"] = traj.R_wc
    R_wc = traj.R_wc if body.R_wc_body is None else body.R_wc_body
    atomic.write_npz(out / "camera.npz", time_s=traj.time_s, R_wc=R_wc, p_wc=traj.p_wc, status=traj.status,
                     K=K, segment=traj.segment, inliers=inliers.astype(np.int32), **extra)
