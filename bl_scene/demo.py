"""The demo: a synthetic capture of the bundled clip, imported, with its performer, saved and exported.

Until motion estimation lands, the performer plays the take's ground truth (the protocol,
then the clip), in step with the head-camera video loaded as a Movie Clip.
"""

from __future__ import annotations

import os
from pathlib import Path

import bpy

from ..mee_addon.atomic import atomic_path, check_writable_dir
from ..mee_addon.motion_io import load_motion
from ..mee_addon.progress import Report, silent
from ..mee_addon.stages import STAGES
from ..mee_addon.synth.session import synthesise
from .export import FORMATS, export_performer
from .performer import add_performer


def save_blend(path: Path) -> Path:
    with atomic_path(path) as tmp:
        tmp.unlink()  # an existing file would make Blender keep a .blend1 backup of it
        bpy.ops.wm.save_as_mainfile(filepath=str(tmp), copy=True, check_existing=False)
    return path


def run_demo(bvh: str | os.PathLike, out_dir: str | os.PathLike, report: Report = silent) -> dict[str, str]:
    out = Path(out_dir)
    check_writable_dir(out / "demo.blend")
    take = out / "demo_take"
    synthesise(bvh, take, seed=0, report=lambda f, m: report(0.7 * f, f"synthesising: {m}"))
    STAGES["import"](take, silent)
    report(0.75, "building the scene")
    bpy.ops.wm.read_homefile(use_empty=True)
    motion = load_motion(take / "gt.npz")
    performer = add_performer(motion, name="MEE_Performer")
    clip = bpy.data.movieclips.load(str((take / "head.mp4").resolve()))
    bpy.context.scene.active_clip = clip
    files = {"take": str(take), "blend": str(save_blend(out / "demo.blend"))}
    for n, fmt in enumerate(FORMATS, start=1):
        report(0.8 + 0.2 * n / (len(FORMATS) + 1), f"exporting {fmt}")
        files[fmt] = str(export_performer(performer, out / f"demo{FORMATS[fmt]}", fmt))
    report(1.0, "done")
    return {"frames": motion.num_frames, "fps": motion.fps, **files}
