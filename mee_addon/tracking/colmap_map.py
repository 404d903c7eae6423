"""The keyframe map: pycolmap's SIFT, sequential matching and incremental mapping.

Options are chosen for speed on a CPU at about 640 pixels wide: no upsampled first octave,
about a thousand features with one orientation, a short sequential overlap (keyframes are
already spaced by how much the view changed) with a few pairs further apart held to a
stricter inlier count (``MapOptions.long_pairs``), and global bundle adjustment less often than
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

import cv2
import numpy as np
import pycolmap

from ..lens import Lens
from ..progress import Report

#: Seed of every random choice in tracking (RANSAC, mapping), so reruns agree.
SEED = 0


@dataclass(frozen=True)
class MapOptions:
    features: int = 1024
    overlap: int = 6
    threads: int = -1  # -1: all cores
    global_ba_ratio: float = 1.4  # grow the model by this factor between global bundle adjustments
    #: Largest |t_z| of an initial pair's unit translation in the first camera. COLMAP's 0.95
    #: asks for motion at least 18 degrees off the viewing direction, which a head walking
    #: forward never gives (issue 13: the whole walk went unmapped). Forward motion is
    #: ill-posed for self-calibration, not for two views of a known lens; a self-calibrated
    #: lens is held to a plausible range after the map (``lens_choice.held_to_range``).
    max_forward_motion: float = 1.0
    #: Keyframe steps also matched beyond the sequential overlap, each pair held to
    #: ``long_pair_inliers``. The overlap ties each keyframe only to its neighbours, and along
    #: that chain a street walk's scale drifted tenfold between the board close-ups and the
    #: head-height views; pairs further apart tie across it. Quadratic overlap (every 2^k)
    #: did so with COLMAP's 15 inliers and matched repeated windows and tiles far apart,
    #: which scaled a room run's board 16 % short.
    long_pairs: tuple[int, ...] = (8, 16)
    long_pair_inliers: int = 100
    #: Each pair matched again along the geometry its verification found (COLMAP's guided
    #: matching): the retry of a map that holds too few keyframes (``solve``), not the default.
    #: Guided, the street walks whose performers stand still through most of the protocol (pairs
    #: with little parallax) mapped 60 of 60 keyframes where plain matching mapped 2 and 7; from
    #: the start it left the last keyframes of two walks up to a tiled wall unmapped (followed
    #: past the map there, those walks' MPJPE went from 7-11 to 28-40 cm).
    guided_matching: bool = False

    def __post_init__(self) -> None:
        # A step the overlap already matched keeps COLMAP's loose bound: COLMAP skips matched pairs.
        if any(step <= self.overlap for step in self.long_pairs):
            raise ValueError(f"long_pairs {self.long_pairs} must be beyond the sequential overlap ({self.overlap})")


@dataclass(frozen=True)
class MapCamera:
    """The lens the map starts from, at the mapping resolution, and whether bundle adjustment
    may refine it. A lens that is known (given, from a board or a profile) is mapped with its
    own COLMAP model and held fixed; one to refine is self-calibrated as SIMPLE_RADIAL (one
    focal length, one radial term: what forward motion can still constrain a little)."""

    lens: Lens
    refine: bool = False
    #: The lens's own model with only its focal length refined (a GoPro table lens).
    refine_focal: bool = False

    def colmap(self) -> tuple[str, list[float]]:
        if not self.refine:
            return self.lens.colmap()
        k1 = self.lens.dist[0] if self.lens.distorted else 0.0
        model = "SIMPLE_RADIAL_FISHEYE" if self.lens.model == "fisheye" else "SIMPLE_RADIAL"
        return model, [self.lens.fx, self.lens.cx, self.lens.cy, k1]

    def camera(self) -> pycolmap.Camera:
        """The pycolmap camera of this lens, for PnP outside a map."""
        model, params = self.colmap()
        return pycolmap.Camera(model=model, width=self.lens.width, height=self.lens.height, params=params)


def seed_everything() -> None:
    """The same video gives the same trajectory: COLMAP's (this thread's: ``run_cancellable``
    seeds its workers') and OpenCV's random generators seeded; every RANSAC we call is seeded
    by its options too."""
    pycolmap.set_random_seed(SEED)
    cv2.setRNGSeed(SEED)


def lens_of(camera: pycolmap.Camera) -> Lens:
    """A map's camera as a lens at the mapping resolution."""
    return Lens.from_colmap(camera.model.name, list(camera.params), camera.width, camera.height)


class Cancelled(Exception):
    """The caller asked to stop; nothing was written."""


def run_cancellable(fn: Callable[..., Any], token: pycolmap.CancellationToken, *args: Any, **kwargs: Any) -> Any:
    """``fn(*args, cancellation_token=token, **kwargs)`` in a worker thread, cancelled on
    KeyboardInterrupt or SystemExit in the calling thread, which is then re-raised."""
    result: dict[str, Any] = {}

    def work() -> None:
        # COLMAP's random generator is per thread, and an unseeded one is seeded from the clock.
        pycolmap.set_random_seed(SEED)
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


def build_map(image_dir: Path, names: list[str], camera: MapCamera,
              work: Path, options: MapOptions = MapOptions(), report: Report | None = None,
              token: pycolmap.CancellationToken | None = None) -> tuple[list[pycolmap.Reconstruction], dict[str, float]]:
    """Reconstructions of the keyframes, largest first (several when the view was lost), and
    the seconds each step took."""
    token = token or pycolmap.CancellationToken()
    pycolmap.logging.minloglevel = pycolmap.logging.FATAL  # progress and failures go through ``report`` and InputError
    seed_everything()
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
    reader.camera_model, params = camera.colmap()
    reader.camera_params = ",".join(repr(float(p)) for p in params)
    clock = time.perf_counter()
    # Images enter the database in name (time) order first: extraction threads would number
    # them in the order they finish, and the mapper breaks its ties by those numbers, so two
    # runs of one video gave different maps.
    pycolmap.Database.open(database).close()
    pycolmap.import_images(database, image_dir, camera_mode=pycolmap.CameraMode.SINGLE, image_names=names,
                           options=reader)
    run_cancellable(pycolmap.extract_features, token, database, image_dir, image_names=names,
                    camera_mode=pycolmap.CameraMode.SINGLE, reader_options=reader,
                    extraction_options=extraction, device=pycolmap.Device.cpu)
    seconds = {"sift": time.perf_counter() - clock}
    clock = time.perf_counter()
    say(0.3, "matching neighbouring keyframes")
    matching = pycolmap.FeatureMatchingOptions()
    # One thread: the geometric verification's RANSACs draw from per-thread generators in the
    # order pairs reach the threads, so under load a run in a few verified other inliers and
    # mapped otherwise (tests/test_tracking_repeat.py failed in CI); matching keyframes is cheap.
    matching.num_threads = 1
    matching.guided_matching = options.guided_matching
    pairing = pycolmap.SequentialPairingOptions()
    pairing.overlap = options.overlap
    pairing.quadratic_overlap = False
    pairing.num_threads = options.threads
    verification = pycolmap.TwoViewGeometryOptions()
    verification.ransac.random_seed = SEED
    run_cancellable(pycolmap.match_sequential, token, database, matching_options=matching,
                    pairing_options=pairing, verification_options=verification, device=pycolmap.Device.cpu)
    if options.long_pairs:
        say(0.4, f"matching keyframes {' and '.join(map(str, options.long_pairs))} apart")
        _match_long_pairs(database, names, work, options, matching, token)
    seconds["match"] = time.perf_counter() - clock
    models, seconds["mapping"] = _incremental(database, image_dir, names, camera, work / "sparse", options, say, token)
    return models, seconds


def _match_long_pairs(database: Path, names: list[str], work: Path, options: MapOptions,
                      matching: pycolmap.FeatureMatchingOptions, token: pycolmap.CancellationToken) -> None:
    """Keyframes ``options.long_pairs`` apart, matched and verified under the stricter inlier
    bound: views that far apart share less of the scene, so repeated texture can pass
    COLMAP's own bound with matches that are all wrong."""
    lines = [f"{names[i]} {names[i + step]}\n" for step in options.long_pairs for i in range(len(names) - step)]
    if not lines:
        return
    pairs = work / "long_pairs.txt"
    pairs.write_text("".join(lines))
    imported = pycolmap.ImportedPairingOptions()
    imported.match_list_path = pairs
    strict = pycolmap.TwoViewGeometryOptions()
    strict.ransac.random_seed = SEED
    strict.min_num_inliers = options.long_pair_inliers
    run_cancellable(pycolmap.match_image_pairs, token, database, matching_options=matching, pairing_options=imported,
                    verification_options=strict, device=pycolmap.Device.cpu)


def map_again(image_dir: Path, names: list[str], camera: MapCamera, work: Path, options: MapOptions = MapOptions(),
              report: Report | None = None, token: pycolmap.CancellationToken | None = None
              ) -> tuple[list[pycolmap.Reconstruction], float]:
    """The keyframes of the last ``build_map`` in ``work`` mapped once more from another
    camera (a second self-calibration prior, a lens held at a bound): its features and matches
    are reused, so this costs the mapping alone. The models, largest first, and the seconds."""
    token = token or pycolmap.CancellationToken()
    database = work / "database.db"
    db = pycolmap.Database.open(database)
    try:
        old = db.read_all_cameras()[0]
        model, params = camera.colmap()
        new = pycolmap.Camera(model=model, width=old.width, height=old.height, params=params, camera_id=old.camera_id)
        new.has_prior_focal_length = True  # as import_images sets it; COLMAP skips fisheye pairs without one
        db.update_camera(new)
    finally:
        db.close()
    runs = len(list(work.glob("sparse*")))
    return _incremental(database, image_dir, names, camera, work / f"sparse{runs}", options,
                        report or (lambda fraction, message: None), token)


def _incremental(database: Path, image_dir: Path, names: list[str], camera: MapCamera, out: Path, options: MapOptions,
                 say: Report, token: pycolmap.CancellationToken) -> tuple[list[pycolmap.Reconstruction], float]:
    """COLMAP's incremental mapping of the matched keyframes: the models, largest first, and the seconds."""
    clock = time.perf_counter()
    say(0.45, "mapping")
    mapping = pycolmap.IncrementalPipelineOptions()
    # One thread: bundle adjustment's parallel sums made one run in a few pick another map
    # (tests/test_tracking_repeat.py); mapping keyframes is a small share of the time.
    mapping.num_threads = 1
    mapping.mapper.num_threads = 1
    mapping.ba_global_frames_ratio = options.global_ba_ratio
    mapping.ba_global_points_ratio = options.global_ba_ratio
    mapping.min_model_size = 3
    mapping.ba_refine_focal_length = camera.refine or camera.refine_focal
    mapping.ba_refine_extra_params = camera.refine
    mapping.ba_refine_principal_point = False
    mapping.random_seed = SEED
    mapping.mapper.random_seed = SEED
    mapping.mapper.init_max_forward_motion = options.max_forward_motion
    mapping.extract_colors = True
    registered = [0]

    def next_image() -> None:
        registered[0] += 1
        say(0.45 + 0.55 * min(registered[0] / len(names), 1.0), f"mapped {registered[0]} of {len(names)} keyframes")

    models = run_cancellable(pycolmap.incremental_mapping, token, database, image_dir, out, options=mapping,
                             next_image_callback=next_image)
    return sorted(models.values(), key=lambda m: -m.num_reg_images()), time.perf_counter() - clock


def map_quality(models: list[pycolmap.Reconstruction]) -> tuple[int, float]:
    """Keyframes the largest model holds and its points' mean reprojection error (pixels): how
    two maps of the same keyframes from different lenses compare."""
    if not models:
        return 0, float("inf")
    errors = [point.error for point in models[0].points3D.values()]
    return models[0].num_reg_images(), float(np.mean(errors)) if errors else float("inf")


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
