"""Export the active performer (armature, body and action) as FBX, glTF binary, USD or BVH."""

import time
from pathlib import Path

import bpy
from bpy.props import EnumProperty, StringProperty
from bpy_extras.io_utils import ExportHelper

from ..bl_scene.armature import JOINTS_PROP
from ..bl_scene.export import FORMATS, export_performer
from ..mee_addon.errors import OutputError
from ..mee_addon.export_presets import PRESETS

ROOT_MOTION_ITEMS = [
    ("preset", "As the Preset Says", "On a root bone for Unreal, on the hips otherwise"),
    ("pelvis", "On the Hips", "The travel stays on the pelvis, as captured"),
    ("in_place", "In Place", "The travel removed: the hips stay over the first frame's spot"),
    ("root_bone", "Root Bone", "The travel on a new 'root' bone at the floor, parent of the pelvis"),
]


#: The scene's last export as the panel shows it: file, preset and time.
LAST_EXPORT_PROP = "mee_last_export"


def active_performer(context) -> bpy.types.Object | None:
    """The armature this add-on built that is active, or whose body mesh is."""
    obj = context.active_object
    if obj is not None and obj.type != "ARMATURE" and obj.parent is not None:
        obj = obj.parent
    return obj if obj is not None and JOINTS_PROP in obj else None


class MEE_OT_export_performer(bpy.types.Operator, ExportHelper):
    """Export the active performer for other tools: FBX, glTF binary (.glb) or USD"""

    bl_idname = "mee.export_performer"
    bl_label = "Export Performer"

    filename_ext = ".fbx"
    filter_glob: StringProperty(default="*.fbx;*.glb;*.usd;*.bvh", options={"HIDDEN"})
    file_format: EnumProperty(
        name="Format",
        items=[("fbx", "FBX", "Autodesk FBX"), ("glb", "glTF Binary", "glTF 2.0, one .glb file"),
               ("usd", "USD", "Universal Scene Description"), ("bvh", "BVH", "Biovision motion, Y up, centimetres")],
        default="fbx",
    )
    preset: EnumProperty(
        name="Target",
        description="Axes, units, leaf bones and root motion for the tool that will read the file",
        items=[("blender", "Blender", "Blender's own axes and units"),
               *((key, p.label, p.description) for key, p in PRESETS.items())],
        default="blender",
    )
    root_motion: EnumProperty(name="Root Motion", description="Where the performer's travel goes", items=ROOT_MOTION_ITEMS,
                              default="preset")

    @classmethod
    def poll(cls, context):
        return active_performer(context) is not None

    def check(self, context):
        self.filename_ext = FORMATS[self.file_format]
        return super().check(context)

    def execute(self, context):
        try:
            path = export_performer(active_performer(context), self.filepath, self.file_format,
                                    preset=None if self.preset == "blender" else self.preset,
                                    root_motion=None if self.root_motion == "preset" else self.root_motion)
        except OutputError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        preset = "Blender" if self.preset == "blender" else self.preset.title()
        context.scene[LAST_EXPORT_PROP] = f"{Path(path).name} ({preset}, {time.strftime('%H:%M')})"
        self.report({"INFO"}, f"Exported {path}")
        return {"FINISHED"}
