"""A motion becomes a performer in the scene: armature, body, and one action."""

from __future__ import annotations

import os
from pathlib import Path

import bpy

from ..mee_addon.bvh import read_bvh
from ..mee_addon.errors import InputError
from ..mee_addon.motion import Motion
from ..mee_addon.motion_io import take_motion
from ..mee_addon.retarget import retarget
from .action import write_motion
from .armature import build_armature
from .body_mesh import build_body_mesh


def add_performer(motion: Motion, name: str = "MEE_Performer") -> bpy.types.Object:
    armature = build_armature(motion.skeleton, name)
    build_body_mesh(armature, motion.skeleton)
    write_motion(armature, motion, name=f"{name}_Action")
    bpy.context.scene.frame_set(bpy.context.scene.frame_start)
    return armature


def motion_from_source(source: str | os.PathLike) -> Motion:
    """A BVH file (retargeted onto the SMPL-like skeleton) or a take folder's latest motion."""
    path = Path(source)
    if path.is_dir():
        return take_motion(path)
    if path.suffix.lower() == ".bvh":
        return retarget(read_bvh(path))
    raise InputError(path, "is neither a BVH file nor a take folder", "Pass a .bvh file or a take folder")
