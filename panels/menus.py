"""The extension's operators in Blender's menus: File > Import and Export, and a *MEE Mocap*
submenu of the 3D viewport's Object menu.

Blender's F3 search finds what the menus hold (operators outside every menu only show with
Developer Extras on), so every operator an animator starts is in a menu, with its tooltip.
The Cancel buttons are not: they only mean something beside a running job's progress bar.
"""

import bpy

from ..mee_addon.stages import STAGES

#: The operators the submenu holds, in the panel's order.
MOCAP_MENU = ("mee.import_take", "mee.take_settings", "mee.run_all", "mee.run_stage", "mee.set_segment", "mee.swap_watches",
              "mee.use_motion", "mee.retarget", "mee.edit_bone_map", "mee.export_performer", "mee.import_bvh", "mee.install_torch",
              "mee.check_engine")
#: Operators left out of the menus, with why.
NOT_IN_MENUS = {"mee.cancel_job": "beside a take's progress bar", "mee.cancel_torch_install": "beside the install's progress bar"}


class MEE_MT_mocap(bpy.types.Menu):
    bl_idname = "MEE_MT_mocap"
    bl_label = "MEE Mocap"

    def draw(self, context):
        layout = self.layout
        layout.operator("mee.import_take", icon="IMPORT")
        layout.operator("mee.take_settings", icon="PREFERENCES")
        layout.operator("mee.run_all", icon="PLAY")
        for stage in STAGES.values():
            if stage.name != "import":  # Import Take is its button
                layout.operator("mee.run_stage", text=stage.label).stage = stage.name
        layout.separator()
        layout.operator("mee.set_segment", icon="TIME")
        layout.operator("mee.swap_watches", icon="ARROW_LEFTRIGHT")
        layout.operator("mee.use_motion", text="Show Estimated Motion").which = "estimated"
        layout.operator("mee.use_motion", text="Show Optimised Motion").which = "optimised"
        layout.separator()
        layout.operator("mee.retarget", icon="OUTLINER_OB_ARMATURE")
        layout.operator("mee.edit_bone_map", icon="BONE_DATA")
        layout.operator("mee.export_performer", icon="EXPORT")
        layout.operator("mee.import_bvh")
        layout.separator()
        layout.operator("mee.install_torch", icon="PACKAGE")
        layout.operator("mee.check_engine", icon="VIEWZOOM")


def draw_import(self, context):
    self.layout.operator("mee.import_bvh", text="Motion as MEE Performer (.bvh)")
    self.layout.operator("mee.import_take", text="MEE Take (watches and head camera)")


def draw_export(self, context):
    self.layout.operator("mee.export_performer", text="MEE Performer (.fbx, .glb, .usd, .bvh)")


def draw_object(self, context):
    self.layout.menu(MEE_MT_mocap.bl_idname)


#: Blender's menu -> what this extension adds to it.
HOOKS = (("TOPBAR_MT_file_import", draw_import), ("TOPBAR_MT_file_export", draw_export), ("VIEW3D_MT_object", draw_object))


def register() -> None:
    bpy.utils.register_class(MEE_MT_mocap)
    for menu, draw in HOOKS:
        getattr(bpy.types, menu).append(draw)


def unregister() -> None:
    for menu, draw in HOOKS:
        getattr(bpy.types, menu).remove(draw)
    bpy.utils.unregister_class(MEE_MT_mocap)
