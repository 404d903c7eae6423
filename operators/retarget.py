"""Bake the performer's motion into the user's own character rig."""

import bpy
from bpy.props import EnumProperty

from ..bl_scene.armature import JOINTS_PROP
from ..bl_scene.rig_retarget import retarget_onto
from ..mee_addon.retarget_rig import BONE_MAPS


def _performer(context) -> bpy.types.Object | None:
    """The performer this add-on built: a selected one, else the only one in the scene."""
    built = [o for o in context.scene.objects if o.type == "ARMATURE" and JOINTS_PROP in o]
    chosen = [o for o in built if o.select_get()]
    return (chosen or built or [None])[0] if len(chosen) == 1 or len(built) == 1 else None


class MEE_OT_retarget(bpy.types.Operator):
    """Bake the performer's motion into the active character rig's own action (Mixamo bone names are found by
    themselves; the bone map is kept on the rig)"""

    bl_idname = "mee.retarget"
    bl_label = "Retarget onto Rig"
    bl_options = {"REGISTER", "UNDO"}

    bone_map: EnumProperty(
        name="Bone Map",
        items=[("auto", "Automatic", "The map saved on the rig, else the preset whose bone names it has"),
               *((name, name.title(), f"{name.title()} bone names") for name in BONE_MAPS)],
        default="auto",
    )

    @classmethod
    def poll(cls, context):
        target = context.active_object
        return target is not None and target.type == "ARMATURE" and JOINTS_PROP not in target and _performer(context)

    def execute(self, context):
        target, source = context.active_object, _performer(context)
        try:
            action = retarget_onto(source, target, None if self.bone_map == "auto" else self.bone_map)
        except KeyError as exc:
            self.report({"ERROR"}, exc.args[0])
            return {"CANCELLED"}
        self.report({"INFO"}, f"Retargeted {source.name} onto {target.name} as the action {action.name}")
        return {"FINISHED"}
