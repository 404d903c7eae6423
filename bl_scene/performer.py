"""A motion becomes a performer in the scene: armature, body, and one action."""

from __future__ import annotations

import os
from pathlib import Path

import bpy
import numpy as np

from ..mee_addon.bvh import read_bvh
from ..mee_addon.errors import InputError
from ..mee_addon.motion import Motion
from ..mee_addon.motion_io import take_motion
from ..mee_addon.retarget import retarget
from .action import write_motion
from .armature import build_armature
from .body_mesh import build_body_mesh

#: Custom properties on the armature carrying each foot's contact probability over time.
CONTACT_PROPS = ("mee_contact_left", "mee_contact_right")


def add_performer(motion: Motion, name: str = "MEE_Performer", contacts: np.ndarray | None = None) -> bpy.types.Object:
    """Armature, body and action; ``contacts`` (T, 2) become keyed custom properties, so
    animators can see and edit where the feet were planted in the Graph Editor."""
    armature = build_armature(motion.skeleton, name)
    build_body_mesh(armature, motion.skeleton)
    extra = []
    if contacts is not None:
        for k, prop in enumerate(CONTACT_PROPS):
            armature[prop] = 0.0
            armature.id_properties_ui(prop).update(min=0.0, max=1.0, description="Foot contact probability (MEE)")
            extra.append((f'["{prop}"]', 0, "Foot Contacts", np.asarray(contacts[:, k], dtype=np.float64)))
    write_motion(armature, motion, name=f"{name}_Action", extra=extra)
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
