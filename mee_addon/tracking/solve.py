"""``slam``: the camera trajectory of a video, written as ``camera.npz`` and ``points.ply``.

Runs the three passes (keyframes, map, registration) at a working width of about 640
pixels, whatever the video's size: SIFT and KLT cost grows with the pixel count and 640
pixels keep sub-centimetre accuracy on the synthetic rooms. Intrinsics and results are
reported at the video's own resolution.

The lens (``lens_choice``) is used everywhere as a model, never by resampling the picture:
KLT and SIFT run on the frames as filmed, and the map and PnP use the lens's own COLMAP model,
which turns keypoints into rays. Undistorting a 120-170 degree picture to a pinhole would
either crop the periphery, where walking forward shows most of its parallax, or stretch it
several times, blurring the very corners that KLT and SIFT need there; KLT and SIFT are local
and do not mind the bend of straight lines across a frame.

Everything random is seeded (``colmap_map.seed_everything`` and every RANSAC's options), so
the same video gives the same trajectory.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pycolmap

from .. import atomic
from ..capture.video import TelemetryStream, VideoInfo, probe_video, read_telemetry
from ..errors import InputError
from ..lens import Lens
from ..progress import Report, silent
from .body_orientation import BodyOrientation, undo_stabilisation
from .colmap_map import (
    MapCamera,
    MapOptions,
    build_map,
    keyframe_observations,
    keyframe_poses,
    lens_of,
    map_again,
    map_quality,
    seed_everything,
)
from .extend import NO_GYRO, extend_past_map, gyro_to_follow
from .follow_join import join_by_following
from .gyro_check import MapCheck, bent
from .keyframes import MIN_CORNERS, KeyframeOptions, Keyframes, select_keyframes
from .lens_choice import BoardScan, LensChoice, choose_lens, held_to_range, priors, rounded
from .merge import agree, camera_poses, merge_overlapping
from .ply import write_ply
from .register import KeyView, register_frames
from .relocalise import Relocalised, relocalise
from .rolling_shutter import RollingShutter, fit_readout, unrolled_model
from .trajectory import INTERPOLATED, LOST, SOLVED, Trajectory, build_trajectory

WORK_WIDTH = 640
#: A map needs a few keyframes with parallax between them: about half a second of video.
MIN_FRAMES = 15
#: A map holding fewer of the keyframes than this is tried again with denser keyframes.
MIN_MAP_COVERAGE = 0.8
#: Frames a second placed by PnP; above it the frames between are interpolated (60 fps: every other).
REGISTER_FPS = 30.0
#: How far (a fraction) refining a GoPro table lens may move its focal length: cameras of a
#: model differ by a percent or two; more means the map bent the lens to fit something else.
MAX_UNIT_FOCAL = 0.05
#: Where a GoPro table lens's two maps disagree, the share of the other's keyframes the map
#: that reprojects better must hold to be kept (``keeps_refined``).
BENT_MAP_MIN_SHARE = 0.5
#: Below this fraction of frames with a pose the result is not a trajectory.
MIN_REGISTERED = 0.2
#: Frames followed past the map's end for this long (seconds) or longer get a warning.
WARN_FOLLOWED_S = 1.0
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
    #: The rolling shutter's readout (seconds, top row to bottom), undone with the gyro in the
    #: map and before PnP; None reads it off the map (``rolling_shutter.fit_readout``).
    readout_s: float | None = None


def solve_video(video: str | os.PathLike, out_dir: str | os.PathLike, intrinsics: dict | None = None,
                options: SolveOptions = SolveOptions(), report: Report = silent,
                token: pycolmap.CancellationToken | None = None) -> dict:
    """Track ``video`` and write ``camera.npz`` and ``points.ply`` into ``out_dir``.

    ``camera.npz`` holds DESIGN.md's keys (time_s, R_wc, p_wc, status, K: the 3x3 of the lens)
    plus ``lens_json`` (the lens, ``Lens.to_json`` as a JSON string, so later stages project
    with the same distortion), ``segment`` (N int16: the set of coordinates a pose is in, -1
    where lost; partial models that share keyframes are merged into one segment, the others
    keep their own coordinates) and ``inliers`` (N int32: PnP inliers, or a keyframe's 3D
    observations).

    ``intrinsics`` (a take.json ``camera_intrinsics`` entry: model, fx, fy, cx, cy, dist in
    the video's pixels) fix the lens; without them it comes from the board, the GoPro profile
    table or self-calibration (``lens_choice``). Returns what the stage records: counts,
    fractions, lost spans, segments, the lens and where it came from, warnings and seconds per pass.
    """
    info = probe_video(video)
    if info.frames < MIN_FRAMES:
        raise InputError(video, f"has {info.frames} frames; camera tracking needs at least {MIN_FRAMES}",
                         "Record at least a second of video while moving the head")
    out = Path(out_dir)
    atomic.check_writable_dir(out / "camera.npz")
    width = min(options.width, info.width)
    size = (width, int(round(info.height * width / info.width / 2)) * 2)
    threads = options.threads or os.cpu_count() or 1
    cv2.setNumThreads(threads)
    seed_everything()
    seconds: dict[str, float] = {}
    warnings: list[str] = []
    map_options = MapOptions(options.features, options.overlap, threads)
    gyro, no_gyro = gyro_to_follow(read_telemetry(video), info.stabilised)
    check = MapCheck(gyro, info.fps)
    with tempfile.TemporaryDirectory(prefix="mee_slam.") as tmp:
        keys, models, attempt, choice, database, map_options = _mapped(video, size, info, intrinsics, options, map_options,
                                                                       check, Path(tmp), seconds, warnings, report, token)
        misfit = check.misfit_deg(models, keys)
        if bent(misfit):
            warnings.append(f"the camera's map turns {misfit:.0f}° away from its gyro between two neighbouring keyframes: "
                            "part of it is likely a misplaced copy of a repeated scene (windows, tiles, parked cars); "
                            "check the head's path in the viewport")
        if not models:
            raise InputError(video, f"none of its {len(keys.names)} keyframes could be mapped (median "
                             f"{int(np.median(keys.corners))} corners a keyframe): too little texture or motion", _TEXTURE_FIX)
        clock = time.perf_counter()
        report(0.68, "reading the rolling shutter off the map")
        frame_of = dict(zip(keys.names, keys.indices.tolist(), strict=True))
        models, shutter, readout = _unrolled(models, gyro, misfit is not None, size[1], info.fps, frame_of, options.readout_s)
        if options.readout_s and shutter is None:
            warnings.append(f"a rolling-shutter readout of {1000 * options.readout_s:g} ms was given, but {readout['reason']} "
                            "to undo it with: the frames were tracked as filmed")
        seconds["readout"] = time.perf_counter() - clock
        clock = time.perf_counter()
        report(0.7, "placing the keyframes the map left out")
        held = {image.name for model in models for image in model.images.values() if image.has_pose}
        missing = {name: frame for name, frame in frame_of.items() if name not in held}
        relocalised = relocalise(database, missing, models[0], options.tracked_points, shutter)
        seconds["relocalise"] = time.perf_counter() - clock
    clock = time.perf_counter()
    segment_of = np.array(merge_overlapping(models))
    views = key_views(models, relocalised, frame_of, options.tracked_points, shutter)
    cameras = [next(iter(m.cameras.values())) for m in models]
    stride = registration_stride(info.fps, options.register_fps)
    reg = register_frames(video, size, keys, views, cameras, threads, lambda f, m: report(0.7 + 0.28 * f, m), stride, shutter)
    seconds["register"] = time.perf_counter() - clock
    reg.segment = np.where(reg.segment >= 0, segment_of[reg.segment], -1)
    clock = time.perf_counter()
    report(0.98, "following the frames past the map's ends")
    extended, followed_by = extend_past_map(video, size, reg, views, cameras, segment_of, info.fps, gyro,
                                            no_gyro or NO_GYRO, shutter)
    seconds["extend"] = time.perf_counter() - clock
    clock = time.perf_counter()
    report(0.99, "joining models that follow one another")
    joins = join_by_following(video, size, reg, views, models, cameras, segment_of, info.fps, gyro, no_gyro or NO_GYRO,
                              shutter)
    seconds["join"] = time.perf_counter() - clock
    if (followed := followed_warning(extended, info.fps)) is not None:
        warnings.append(followed)
    traj = build_trajectory(reg, info.fps)
    registered = float(np.mean(traj.status != LOST))
    if registered < MIN_REGISTERED:
        spans = traj.spans(LOST)
        raise InputError(video, f"only {100 * registered:.0f}% of frames could be tracked (lost: "
                         f"{_describe(spans)}): too little texture", _TEXTURE_FIX, frame=spans[0][0])
    lens = lens_of(cameras[0]).scaled(info.width, info.height)
    body = undo_stabilisation(video, traj, info.fps)
    if body.record.get("warning"):
        warnings.append(body.record["warning"])
    _write(out, traj, lens, models, segment_of, reg.inliers, body)
    report(1.0, "camera solved")
    return {
        "frames": info.frames, "fps": info.fps, "working_size": list(size), "keyframes": len(keys.names),
        "mapped_keyframes": len(views), "relocalised_keyframes": sorted(relocalised), "blank_frames": len(keys.blank),
        "map_attempts": attempt, "guided_matching": map_options.guided_matching,
        "map_gyro_misfit_deg": _rounded_degrees(misfit), "rolling_shutter": readout, "models": len(models),
        "models_merged": int(np.sum(segment_of != np.arange(len(models)))),
        "solved_fraction": float(np.mean(traj.status == SOLVED)),
        "interpolated_fraction": float(np.mean(traj.status == INTERPOLATED)), "registered_fraction": registered,
        "registration_stride": stride, "lost_spans": traj.spans(LOST), "extended_spans": extended,
        "extended_by": followed_by, "joined_by_following": joins, "segments": traj.segments(),
        "camera": _camera_report(cameras[0], lens, choice), "lens": choice.to_json(lens),
        "K": lens.K.tolist(), "pass_seconds": {k: round(v, 2) for k, v in seconds.items()}, "threads": threads,
        "stabilisation": {"stabilised": info.stabilised, **body.record}, "warnings": warnings,
    }


def key_views(models: list[pycolmap.Reconstruction], relocalised: dict[str, Relocalised], frame_of: dict[str, int],
              limit: int, shutter: RollingShutter | None) -> dict[int, KeyView]:
    """Each placed keyframe's view by video frame: as the first model holding it holds it, and
    the keyframes no model held as relocalised into the main one, whose coordinates the
    calibration aligns. A map unrolled by ``shutter`` keeps its keypoints where a global shutter
    would have seen them; the views hold them where the image does, for KLT to follow."""
    views = {frame_of[name]: KeyView(0, placed.pose, placed.xy, placed.xyz) for name, placed in relocalised.items()}
    for number, model in enumerate(models):
        poses = keyframe_poses(model)
        camera = next(iter(model.cameras.values()))
        for name, (xy, xyz) in keyframe_observations(model, limit).items():
            in_image = shutter.roll(xy, camera, frame_of[name]) if shutter else xy
            views.setdefault(frame_of[name], KeyView(number, poses[name], in_image, xyz))
    return views


def _unrolled(models: list[pycolmap.Reconstruction], gyro: TelemetryStream | None, gyro_turns_with_picture: bool,
              height: int, fps: float, frame_of: dict[str, int], given_s: float | None
              ) -> tuple[list[pycolmap.Reconstruction], RollingShutter | None, dict]:
    """The maps with the rolling shutter undone, the shutter the frames are unrolled by (None:
    left as filmed) and what was decided, for the record. A readout given is used wherever
    there is a gyro; otherwise it is read off the largest map, where the gyro turns with the
    picture (``gyro_check``: a gimbal's or a stabilised picture's does not)."""
    if gyro is None or (given_s is None and not gyro_turns_with_picture):
        why = "no camera gyro in known axes" if gyro is None else "the camera's gyro does not turn with the picture"
        return models, None, {"readout_ms": None, "source": None, "reason": why}
    if given_s is not None:
        record = {"readout_ms": round(1000 * given_s, 2), "source": "given"}
        if given_s == 0:
            return models, None, record
        shutter = RollingShutter(gyro, given_s, height, fps)
        return [unrolled_model(m, shutter, frame_of) for m in models], shutter, record
    fit = fit_readout(models[0], gyro, height, fps, frame_of)
    record = {"readout_ms": round(1000 * fit.readout_s, 2), "source": "map",
              "map_error_px": {f"{1000 * r:g}": e for r, e in fit.error_px.items()}}
    if fit.readout_s == 0:
        return models, None, record
    shutter = RollingShutter(gyro, fit.readout_s, height, fps)
    return [fit.model, *(unrolled_model(m, shutter, frame_of) for m in models[1:])], shutter, record


def _camera_report(camera: pycolmap.Camera, lens: Lens, choice: LensChoice) -> dict:
    """The map's COLMAP camera as the stage reports it."""
    params = dict(zip(camera.params_info.replace(" ", "").split(","), (float(p) for p in camera.params), strict=True))
    return {"model": camera.model.name, "params_at_working_size": params, "estimated": not choice.fixed,
            "lens_source": choice.source, "hfov_deg": lens.hfov_deg()}


def registration_stride(fps: float, register_fps: float = REGISTER_FPS) -> int:
    """Every how many frames PnP places one: about ``register_fps`` of them a second."""
    return max(1, int(round(fps / register_fps)))


def denser(options: KeyframeOptions) -> KeyframeOptions:
    """Keyframes about twice as close: the retry when the map breaks up, as it does where the
    scene is far away (a drone's view) and views far apart share too few triangulable points."""
    return dataclasses.replace(options, max_flow=options.max_flow / 2, max_gap_s=max(options.max_gap_s / 2, options.min_gap_s))


def _mapped(video: str | os.PathLike, size: tuple[int, int], info: VideoInfo, intrinsics: dict | None,
            options: SolveOptions, map_options: MapOptions, check: MapCheck, work: Path, seconds: dict[str, float],
            warnings: list[str], report: Report, token: pycolmap.CancellationToken | None
            ) -> tuple[Keyframes, list[pycolmap.Reconstruction], int, LensChoice, Path, MapOptions]:
    """Passes 1 and 2: keyframes (the board looked for on the way), the lens, and the map
    (``map_or_rematch``); once more with denser keyframes when the map holds too few of them,
    and once more with the lens fixed at a bound when self-calibration left the plausible range
    (a warning says so). The keyframes, the map, which attempt made it, the lens choice, the
    COLMAP database of the keyframes' features, and the options that matched them."""
    board = BoardScan(info) if intrinsics is None else None
    keys = _keyframes(video, size, info, options.keyframes, work / "first", seconds, report, board)
    choice = choose_lens(video, info, intrinsics, board)
    plain = map_options
    models, choice, map_options, images = map_or_rematch(keys, work / "first", choice, info, size, plain, check,
                                                         seconds, report, token)
    attempt = 1
    if _coverage(models, keys) < MIN_MAP_COVERAGE:
        report(0.0, f"the map holds {100 * _coverage(models, keys):.0f}% of the keyframes: again with keyframes closer together")
        attempt = 2
        keys = _keyframes(video, size, info, denser(options.keyframes), work / "denser", seconds, report, None)
        # Plain matching first again: denser keyframes share more of the scene, and a room take whose
        # sparse keyframes only guided matching could map was mapped whole by plain matching here.
        models, choice, map_options, images = map_or_rematch(keys, work / "denser", choice, info, size, plain,
                                                             check, seconds, report, token)
    if models and not choice.fixed:
        held, bounds = held_to_range(lens_of(next(iter(models[0].cameras.values()))))
        if bounds:
            warnings.append(f"self-calibration of the lens ended out of range ({'; '.join(bounds)}); mapped again with "
                            "that lens fixed. Give the lens: camera_intrinsics in take.json, film the ChArUco board "
                            "(docs/charuco-board.md), or use a GoPro the lens table knows")
            choice = LensChoice(held.scaled(info.width, info.height), choice.source, {**choice.details, "held_at": bounds})
            models = _remap(keys, images, MapCamera(held), map_options, seconds, report, token)
    return keys, models, attempt, choice, images / "database.db", map_options


def map_or_rematch(keys: Keyframes, work: Path, choice: LensChoice, info: VideoInfo, size: tuple[int, int],
                   options: MapOptions, check: MapCheck, seconds: dict[str, float], report: Report,
                   token: pycolmap.CancellationToken | None
                   ) -> tuple[list[pycolmap.Reconstruction], LensChoice, MapOptions, Path]:
    """The map of the keyframes in ``work/images``; where it holds too few of them, or the gyro
    says it is bent (``gyro_check``), the same keyframes matched again guided by each pair's
    geometry (``MapOptions.guided_matching``, in ``work/guided``) and the better map kept: one
    the gyro does not call bent before one it does, then the one holding more keyframes. Where
    a performer stands still (most of the protocol) the keyframes' pairs see almost no parallax,
    and plain matching can leave no initial pair that grows past its own points; guided, the
    matches differ enough that a street walk's bent map came out sound. The models, the lens
    choice, the options that made them (later remaps match the same way) and the folder holding
    their database."""
    models, mapped = _lens_map(keys, work, choice, info, size, options, check, seconds, report, token)
    misfit = check.misfit_deg(models, keys)
    if (_coverage(models, keys) >= MIN_MAP_COVERAGE and not bent(misfit)) or options.guided_matching:
        return models, mapped, options, work
    why = (f"turns {misfit:.0f}° away from the camera's gyro between two keyframes" if bent(misfit)
           else f"holds {100 * _coverage(models, keys):.0f}% of the keyframes")
    report(0.0, f"the map {why}: matched again along each pair's geometry")
    guided, rematched = dataclasses.replace(options, guided_matching=True), work / "guided"
    shutil.copytree(work / "images", rematched / "images")
    again, again_mapped = _lens_map(keys, rematched, choice, info, size, guided, check, seconds, report, token)
    if (not bent(check.misfit_deg(again, keys)), _coverage(again, keys)) > (not bent(misfit), _coverage(models, keys)):
        return again, again_mapped, guided, rematched
    return models, mapped, options, work


def _unit_refined(keys: Keyframes, work: Path, models: list[pycolmap.Reconstruction], choice: LensChoice,
                  size: tuple[int, int], options: MapOptions, check: MapCheck, seconds: dict[str, float],
                  report: Report, token: pycolmap.CancellationToken | None
                  ) -> tuple[list[pycolmap.Reconstruction], LensChoice]:
    """A GoPro table lens's map, and the same keyframes mapped again with its focal length
    refined: the one ``keeps_refined`` chooses, by the keyframes each holds, how well each
    reprojects them, whether the two agree and whether the gyro calls either bent.

    The table holds a model's published calibration, and one camera differs from it by a
    percent or two in focal length. Through such a unit a fixed table lens broke one synthetic
    street walk into three pieces (72 % of the frames). On another walk it held 96 % of the
    frames but put the last eight keyframes eight metres off, and so did the unit's own lens:
    a turn towards a plain wall leaves mostly far points, which do not hold a position. The
    broken maps reprojected worse (0.76 px) than the refined map, which held the walk (0.67 px);
    a second map of the same keyframes is a second chance, judged by how well it explains
    them. Refined, the focal length is free to run anywhere on forward walking (a real HERO5
    walk: +600 %), so a refined map is kept only when it stays within MAX_UNIT_FOCAL."""
    table = choice.lens.scaled(*size)
    refined = _remap(keys, work, MapCamera(table, refine_focal=True), options, seconds, report, token)
    moved = lens_of(next(iter(refined[0].cameras.values()))).fx / table.fx - 1.0 if refined else None
    (fixed_keys, fixed_error), (refined_keys, refined_error) = map_quality(models), map_quality(refined)
    maps_agree = agree(camera_poses(refined[0]), camera_poses(models[0])) if models and refined else None
    fixed_misfit, refined_misfit = check.misfit_deg(models, keys), check.misfit_deg(refined, keys)
    kept = keeps_refined(moved, (fixed_keys, fixed_error), (refined_keys, refined_error), maps_agree,
                         (bent(fixed_misfit), bent(refined_misfit)))
    record = {"maps_agree": maps_agree, "keyframes": refined_keys, "error_px": _rounded_error(refined_error),
              "fixed_keyframes": fixed_keys, "fixed_error_px": _rounded_error(fixed_error),
              "gyro_misfit_deg": _rounded_degrees(refined_misfit), "fixed_gyro_misfit_deg": _rounded_degrees(fixed_misfit),
              "focal_moved": None if moved is None else round(moved, 4), "kept": kept}
    return (refined if kept else models), LensChoice(choice.lens, choice.source, {**choice.details, "focal_refined": record})


def keeps_refined(focal_moved: float | None, fixed: tuple[int, float], refined: tuple[int, float],
                  maps_agree: bool | None = None, bent_maps: tuple[bool, bool] = (False, False)) -> bool:
    """Whether the map with the table's focal length refined replaces the fixed one: its focal
    length moved (a fraction; None: no map) within MAX_UNIT_FOCAL, and it holds more keyframes
    or as many with a lower mean reprojection error (``map_quality``'s pairs).

    Where the two maps' largest models disagree (``maps_agree`` False: no similarity carries
    one's shared cameras onto the other's), one of them is bent, and holding more keyframes
    says little about which: a bent map can hold more by bending round them (a street walk's
    refined map held 100 of 122 keyframes against 78 with its scale ten times smaller over
    the board than over the walk). Then the map that explains its keyframes better is kept,
    so long as it holds BENT_MAP_MIN_SHARE of the other's keyframes: a small fragment of a
    broken map reprojects well because it is small. None (too few shared keyframes to
    compare) is judged as agreement. Where the gyro calls one of two disagreeing maps bent
    (``bent_maps``: the fixed one's, the refined one's), the other is kept: the reprojection
    errors of a bent and a sound street walk differed by 0.0003 px."""
    if focal_moved is None or abs(focal_moved) > MAX_UNIT_FOCAL:
        return False
    if maps_agree is False:
        if bent_maps[0] != bent_maps[1]:
            return bent_maps[0]
        if refined[1] < fixed[1]:
            return refined[0] >= BENT_MAP_MIN_SHARE * fixed[0]
        return fixed[0] < BENT_MAP_MIN_SHARE * refined[0]
    return (refined[0], -refined[1]) > (fixed[0], -fixed[1])


def _rounded_degrees(angle: float | None) -> float | None:
    """A gyro misfit for the record (None: the gyro could not judge the map)."""
    return None if angle is None else round(angle, 2)


def _rounded_error(error: float) -> float | None:
    """A map's reprojection error for the record: None for no map (JSON has no infinity)."""
    return round(error, 3) if np.isfinite(error) else None


def _lens_map(keys: Keyframes, work: Path, choice: LensChoice, info: VideoInfo, size: tuple[int, int],
              options: MapOptions, check: MapCheck, seconds: dict[str, float], report: Report,
              token: pycolmap.CancellationToken | None) -> tuple[list[pycolmap.Reconstruction], LensChoice]:
    """The map from the chosen lens, held fixed; to self-calibrate, the map from each prior
    (``lens_choice.PRIORS``, the matches reused) that holds most keyframes and reprojects best,
    and the choice with the prior it started from and what each prior gave."""
    if choice.fixed:
        models = _map(keys, work, MapCamera(choice.lens.scaled(*size)), options, seconds, report, token)
        if choice.source == "profile":
            return _unit_refined(keys, work, models, choice, size, options, check, seconds, report, token)
        return models, choice
    tried, best = [], None
    for number, prior in enumerate(priors(*size)):
        camera = MapCamera(prior, refine=True)
        models = (_map if number == 0 else _remap)(keys, work, camera, options, seconds, report, token)
        registered, error = map_quality(models)
        tried.append({"model": prior.model, "hfov_deg": round(prior.hfov_deg(), 1), "keyframes": registered,
                      "error_px": round(error, 3)})
        if best is None or (registered, -error) > (best[0], -best[1]):
            best = (registered, error, models, prior)
    _, _, models, prior = best
    start = prior.scaled(info.width, info.height)
    return models, LensChoice(start, choice.source, {**choice.details, "prior": rounded(start), "tried": tried})


def _keyframes(video: str | os.PathLike, size: tuple[int, int], info: VideoInfo, options: KeyframeOptions, work: Path,
               seconds: dict[str, float], report: Report, board: BoardScan | None) -> Keyframes:
    """Pass 1: keyframes chosen and written to ``work/images``, the board looked for on the way."""
    clock = time.perf_counter()
    (work / "images").mkdir(parents=True)
    keys = select_keyframes(video, size, work / "images", info.frames, info.fps, options,
                            lambda f, m: report(0.2 * f, m), board)
    seconds["keyframes"] = seconds.get("keyframes", 0.0) + time.perf_counter() - clock
    if board is not None:
        seconds["board"] = board.seconds
    if len(keys.names) < 2:
        raise InputError(video, f"shows almost no texture: {len(keys.blank)} frames had fewer than {MIN_CORNERS} "
                         "corners", _TEXTURE_FIX, frame=int(keys.blank[0]) if len(keys.blank) else None)
    return keys


def _map(keys: Keyframes, work: Path, camera: MapCamera, options: MapOptions, seconds: dict[str, float], report: Report,
         token: pycolmap.CancellationToken | None) -> list[pycolmap.Reconstruction]:
    """Pass 2: the keyframes' map; adds each step's seconds to ``seconds``."""
    models, map_seconds = build_map(work / "images", keys.names, camera, work, options, lambda f, m: report(0.2 + 0.5 * f, m),
                                    token)
    for step, value in map_seconds.items():
        seconds[step] = seconds.get(step, 0.0) + value
    return models


def _remap(keys: Keyframes, work: Path, camera: MapCamera, options: MapOptions, seconds: dict[str, float], report: Report,
           token: pycolmap.CancellationToken | None) -> list[pycolmap.Reconstruction]:
    """Pass 2 again from another camera, on the features and matches ``_map`` left in ``work``."""
    models, spent = map_again(work / "images", keys.names, camera, work, options, lambda f, m: report(0.2 + 0.5 * f, m), token)
    seconds["mapping"] = seconds.get("mapping", 0.0) + spent
    return models


def _coverage(models: list[pycolmap.Reconstruction], keys: Keyframes) -> float:
    """Fraction of the keyframes the largest model holds."""
    return models[0].num_reg_images() / len(keys.names) if models else 0.0


def followed_warning(extended: list[tuple[int, int]], fps: float) -> str | None:
    """What the user is told of the runs of frames ``extend`` followed for WARN_FOLLOWED_S or longer."""
    long_followed = [(a, b) for a, b in extended if (b - a + 1) / fps >= WARN_FOLLOWED_S]
    if not long_followed:
        return None
    return (f"{_describe(long_followed)} were followed past where the map ends, frame to frame, which drifts "
            "(centimetres a second, more towards a blank wall): check the head's path there in the viewport")


def _describe(spans: list[tuple[int, int]], limit: int = 5) -> str:
    text = ", ".join(f"frames {a}-{b}" for a, b in spans[:limit])
    return text + (f" and {len(spans) - limit} more spans" if len(spans) > limit else "")


def _write(out: Path, traj: Trajectory, lens: Lens, models: list[pycolmap.Reconstruction], segment_of: np.ndarray,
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
                     K=lens.K, lens_json=np.array(json.dumps(lens.to_json())), segment=traj.segment,
                     inliers=inliers.astype(np.int32), **extra)
