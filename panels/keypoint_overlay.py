"""The viewport overlay: looking through the head camera, the current motion's wrists beside the
hand keypoints, coloured by source (``mee_addon.keypoints.overlay``).

The points are computed by ``points_now`` apart from the drawing, so tests check them in
background Blender, where nothing is drawn. Take data is read once per change of the files
(keypoints.json, the motion shown) and kept, so drawing costs a lookup a frame.
"""

from __future__ import annotations

from pathlib import Path

import bpy

from ..bl_scene.keypoint_tracks import OPTIMISED, PERFORMER
from ..mee_addon.errors import InputError
from ..mee_addon.keypoints.overlay import COLOURS, OverlayPoint, overlay_points
from ..operators.import_take import TAKE_PROP

_cache: dict[str, tuple] = {}
_handle = None
#: Drawn in the 3D view's main region, in world space, after the scene.
REGION, DRAW_STAGE = "WINDOW", "POST_VIEW"


def _take_data(folder: Path, motion_file: str):
    from ..mee_addon.keypoints.head_view import read_head_view
    from ..mee_addon.keypoints.schema import read_keypoints
    from ..mee_addon.motion_io import load_motion
    from ..mee_addon.skeleton import WRISTS

    files = [folder / "keypoints.json", folder / motion_file, folder / "camera.npz", folder / "calibration.json"]
    stamp = tuple(f.stat().st_mtime_ns if f.exists() else 0 for f in files)
    key = f"{folder}|{motion_file}"
    if key not in _cache or _cache[key][0] != stamp:
        if not all(stamp):
            return None
        wrists = load_motion(folder / motion_file).joint_positions()[:, list(WRISTS)]
        _cache[key] = (stamp, read_head_view(folder), read_keypoints(folder / "keypoints.json"), wrists)
    return _cache[key][1:]


def points_now(scene: bpy.types.Scene) -> list[OverlayPoint]:
    """What the overlay shows at the scene's current frame (video frame = scene frame - 1)."""
    take = scene.get(TAKE_PROP)
    if not take:
        return []
    performer = bpy.data.objects.get(PERFORMER)
    shown = performer.animation_data.action if performer and performer.animation_data else None
    motion_file = "motion_opt.npz" if shown is not None and shown.name == OPTIMISED else "motion_est.npz"
    try:
        data = _take_data(Path(take), motion_file)
    except InputError:
        return []
    if data is None:
        return []
    view, keypoints, wrists = data
    return overlay_points(view, keypoints, wrists, scene.frame_current - 1)


def _draw() -> None:
    import gpu
    from gpu_extras.batch import batch_for_shader

    points = points_now(bpy.context.scene)
    if not points:
        return
    shader = gpu.shader.from_builtin("POINT_UNIFORM_COLOR")
    gpu.state.point_size_set(10.0)
    for kind, colour in COLOURS.items():
        coords = [tuple(p.position) for p in points if p.kind == kind]
        if coords:
            shader.uniform_float("color", colour)
            batch_for_shader(shader, "POINTS", {"pos": coords}).draw(shader)


def register() -> None:
    global _handle
    if not bpy.app.background and _handle is None:
        _handle = bpy.types.SpaceView3D.draw_handler_add(_draw, (), REGION, DRAW_STAGE)


def unregister() -> None:
    global _handle
    if _handle is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_handle, REGION)
        _handle = None
    _cache.clear()
