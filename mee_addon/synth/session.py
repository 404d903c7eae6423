"""``synth``: a whole synthetic capture session from a BVH clip, written as a take folder.

What a performer wearing two watches and a head camera would record while following the
calibration protocol and then performing the clip: two SensorLog CSVs, the head camera's
MP4, ``take.json`` naming them, and ``gt.npz`` with everything the real world would not tell
us (true motion, camera poses, mounting, reference frames, clocks). The folder appears
whole or not at all.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
import tempfile
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np

from .. import atomic
from ..bvh import read_bvh
from ..errors import InputError
from ..motion import resample_motion
from ..progress import Report, silent
from ..protocol import BOARD
from ..retarget import retarget
from ..take import TakeSpec, write_take
from . import performer, props, stabilise
from . import protocol as proto
from .camera_effects import NONE, CameraEffects
from .head_camera import camera_path, mark_poses
from .lenses import GOPRO_MODEL, LENSES, unit_lens
from .render import render_video
from .room import ROOM_SIZE_M, Room
from .scene import Scene
from .street import Street
from .timeline import SEGMENTS
from .watches import device_world_poses, draw_truth, write_watch

#: The worlds a take can be filmed in: a furnished room, or a street outdoors.
SCENES = ("room", "street")
#: Keep the performer this far from walls and furniture (metres).
CLEARANCE_M = 0.6
MAX_ROOM_GROWTH_M = 12
#: Capsules this far (degrees) outside the lens's field of view may still reach it: the
#: rolling shutter turns rows by the camera's rotation during the readout.
_CULL_MARGIN_DEG = 5.0


def _fits(path_xy: np.ndarray, room: Room) -> bool:
    path_xy = room.in_room_axes(path_xy)
    half = room.size[:2] / 2 - CLEARANCE_M
    if np.any(np.abs(path_xy) > half):
        return False
    for box in room.boxes:
        lo, hi = box.lo[:2] - CLEARANCE_M / 2, box.hi[:2] + CLEARANCE_M / 2
        if np.any(np.all((path_xy > lo) & (path_xy < hi), axis=1)):
            return False
    return True


def fit_in_room(session: proto.Session, seed: int, bvh: str, *, textured: bool = True, confetti: bool = False) -> Room:
    """A room of the seed's layout, turned about the board so that the performance keeps clear
    of walls and furniture; rooms grow a metre at a time for long walks. The room turns, not
    the performer: the performance follows the protocol as it was recorded, without a spin.
    ``textured`` and ``confetti`` choose its paint, as in ``Room.generate``."""
    width, depth, height = ROOM_SIZE_M
    path = session.motion.root_translation[session.performance_start:, :2]
    for grow in range(MAX_ROOM_GROWTH_M + 1):
        room = Room.generate(seed, textured=textured, confetti=confetti, size=(width + grow, depth + grow, height))
        for angle in np.radians(np.r_[0:360:15]):
            if _fits(path, turned := room.turned(float(angle))):
                return turned
    travel = np.ptp(path, axis=0)
    raise InputError(
        bvh,
        f"the clip travels {travel[0]:.1f} m x {travel[1]:.1f} m, more than a synthetic room of up to "
        f"{width + MAX_ROOM_GROWTH_M:.0f} m x {depth + MAX_ROOM_GROWTH_M:.0f} m has clear floor for",
        "Use a shorter clip, or cut it with a BVH editor",
    )


def street_path(root_xy: np.ndarray) -> np.ndarray:
    """Everywhere the street must leave free: the performer's whole path and the table."""
    lo, hi = props.TABLE_FOOTPRINT
    return np.concatenate([root_xy, [[lo[0], lo[1]], [lo[0], hi[1]], [hi[0], lo[1]], [hi[0], hi[1]]]])


def build_scene(scene: str, seed: int, session: proto.Session, bvh: str) -> Scene:
    """The world of the take: a room turned to fit the performance, or a street laid along its
    path; the board on its table at the origin in either."""
    if scene == "room":
        world: Scene = fit_in_room(session, seed, bvh)
    else:
        world = Street.lay_out(seed, street_path(session.motion.root_translation[:, :2]), bvh)
    return dataclasses.replace(world, surfaces=world.surfaces + tuple(props.surfaces(seed)))


def scene_from_ground_truth(gt: dict) -> Scene:
    """The very scene a synthetic take was filmed in, from its ``gt.npz``."""
    seed = int(gt["scene_seed"])
    if str(gt["scene"]) == "room":
        world: Scene = Room.generate(seed, size=tuple(gt["room_size"])).turned(float(gt["room_yaw"]))
    else:
        world = Street.lay_out(seed, street_path(gt["root_translation"][:, :2]))
    return dataclasses.replace(world, surfaces=world.surfaces + tuple(props.surfaces(seed)))


def _check_choice(what: str, value: str, choices) -> None:
    if value not in choices:
        raise InputError(None, f"{what} {value!r} is not one of {', '.join(choices)}", "Pick one of those")


def synthesise(bvh: str | os.PathLike, out: str | os.PathLike, seed: int = 0, report: Report = silent,
               stabilisation: str = "off", fps: float = proto.FPS, scene: str = "room", lens: str = "pinhole",
               effects: CameraEffects = NONE) -> dict:
    """Write the take folder ``out`` for the clip ``bvh``; returns a summary of what it holds.

    ``stabilisation`` is one of ``stabilise.MODES``: the picture from a smoothed virtual camera,
    with or without the telemetry that says how it turned. ``fps`` is the camera's frame rate
    (GoPros film at 24 to 240); the watches sample at their own ~30 Hz whatever it is.
    ``scene`` is one of ``SCENES``; ``lens`` one of ``lenses.LENSES``, which only the ground
    truth names (a user's take does not say its lens); ``effects`` what the camera does to
    the picture besides its lens (``camera_effects``: ``NONE``, ``GOPRO``).
    """
    stabilise.check_mode(stabilisation)
    _check_choice("scene", scene, SCENES)
    _check_choice("lens", lens, LENSES)
    camera_lens = unit_lens(lens, seed)
    rng = np.random.default_rng(seed)
    clip = resample_motion(retarget(read_bvh(bvh)), fps)
    session = proto.build_session(clip, rng)
    world = build_scene(scene, seed, session, str(bvh))
    motion = session.motion
    times = session.times
    pos, rots = motion.global_transforms()
    names = motion.skeleton.names
    head = names.index("head")
    camera = camera_path(pos[:, head], rots[:, head], times, props.BOARD_ORIGIN)
    image = stabilise.stabilised_camera(camera.R_wc, motion.fps, stabilisation)
    body = performer.in_view(performer.capsules(pos, names), image.R_wc_image, camera.p_wc,
                             math.radians(camera_lens.diagonal_fov_deg() / 2 + _CULL_MARGIN_DEG))
    wall_start = datetime(2026, 5, 1, 10, 0, tzinfo=UTC) + timedelta(minutes=seed % 10_000)

    target = Path(out).expanduser().resolve()
    atomic.check_writable_dir(target)
    if target.exists() and any(target.iterdir()) and not (target / "take.json").exists():
        raise InputError(target, "exists and is not a take folder", "Choose a new or empty folder for the take")
    work = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".partial", dir=target.parent))
    os.chmod(work, 0o755)  # mkdtemp's folders are private; a take is for sharing
    try:
        truths = {side: draw_truth(side, rng) for side in ("left", "right")}
        for n, (side, truth) in enumerate(truths.items()):
            wrist = names.index(f"{side}_wrist")
            dev_rot, dev_pos = device_world_poses(pos[:, wrist], rots[:, wrist], truth, times, props.BOARD_ORIGIN)
            write_watch(work / f"watch_{side}.csv", truth, dev_rot, dev_pos, motion.fps, wall_start, rng, separator=",;"[n])
        report(0.02, "rendering the head camera")
        frames = render_video(
            world, camera_lens, image.R_wc_image, camera.p_wc, work / "head.mp4", fps=motion.fps, arms_seq=body,
            progress=lambda f, m: report(0.02 + 0.96 * f, m), effects=effects,
        )
        stabilise.write_telemetry(work / "head.mp4", stabilisation, camera.R_wc, image.image_from_body, motion.fps,
                                  p_wc=camera.p_wc, seed=seed, device=GOPRO_MODEL if lens == "wide" else stabilise.DEVICE)
        _write_ground_truth(work / "gt.npz", session, pos, rots, camera, camera_lens, truths, scene, seed, world, image)
        write_take(work, TakeSpec(
            watch_left="watch_left.csv", watch_right="watch_right.csv", video="head.mp4", camera_start_wall_time=wall_start,
            board=BOARD, hand_detector="skin_colour",  # the renderer's hands are flat skin colour
            extra={"created_by": "mee_addon synth", "source_bvh": Path(bvh).name, "seed": seed, "fps": motion.fps,
                   "frames": frames, "ground_truth": "gt.npz", "stabilisation": stabilisation, "scene": scene,
                   "ground_truth_lens": {"preset": lens, **camera_lens.to_json()}},
        ))
        _replace_folder(work, target)
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise
    report(1.0, "done")
    return {"take": str(target), "frames": frames, "duration_s": frames / motion.fps,
            "performance_start_frame": session.performance_start, "scene": scene, "lens": lens}


def _write_ground_truth(path, session, pos, rots, camera, lens, truths, scene, seed, world, image) -> None:
    motion = session.motion
    skel = motion.skeleton
    head = skel.index("head")
    mark_R, mark_p = mark_poses(props.BOARD_ORIGIN)
    per_watch = {}
    for side, t in truths.items():
        per_watch.update({
            f"{side}_R_wrist_device": t.R_wrist_device, f"{side}_device_in_wrist": t.device_in_wrist,
            f"{side}_R_ref_world": t.R_ref_world, f"{side}_motion_clock_at_video_zero": np.array(t.motion_clock_at_video_zero),
            f"{side}_wall_clock_error_s": np.array(t.wall_clock_error_s),
        })
    room = {"room_size": world.size, "room_yaw": np.array(world.yaw)} if scene == "room" else {}
    atomic.write_npz(
        path,
        names=np.array(skel.names), parents=np.array(skel.parents), offsets=skel.offsets, fps=np.array(motion.fps),
        root_translation=motion.root_translation, local_rotations=motion.local_rotations,
        joint_positions=pos, time_s=session.times, performance_start=np.array(session.performance_start),
        performance_heading=np.array(session.heading), performance_start_xy=session.start_xy,
        head_pos=pos[:, head], head_rot=rots[:, head],
        camera_R_wc=camera.R_wc, camera_p_wc=camera.p_wc, camera_on_head=camera.on_head, K=lens.K,
        lens_json=np.array(json.dumps(lens.to_json())),
        image_R_wc=image.R_wc_image, image_from_body=image.image_from_body,
        image_size=np.array((lens.width, lens.height)), board_origin=props.BOARD_ORIGIN, mark_R_wc=mark_R, mark_p_wc=mark_p,
        segment_names=np.array(list(SEGMENTS)), segment_times=np.array(list(SEGMENTS.values())),
        scene=np.array(scene), scene_seed=np.array(seed), **room, **per_watch,
    )


def _replace_folder(new: Path, target: Path) -> None:
    """Swap ``new`` in for ``target``; an old take is removed only once the new one is in place."""
    if not target.exists() or not any(target.iterdir()):
        if target.exists():
            target.rmdir()
        os.replace(new, target)
        return
    old = target.with_name(f".{target.name}.old")
    shutil.rmtree(old, ignore_errors=True)
    os.replace(target, old)
    os.replace(new, target)
    shutil.rmtree(old, ignore_errors=True)
