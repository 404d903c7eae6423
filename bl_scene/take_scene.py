"""A take's camera results in the scene: the animated head camera over its video, and the point cloud."""

from __future__ import annotations

from pathlib import Path

import bpy
import numpy as np

from ..mee_addon import rotations as rot
from ..mee_addon.artefacts import read_calibration, read_import
from ..mee_addon.motion_io import load_motion
from ..mee_addon.similarity import Similarity
from ..mee_addon.tracking.main_segment import main_segment
from ..mee_addon.tracking.ply import read_ply
from .action import write_object_motion
from .keypoint_tracks import find_clip, save_corrections, show_keypoints, show_optimised_motion
from .performer import add_performer

#: OpenCV cameras look down +z with +y down; Blender's look down -z with +y up.
OPENCV_TO_BLENDER_CAMERA = np.diag([1.0, -1.0, -1.0])
SENSOR_WIDTH_MM = 36.0


def _to_world(R_wc: np.ndarray, p_wc: np.ndarray, to_world: Similarity | None) -> tuple[np.ndarray, np.ndarray]:
    if to_world is None:
        return R_wc, p_wc
    return to_world.rotations(R_wc), to_world.points(p_wc)


def add_head_camera(
    R_wc: np.ndarray, p_wc: np.ndarray, K: np.ndarray, size: tuple[int, int],
    clip: bpy.types.MovieClip | None = None, to_world: Similarity | None = None, name: str = "MEE_HeadCamera",
) -> bpy.types.Object:
    """A camera keyed on every video frame, with the video behind it so tracking can be judged by eye."""
    R, p = _to_world(R_wc, p_wc, to_world)
    w, h = size
    data = bpy.data.cameras.new(name)
    data.sensor_fit = "HORIZONTAL"
    data.sensor_width = SENSOR_WIDTH_MM
    data.lens = K[0, 0] / w * SENSOR_WIDTH_MM
    # Blender measures lens shift in units of the image's larger side, y upwards.
    data.shift_x = (w / 2 - K[0, 2]) / max(w, h)
    data.shift_y = (K[1, 2] - h / 2) / max(w, h)
    obj = bpy.data.objects.new(name, data)
    bpy.context.scene.collection.objects.link(obj)
    write_object_motion(obj, p, rot.matrix_to_quat(R @ OPENCV_TO_BLENDER_CAMERA), f"{name}_Action")
    scene = bpy.context.scene
    scene.camera = obj
    scene.render.resolution_x, scene.render.resolution_y = w, h
    if clip is not None:
        data.show_background_images = True
        background = data.background_images.new()
        background.source = "MOVIE_CLIP"
        background.clip = clip
    return obj


def add_point_cloud(path: Path, to_world: Similarity | None = None, name: str = "MEE_Points") -> bpy.types.Object:
    """The tracker's sparse points as a vertex-only mesh, coloured as they were seen."""
    vertices = read_ply(path)
    xyz = np.stack([vertices["x"], vertices["y"], vertices["z"]], axis=1).astype(np.float64)
    if to_world is not None:
        xyz = to_world.points(xyz)
    mesh = bpy.data.meshes.new(name)
    mesh.vertices.add(len(xyz))
    mesh.vertices.foreach_set("co", xyz.astype(np.float32).ravel())
    colours = np.concatenate([np.stack([vertices[c] for c in ("red", "green", "blue")], axis=1) / 255.0, np.ones((len(xyz), 1))], axis=1)
    attribute = mesh.color_attributes.new("Col", "FLOAT_COLOR", "POINT")
    attribute.data.foreach_set("color", colours.astype(np.float32).ravel())
    mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def _replace(name: str) -> None:
    """Remove an earlier result of the same name, so re-running a stage does not stack copies."""
    old = bpy.data.objects.get(name)
    if old is not None:
        for child in list(old.children):
            bpy.data.objects.remove(child)
        bpy.data.objects.remove(old)


def world_from_slam(folder: Path) -> Similarity | None:
    """The calibration's SLAM-to-world similarity, once the calibrate stage has found it."""
    calibration = read_calibration(folder)
    return None if calibration is None else calibration.world_from_slam


def hold_untracked(R_wc: np.ndarray, p_wc: np.ndarray, tracked: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Frames the tracker lost (or solved in other coordinates) keep the nearest tracked pose,
    so the camera pauses there instead of jumping to the origin."""
    if not tracked.any():
        return R_wc, p_wc
    index = np.arange(len(tracked))
    good = index[tracked]
    nearest = good[np.clip(np.searchsorted(good, index), 0, len(good) - 1)]
    before = good[np.clip(np.searchsorted(good, index) - 1, 0, len(good) - 1)]
    nearest = np.where(np.abs(before - index) < np.abs(nearest - index), before, nearest)
    return R_wc[nearest], p_wc[nearest]


def show_camera(folder: Path) -> None:
    """The solved head camera over its video, and the point cloud: in the world once calibrated,
    in SLAM's own coordinates before. The camera turns as the picture did (a stabilised video's
    image, not the camera body), so the footage lines up with the scene behind it."""
    with np.load(folder / "camera.npz") as cam:
        R_wc, p_wc, K = cam["R_wc_image"] if "R_wc_image" in cam else cam["R_wc"], cam["p_wc"], cam["K"]
        tracked = cam["status"] > 0
        if "segment" in cam:  # only the coordinates the calibration aligned: the largest segment
            segment = cam["segment"]
            tracked &= segment == main_segment(segment[tracked])
    R_wc, p_wc = hold_untracked(R_wc, p_wc, tracked)
    video = read_import(folder).video
    to_world = world_from_slam(folder)
    _replace("MEE_HeadCamera")
    _replace("MEE_Points")
    add_head_camera(R_wc, p_wc, K, (video.width, video.height), clip=find_clip(folder), to_world=to_world)
    if (folder / "points.ply").exists():
        add_point_cloud(folder / "points.ply", to_world=to_world)


def show_calibration(folder: Path) -> None:
    """The calibration's plots as images for the panel, and the camera moved into the world."""
    calibration = read_calibration(folder)
    for name in calibration.plots if calibration else []:
        image = bpy.data.images.load(str(folder / name), check_existing=True)
        image.reload()
    if (folder / "camera.npz").exists():
        show_camera(folder)


def show_estimated_motion(folder: Path) -> None:
    """The estimated motion as the performer's action."""
    _replace("MEE_Estimated")
    contacts = None
    if (folder / "contacts_est.npz").exists():
        with np.load(folder / "contacts_est.npz") as data:
            contacts = data["contact_prob"]
    add_performer(load_motion(folder / "motion_est.npz"), name="MEE_Estimated", contacts=contacts)


#: What to put in the scene when a stage has run, by stage name.
STAGE_RESULTS = {"slam": show_camera, "calibrate": show_calibration, "estimate": show_estimated_motion,
                 "keypoints": show_keypoints, "optimise": show_optimised_motion}
#: What to write from the scene into the take before a stage runs: the animator's marker corrections.
STAGE_PREPARATIONS = {"optimise": save_corrections}
