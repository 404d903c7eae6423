"""The demo: the bundled real clip as an animated performer, saved and exported in every format."""

from __future__ import annotations

import os
from pathlib import Path

import bpy

from ..mee_addon.atomic import atomic_path, check_writable_dir
from ..mee_addon.progress import Report, silent
from .export import FORMATS, export_performer
from .performer import add_performer, motion_from_source


def save_blend(path: Path) -> Path:
    with atomic_path(path) as tmp:
        tmp.unlink()  # an existing file would make Blender keep a .blend1 backup of it
        bpy.ops.wm.save_as_mainfile(filepath=str(tmp), copy=True, check_existing=False)
    return path


def run_demo(bvh: str | os.PathLike, out_dir: str | os.PathLike, report: Report = silent) -> dict[str, str]:
    out = Path(out_dir)
    check_writable_dir(out / "demo.blend")
    report(0.0, "retargeting")
    motion = motion_from_source(bvh)
    bpy.ops.wm.read_homefile(use_empty=True)
    performer = add_performer(motion, name="MEE_Performer")
    report(0.3, "saving .blend")
    files = {"blend": str(save_blend(out / "demo.blend"))}
    for n, fmt in enumerate(FORMATS, start=1):
        report(0.3 + 0.7 * n / (len(FORMATS) + 1), f"exporting {fmt}")
        files[fmt] = str(export_performer(performer, out / f"demo{FORMATS[fmt]}", fmt))
    report(1.0, "done")
    return {"frames": motion.num_frames, "fps": motion.fps, **files}
