"""The keyframe map: pycolmap's SIFT, sequential matching and incremental mapping.

Options are chosen for speed on a CPU at about 640 pixels wide: no upsampled first octave,
about a thousand features with one orientation, a short sequential overlap (keyframes are
already spaced by how much the view changed), and global bundle adjustment less often than
COLMAP's default, whose cost grows faster than the number of images.

pycolmap's calls run in a worker thread so that the main thread stays free to notice a
cancel (Ctrl-C, SIGTERM from a Blender job) and pass it on through a CancellationToken.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pycolmap

from ..progress import Report


@dataclass(frozen=True)
class MapOptions:
    features: int = 1024
    overlap: int = 6
    threads: int = -1  # -1: all cores
    global_ba_ratio: float = 1.4  # grow the model by this factor between global bundle adjustments


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics at the mapping resolution (COLMAP pixel convention), and whether known."""

    fx: float
    fy: float
    cx: float
    cy: float
    known: bool


class Cancelled(Exception):
    """The caller asked to stop; nothing was written."""


def run_cancellable(fn: Callable[..., Any], token: pycolmap.CancellationToken, *args: Any, **kwargs: Any) -> Any:
    """``fn(*args, cancellation_token=token, **kwargs)`` in a worker thread, cancelled on
    KeyboardInterrupt or SystemExit in the calling thread, which is then re-raised."""
    result: dict[str, Any] = {}

    def work() -> None:
        try:
            result["value"] = fn(*args, cancellation_token=token, **kwargs)
        except BaseException as exc:  # handed to the calling thread
            result["error"] = exc

    worker = threading.Thread(target=work, name=f"pycolmap-{getattr(fn, '__name__', 'call')}", daemon=True)
    worker.start()
    try:
        while worker.is_alive():
            worker.join(0.1)
    except BaseException:
        token.cancel()
        worker.join()
        raise
    if token.is_cancelled:  # pycolmap returns early or raises InterruptedError
        raise Cancelled("camera tracking was cancelled") from result.get("error")
    if "error" in result:
        raise result["error"]
    return result["value"]


def build_map(image_dir: Path, names: list[str], intrinsics: Intrinsics,
              work: Path, options: MapOptions = MapOptions(), report: Report | None = None,
              token: pycolmap.CancellationToken | None = None) -> tuple[list[pycolmap.Reconstruction], dict[str, float]]:
    """Reconstructions of the keyframes, largest first (several when the view was lost), and
    the seconds each step took."""
    token = token or pycolmap.CancellationToken()
    pycolmap.logging.minloglevel = pycolmap.logging.FATAL  # progress and failures go through ``report`` and InputError
    database = work / "database.db"
    database.unlink(missing_ok=True)
    say = report or (lambda fraction, message: None)
    say(0.0, f"SIFT on {len(names)} keyframes")
    extraction = pycolmap.FeatureExtractionOptions()
    extraction.num_threads = options.threads
    extraction.sift.max_num_features = options.features
    extraction.sift.first_octave = 0
    extraction.sift.max_num_orientations = 1
    reader = pycolmap.ImageReaderOptions()
    if intrinsics.known:
        reader.camera_model = "PINHOLE"
        reader.camera_params = f"{intrinsics.fx},{intrinsics.fy},{intrinsics.cx},{intrinsics.cy}"
    else:
        reader.camera_model = "SIMPLE_RADIAL"
        reader.camera_params = f"{intrinsics.fx},{intrinsics.cx},{intrinsics.cy},0"
    clock = time.perf_counter()
    run_cancellable(pycolmap.extract_features, token, database, image_dir, image_names=names,
                    camera_mode=pycolmap.CameraMode.SINGLE, reader_options=reader,
                    extraction_options=extraction, device=pycolmap.Device.cpu)
    seconds = {"sift": time.perf_counter() - clock}
    clock = time.perf_counter()
    say(0.3, "matching neighbouring keyframes")
    matching = pycolmap.FeatureMatchingOptions()
    matching.num_threads = options.threads
    pairing = pycolmap.SequentialPairingOptions()
    pairing.overlap = options.overlap
    pairing.quadratic_overlap = False
    pairing.num_threads = options.threads
    run_cancellable(pycolmap.match_sequential, token, database, matching_options=matching,
                    pairing_options=pairing, device=pycolmap.Device.cpu)
    seconds["match"] = time.perf_counter() - clock
    clock = time.perf_counter()
    say(0.45, "mapping")
    mapping = pycolmap.IncrementalPipelineOptions()
    mapping.num_threads = options.threads
    mapping.mapper.num_threads = options.threads
    mapping.ba_global_frames_ratio = options.global_ba_ratio
    mapping.ba_global_points_ratio = options.global_ba_ratio
    mapping.min_model_size = 3
    mapping.ba_refine_focal_length = not intrinsics.known
    mapping.ba_refine_extra_params = not intrinsics.known
    mapping.extract_colors = True
    registered = [0]

    def next_image() -> None:
        registered[0] += 1
        say(0.45 + 0.55 * min(registered[0] / len(names), 1.0), f"mapped {registered[0]} of {len(names)} keyframes")

    models = run_cancellable(pycolmap.incremental_mapping, token, database, image_dir, work / "sparse",
                             options=mapping, next_image_callback=next_image)
    seconds["mapping"] = time.perf_counter() - clock
    return sorted(models.values(), key=lambda m: -m.num_reg_images()), seconds


def keyframe_poses(model: pycolmap.Reconstruction) -> dict[str, pycolmap.Rigid3d]:
    """cam_from_world of every registered keyframe, by image name."""
    return {image.name: image.cam_from_world() for image in model.images.values() if image.has_pose}


def keyframe_observations(model: pycolmap.Reconstruction, limit: int) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per registered keyframe: up to ``limit`` keypoints (COLMAP pixel convention) that see a
    3D point, and the points they see; those on the longest tracks first, as the best
    triangulated and the likeliest to stay in view."""
    found = {}
    for image in model.images.values():
        if not image.has_pose:
            continue
        seen = [(model.points3D[p.point3D_id], p.xy) for p in image.points2D if p.has_point3D()]
        seen.sort(key=lambda s: -s[0].track.length())
        xy = np.array([s[1] for s in seen[:limit]]).reshape(-1, 2)
        xyz = np.array([s[0].xyz for s in seen[:limit]]).reshape(-1, 3)
        found[image.name] = (xy, xyz)
    return found
