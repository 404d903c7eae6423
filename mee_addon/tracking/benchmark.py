"""``bench --only slam``: our tracker against a plain pycolmap run on the same short clip;
``bench --only slam60``: a 60 fps clip with every other frame placed by PnP, against every frame.

The plain run is what a user would do first: SIFT on every frame with pycolmap's defaults,
sequential matching with its default overlap, incremental mapping. Compared runs share the
process, the frames and the threads (and alternate), so the ratio holds on a busy machine.
"""

from __future__ import annotations

import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import pycolmap

from ..capture.video import iter_frames
from ..synth.demo_clip import render_demo_clip
from .accuracy import slam_metrics
from .solve import SolveOptions, solve_video

CLIP_S = 5.0
#: The street walk: long enough that mapping sees the far end of the street come closer.
STREET_CLIP_S = 10.0
WALK_SPEED_MS = 1.3


def _plain_pycolmap(video: Path, work: Path, threads: int) -> tuple[float, int]:
    """Seconds and registered frames of the plain pipeline, frame export included."""
    import cv2

    start = time.perf_counter()
    images = work / "frames"
    images.mkdir()
    for index, _, image in iter_frames(video):
        cv2.imwrite(str(images / f"{index:06d}.png"), image, [cv2.IMWRITE_PNG_COMPRESSION, 1])
    database = work / "plain.db"
    extraction = pycolmap.FeatureExtractionOptions()
    extraction.num_threads = threads
    pycolmap.extract_features(database, images, camera_mode=pycolmap.CameraMode.SINGLE,
                              extraction_options=extraction, device=pycolmap.Device.cpu)
    matching = pycolmap.FeatureMatchingOptions()
    matching.num_threads = threads
    pycolmap.match_sequential(database, matching_options=matching, device=pycolmap.Device.cpu)
    mapping = pycolmap.IncrementalPipelineOptions()
    mapping.num_threads = threads
    models = pycolmap.incremental_mapping(database, images, work / "plain", options=mapping)
    registered = max((m.num_reg_images() for m in models.values()), default=0)
    return time.perf_counter() - start, registered


def compare_with_plain_pycolmap(repeat: int, threads: int | None = None) -> dict:
    threads = threads or os.cpu_count() or 1
    pycolmap.logging.minloglevel = pycolmap.logging.FATAL
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        truth = render_demo_clip(work / "clip.mp4", CLIP_S, seed=1)
        frames = len(truth.R_wc)
        ours, summary = [], {}
        for _ in range(max(1, min(repeat, 3))):
            start = time.perf_counter()
            summary = solve_video(work / "clip.mp4", work, options=SolveOptions(threads=threads))
            ours.append(time.perf_counter() - start)
        with np.load(work / "camera.npz") as data:
            metrics = slam_metrics(dict(data), truth.R_wc, truth.p_wc, 0)
        plain_s, plain_registered = _plain_pycolmap(work / "clip.mp4", work, threads)
    wall = statistics.median(ours)
    return {
        "clip_s": CLIP_S, "frames": frames, "size": list(summary["working_size"]), "threads": threads,
        "ours_s": round(wall, 2), "ours_fps": round(frames / wall, 1), "ours_keyframes": summary["keyframes"],
        "ours_registered_fraction": summary["registered_fraction"],
        "ours_rot_err_deg": round(metrics.get("slam_rot_err_deg", float("nan")), 3),
        "ours_pos_err_cm": round(metrics.get("slam_pos_err_cm", float("nan")), 3),
        "ours_pass_seconds": summary["pass_seconds"], "ours_runs": len(ours),
        "plain_pycolmap_s": round(plain_s, 2), "plain_pycolmap_fps": round(frames / plain_s, 2),
        "plain_registered_fraction": round(plain_registered / frames, 3), "speedup": round(plain_s / wall, 1),
    }


def compare_registration_strides(repeat: int, threads: int | None = None, fps: float = 60.0) -> dict:
    """Seconds and accuracy of tracking a clip at ``fps``: PnP on about 30 frames a second (the
    default) against PnP on every frame, the two runs alternating."""
    threads = threads or os.cpu_count() or 1
    pycolmap.logging.minloglevel = pycolmap.logging.FATAL
    settings = {"default": SolveOptions(threads=threads), "every_frame": SolveOptions(threads=threads, register_fps=fps)}
    seconds: dict[str, list[float]] = {name: [] for name in settings}
    result: dict = {"clip_s": CLIP_S, "fps": fps, "threads": threads}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        truth = render_demo_clip(work / "clip.mp4", CLIP_S, seed=1, fps=fps)
        result["frames"] = len(truth.R_wc)
        for _ in range(max(1, min(repeat, 3))):
            for name, options in settings.items():
                start = time.perf_counter()
                summary = solve_video(work / "clip.mp4", work / name, options=options)
                seconds[name].append(time.perf_counter() - start)
                with np.load(work / name / "camera.npz") as data:
                    metrics = slam_metrics(dict(data), truth.R_wc, truth.p_wc, 0)
                result[name] = {"stride": summary["registration_stride"], "register_s": summary["pass_seconds"]["register"],
                                "rot_err_deg": round(metrics["slam_rot_err_deg"], 3), "pos_err_cm": round(metrics["slam_pos_err_cm"], 3)}
    for name, runs in seconds.items():
        result[name] |= {"median_s": round(statistics.median(runs), 2), "runs": len(runs)}
    result["speedup"] = round(result["every_frame"]["median_s"] / result["default"]["median_s"], 2)
    return result


def street_walk(seconds: float, fps: float = 30.0) -> tuple[np.ndarray, np.ndarray]:
    """Camera poses (R_wc, p_wc) of a head walking along a straight path at eye height: the
    bob, sway and glances a walking head makes, looking a little down the way it goes."""
    t = np.arange(int(round(seconds * fps))) / fps
    step = 2 * np.pi * 1.8 * t  # 1.8 strides a second
    p = np.stack([WALK_SPEED_MS * t, 0.03 * np.sin(step / 2), 1.6 + 0.02 * np.sin(step)], axis=1)
    yaw = 0.25 * np.sin(2 * np.pi * t / 4.0) + 0.02 * np.sin(step / 2)  # looking about, slowly
    pitch = np.radians(-8.0) + 0.05 * np.sin(2 * np.pi * t / 3.0)
    forward = np.stack([np.cos(yaw) * np.cos(pitch), np.sin(yaw) * np.cos(pitch), np.sin(pitch)], axis=1)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right, axis=1, keepdims=True)
    return np.stack([right, np.cross(forward, right), forward], axis=2), p


def street_tracking_speed(repeat: int, threads: int | None = None) -> dict:
    """Frames a second of tracking a walk along the synthetic street, filmed through a GoPro's
    Wide lens with its rolling shutter, blur, exposure, noise and compression, and the GYRO and
    device name a GoPro writes (so the lens comes from the table and the readout is read off the
    map and undone, as on real footage), at 640 px: the footage issue 13 asks to hold at 20
    frames a second or more. No accuracy figure: fitted on
    the positions of a straight walk, a Sim3 leaves the roll about it free (the street takes'
    accuracy is ``scripts/street_accuracy.py``'s)."""
    from ..synth import stabilise
    from ..synth.camera_effects import GOPRO
    from ..synth.lenses import GOPRO_MODEL, WIDE
    from ..synth.render import render_video
    from ..synth.street import Street

    threads = threads or os.cpu_count() or 1
    pycolmap.logging.minloglevel = pycolmap.logging.FATAL
    R_wc, p_wc = street_walk(STREET_CLIP_S)
    seconds = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        render_video(Street.lay_out(2, p_wc[:, :2]), WIDE, R_wc, p_wc, work / "clip.mp4", fps=30.0, effects=GOPRO)
        stabilise.write_telemetry(work / "clip.mp4", "hypersmooth-off", R_wc, np.tile(np.eye(3), (len(R_wc), 1, 1)), 30.0,
                                  p_wc=p_wc, device=GOPRO_MODEL)
        for n in range(max(1, min(repeat, 3))):
            start = time.perf_counter()
            summary = solve_video(work / "clip.mp4", work / f"run{n}", options=SolveOptions(threads=threads))
            seconds.append(time.perf_counter() - start)
    wall = statistics.median(seconds)
    return {"clip_s": STREET_CLIP_S, "frames": len(R_wc), "size": list(summary["working_size"]), "threads": threads,
            "median_s": round(wall, 2), "fps": round(len(R_wc) / wall, 1), "runs": len(seconds),
            "registered_fraction": summary["registered_fraction"], "lens_source": summary["camera"]["lens_source"],
            "hfov_deg": round(summary["camera"]["hfov_deg"], 1), "true_hfov_deg": round(WIDE.hfov_deg(), 1),
            "readout_ms": summary["rolling_shutter"]["readout_ms"], "true_readout_ms": 1000 * GOPRO.readout_s,
            "pass_seconds": summary["pass_seconds"]}
