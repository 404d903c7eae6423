"""FBX, glTF and USD export of the performer, written atomically.

Each exporter writes to a temporary file beside the target, which replaces the target only
once the exporter has finished, so a failed export never leaves a truncated file that a
pipeline would pick up.
"""

from __future__ import annotations

import os
from pathlib import Path

import bpy

from ..mee_addon.atomic import atomic_path, check_writable_dir
from ..mee_addon.errors import OutputError
from .performer import add_performer, motion_from_source

FORMATS = {"fbx": ".fbx", "glb": ".glb", "usd": ".usd"}


def _select_only(objects: list[bpy.types.Object]) -> None:
    for obj in bpy.context.view_layer.objects:
        obj.select_set(obj in objects)
    bpy.context.view_layer.objects.active = objects[0]


def _run_exporter(fmt: str, path: Path) -> None:
    if fmt == "fbx":
        # Leaf bones would add joints that no other format has; keep the skeleton as built.
        bpy.ops.export_scene.fbx(
            filepath=str(path), use_selection=True, add_leaf_bones=False, bake_anim=True,
            bake_anim_use_nla_strips=False, bake_anim_use_all_actions=False, bake_anim_simplify_factor=0.0,
        )
    elif fmt == "glb":
        bpy.ops.export_scene.gltf(
            filepath=str(path), export_format="GLB", use_selection=True, export_animations=True,
            export_force_sampling=True, export_optimize_animation_size=False,
        )
    else:
        bpy.ops.wm.usd_export(filepath=str(path), selected_objects_only=True, export_animation=True)


def export_performer(armature: bpy.types.Object, path: str | os.PathLike, fmt: str | None = None) -> Path:
    """Export the armature and its children to ``path``; the format follows the extension unless given."""
    target = Path(path)
    fmt = fmt or target.suffix.lower().lstrip(".")
    if fmt not in FORMATS:
        raise OutputError(f"cannot export '{target.name}': choose .fbx, .glb or .usd")
    if target.suffix.lower() != FORMATS[fmt]:
        target = target.with_suffix(FORMATS[fmt])
    _select_only([armature, *armature.children])
    with atomic_path(target) as tmp:
        try:
            _run_exporter(fmt, tmp)
        except RuntimeError as exc:
            raise OutputError(f"the {fmt.upper()} exporter failed for {target}: {exc}") from exc
    return target


def export_source(source: str | os.PathLike, out: str | os.PathLike, fmt: str) -> Path:
    """A BVH clip or a take folder, through a performer in the current scene, to one file."""
    motion = motion_from_source(source)
    target = Path(out)
    check_writable_dir(target)  # fail on the output path before building anything
    return export_performer(add_performer(motion, name=Path(source).stem[:48] or "MEE_Performer"), target, fmt)
