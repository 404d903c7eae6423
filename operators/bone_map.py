"""Name the bones of the user's own character that the performer's joints drive.

A rig the presets do not know (its own naming, a studio's conventions) gets its map here, in a
form listing the performer's joints with a search field over the rig's bones. The map is kept
on the rig (``BONE_MAP_PROP``), where Retarget reads it, so it is made once per character and
saved with the .blend file.
"""

import json

import bpy
from bpy.props import StringProperty

from ..bl_scene.armature import JOINTS_PROP
from ..bl_scene.rig_retarget import BONE_MAP_PROP, bone_map_for
from ..mee_addon.retarget_rig import MAP_ORDER, bone_map_problems, joint_label


def _character(context) -> bpy.types.Object | None:
    target = context.active_object
    return target if target is not None and target.type == "ARMATURE" and JOINTS_PROP not in target else None


def prefilled(target: bpy.types.Object) -> dict[str, str]:
    """What the form starts from: the map saved on the rig, else the preset whose bone names
    the rig has, else nothing."""
    try:
        return bone_map_for(target)
    except KeyError:
        return {}


class MEE_OT_edit_bone_map(bpy.types.Operator):
    """Name the bones of the active character rig that the performer's joints drive, kept on the rig for Retarget"""

    bl_idname = "mee.edit_bone_map"
    bl_label = "Edit Bone Map"
    bl_options = {"REGISTER", "UNDO"}
    __annotations__ = {joint: StringProperty(name=joint_label(joint), description=f"The rig's bone whose head is at the "
                                             f"performer's {joint_label(joint).lower()} (empty: left at rest)")
                       for joint in MAP_ORDER}

    @classmethod
    def poll(cls, context):
        return _character(context) is not None

    def invoke(self, context, event):
        for joint, bone in prefilled(_character(context)).items():
            if joint in MAP_ORDER:
                setattr(self, joint, bone)
        return context.window_manager.invoke_props_dialog(self, width=420)

    def draw(self, context):
        bones = _character(context).data
        column = self.layout.column(align=True)
        for joint in MAP_ORDER:
            column.prop_search(self, joint, bones, "bones")

    def execute(self, context):
        target = _character(context)
        bone_map = {joint: getattr(self, joint) for joint in MAP_ORDER if getattr(self, joint)}
        problems = bone_map_problems(bone_map, [bone.name for bone in target.data.bones])
        if problems:
            self.report({"ERROR"}, f"The bone map of '{target.name}' was not saved: {'; '.join(problems)}")
            return {"CANCELLED"}
        target[BONE_MAP_PROP] = json.dumps(bone_map)
        self.report({"INFO"}, f"Saved a bone map of {len(bone_map)} joints on {target.name}: Retarget uses it")
        return {"FINISHED"}
