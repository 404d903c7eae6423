"""The MEE sidebar tab: bring motion in, see what the active performer holds, send it out."""

import bpy

from ..operators.export_performer import active_performer
from .sidebar import MEESidebar


class MEE_PT_main(MEESidebar, bpy.types.Panel):
    bl_idname = "MEE_PT_main"
    bl_label = "MEE Mocap"

    def draw(self, context):
        layout = self.layout
        layout.operator("mee.import_bvh", icon="IMPORT")
        layout.operator("mee.retarget", icon="OUTLINER_OB_ARMATURE")  # with the user's rig active
        performer = active_performer(context)
        box = layout.box()
        if performer is None:
            box.label(text="No performer selected", icon="INFO")
            return
        box.label(text=performer.name, icon="ARMATURE_DATA")
        scene = context.scene
        frames = scene.frame_end - scene.frame_start + 1
        fps = scene.render.fps / scene.render.fps_base
        box.label(text=f"{frames} frames, {fps:.3g} fps, {frames / fps:.1f} s")
        layout.operator("mee.export_performer", icon="EXPORT")
