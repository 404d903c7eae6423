"""FBX, glTF, USD and BVH export of the performer, written atomically.

Each exporter writes to a temporary file beside the target, which replaces the target only
once the exporter has finished, so a failed export never leaves a truncated file that a
pipeline would pick up. A preset (``export_presets``) sets the target tool's axes, units and
leaf bones; moving the travel off the hips happens on a copy of the rig (``root_motion``).
BVH is written by the engine's writer from the pose Blender evaluates, Y up in centimetres
as BVH readers expect (Blender's own BVH exporter writes its Z-up armature space).
"""

from __future__ import annotations

import os
from pathlib import Path

import bpy

from ..mee_addon.atomic import atomic_path, check_writable_dir
from ..mee_addon.bvh import write_bvh
from ..mee_addon.errors import OutputError
from ..mee_addon.export_presets import ROOT_MOTION, ExportPreset, preset_named
from .armature_motion import armature_motion
from .performer import add_performer, motion_from_source
from .root_motion import export_copy, move_travel

FORMATS = {"fbx": ".fbx", "glb": ".glb", "usd": ".usd", "bvh": ".bvh"}


def _select_only(objects: list[bpy.types.Object]) -> None:
    for obj in bpy.context.view_layer.objects:
        obj.select_set(obj in objects)
    bpy.context.view_layer.objects.active = objects[0]


def _run_exporter(fmt: str, path: Path, armature: bpy.types.Object, preset: ExportPreset | None) -> None:
    if fmt == "fbx":
        # Leaf bones would add joints that no other format has; keep the skeleton as built.
        options = {"add_leaf_bones": False, **(preset.fbx() if preset else {})}
        bpy.ops.export_scene.fbx(
            filepath=str(path), use_selection=True, bake_anim=True, bake_anim_use_nla_strips=False,
            bake_anim_use_all_actions=False, bake_anim_simplify_factor=0.0, **options,
        )
    elif fmt == "glb":
        # What the rig shows, not every action the file holds: Blender 4.2's exporter also merges
        # every other armature action into the active one when the scene has one armature,
        # unless told not to (an in-place export carried the original rig's travel).
        bpy.ops.export_scene.gltf(
            filepath=str(path), export_format="GLB", use_selection=True, export_animations=True,
            export_animation_mode="ACTIVE_ACTIONS", export_anim_single_armature=False,
            export_force_sampling=True, export_optimize_animation_size=False, **(preset.gltf() if preset else {}),
        )
    elif fmt == "usd":
        bpy.ops.wm.usd_export(filepath=str(path), selected_objects_only=True, export_animation=True,
                              **(_usd_options(preset) if preset else {}))
    else:
        write_bvh(path, armature_motion(armature))


def usd_converts_units() -> bool:
    """Whether this Blender's USD exporter can write another unit than metres (4.2's cannot)."""
    return "convert_scene_units" in bpy.ops.wm.usd_export.get_rna_type().properties.keys()


def _usd_options(preset: ExportPreset) -> dict:
    """The preset's USD settings, less the unit conversion where the exporter has none (it
    then writes metres, which is all such a preset may ask for: ``export_performer`` refuses
    the others first)."""
    options = preset.usd()
    if not usd_converts_units():
        del options["convert_scene_units"]
    return options


def export_performer(armature: bpy.types.Object, path: str | os.PathLike, fmt: str | None = None,
                     preset: str | None = None, root_motion: str | None = None) -> Path:
    """Export the armature and its children to ``path``; the format follows the extension unless
    given, the axes, units and leaf bones follow ``preset`` (None: Blender's), and the travel
    ``root_motion`` (default: the preset's, else left on the hips)."""
    target = Path(path)
    fmt = fmt or target.suffix.lower().lstrip(".")
    if fmt not in FORMATS:
        raise OutputError(f"cannot export '{target.name}': choose .fbx, .glb, .usd or .bvh")
    try:
        chosen = preset_named(preset)
    except KeyError as exc:
        raise OutputError(f"cannot export '{target.name}': {exc.args[0]}") from None
    travel = root_motion or (chosen.root_motion if chosen else "pelvis")
    if travel not in ROOT_MOTION:
        raise OutputError(f"cannot export '{target.name}': no root motion '{travel}'; choose {', '.join(ROOT_MOTION)}")
    if target.suffix.lower() != FORMATS[fmt]:
        target = target.with_suffix(FORMATS[fmt])
    if fmt == "usd" and chosen and chosen.centimetres and not usd_converts_units():
        raise OutputError(f"cannot export '{target.name}' with the {chosen.label} preset: this Blender's USD exporter "
                          f"writes metres only (Blender {bpy.app.version_string}; unit conversion came with later "
                          f"versions), and {chosen.label} expects centimetres. Export FBX with the preset, which "
                          "declares its unit, or USD in metres (the Unity preset, or none)")
    if travel == "pelvis":
        _write(fmt, target, armature, list(armature.children), chosen)
    else:
        with export_copy(armature) as (rig, children):
            move_travel(rig, travel)
            _write(fmt, target, rig, children, chosen)
    return target


def _write(fmt: str, target: Path, armature: bpy.types.Object, children: list[bpy.types.Object],
           preset: ExportPreset | None) -> None:
    _select_only([armature, *children])
    with atomic_path(target) as tmp:
        try:
            _run_exporter(fmt, tmp, armature, preset)
        except RuntimeError as exc:
            raise OutputError(f"the {fmt.upper()} exporter failed for {target}: {exc}") from exc


def export_source(source: str | os.PathLike, out: str | os.PathLike, fmt: str, preset: str | None = None,
                  root_motion: str | None = None) -> Path:
    """A BVH clip or a take folder, through a performer in the current scene, to one file."""
    motion = motion_from_source(source)
    target = Path(out)
    check_writable_dir(target)  # fail on the output path before building anything
    performer = add_performer(motion, name=Path(source).stem[:48] or "MEE_Performer")
    return export_performer(performer, target, fmt, preset, root_motion)
