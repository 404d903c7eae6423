"""A short head-camera clip with known poses: the bundled walk, seen from the head, in a synthetic room.

The benchmark and the tests need a few seconds of realistic head motion without the minute
of calibration protocol that a full ``synth`` take opens with; this renders just that.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from ..data import looped_demo_motion
from ..motion import resample_motion
from . import protocol as proto
from . import stabilise
from .head_camera import camera_path
from .render import intrinsics, render_video
from .rig import HFOV_DEG, IMAGE_SIZE
from .session import fit_in_room


@dataclass(frozen=True)
class DemoClip:
    R_wc: np.ndarray  # (N, 3, 3) true camera-to-world rotations of the camera body
    p_wc: np.ndarray  # (N, 3) true camera centres
    K: np.ndarray
    R_wc_image: np.ndarray  # (N, 3, 3) the picture's, different from R_wc when stabilised


def render_demo_clip(out: str | os.PathLike, seconds: float, seed: int = 0, textured: bool = True,
                     skip_s: float = 0.0, stabilisation: str = "off", fps: float = proto.FPS) -> DemoClip:
    """Render ``seconds`` of the walk (from ``skip_s`` into it) to the MP4 ``out`` at ``fps``,
    stabilised as ``stabilisation`` (``synth.stabilise.MODES``) says.

    The room is confetti (``textures.confetti``), or flat colours without ``textured``: this
    clip tests tracking's mechanics (merging, lost spans, layouts, rates, repeatability), which
    need every part of the view trackable. How tracking fares on surfaces like real ones is
    what the synthetic takes and ``scripts/street_accuracy.py`` measure."""
    motion = proto.place_clip(resample_motion(looped_demo_motion(skip_s + seconds), fps))
    session = proto.Session(motion, 0)
    room = fit_in_room(session, seed, "bundled walk", textured=textured, confetti=True)
    first = int(round(skip_s * motion.fps))
    pos, rots = session.motion.global_transforms()
    head = motion.skeleton.index("head")
    times = proto.PERFORMANCE_START_S + np.arange(motion.num_frames) / motion.fps  # camera on the head
    camera = camera_path(pos[first:, head], rots[first:, head], times[first:], np.zeros(3))
    K = intrinsics(IMAGE_SIZE, HFOV_DEG)
    image = stabilise.stabilised_camera(camera.R_wc, motion.fps, stabilisation)
    render_video(room, K, image.R_wc_image, camera.p_wc, IMAGE_SIZE, out, fps=motion.fps)
    stabilise.write_telemetry(out, stabilisation, camera.R_wc, image.image_from_body, motion.fps)
    return DemoClip(camera.R_wc, camera.p_wc, K, image.R_wc_image)
