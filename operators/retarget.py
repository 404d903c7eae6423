"""Bake the performer's motion into the user's own character rig.

A control rig (Rigify) is posed frame by frame, about a tenth of a second each, so a long take
would freeze Blender for minutes: from the interface the bake runs a few frames per timer tick,
with its progress in the status bar and Esc to cancel. Scripts and background Blender get the
same bake at once, as ``execute``.
"""

import time

import bpy
from bpy.props import EnumProperty

from ..bl_scene.armature import JOINTS_PROP
from ..bl_scene.rig_retarget import RigRemoved, retarget_onto, retarget_steps
from ..mee_addon.retarget_rig import BONE_MAPS

#: Seconds of baking per timer tick: short enough that the interface stays responsive.
TICK_S = 0.1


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

    def _preset(self) -> str | None:
        return None if self.bone_map == "auto" else self.bone_map

    def execute(self, context):
        target, source = context.active_object, _performer(context)
        try:
            action = retarget_onto(source, target, self._preset())
        except KeyError as exc:
            self.report({"ERROR"}, exc.args[0])
            return {"CANCELLED"}
        return self._done(source.name, target.name, action)

    def invoke(self, context, event):
        if context.window is None:  # no interface to keep responsive
            return self.execute(context)
        self._names = context.active_object.name, _performer(context).name
        self._steps = retarget_steps(_performer(context), context.active_object, self._preset())
        try:  # the first step reads the map and the motion: a rig it cannot map is refused now
            next(self._steps)
        except StopIteration as finished:  # a rig without constraints bakes at once
            return self._done(*reversed(self._names), finished.value)
        except KeyError as exc:
            self.report({"ERROR"}, exc.args[0])
            return {"CANCELLED"}
        self._timer = context.window_manager.event_timer_add(0.01, window=context.window)
        context.window_manager.modal_handler_add(self)
        context.window_manager.progress_begin(0.0, 1.0)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type == "ESC":
            self._steps.close()  # puts the rig back as it was
            self.report({"WARNING"}, f"Retargeting onto {self._names[0]} cancelled: the rig is as it was")
            return self._end(context, {"CANCELLED"})
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        until = time.perf_counter() + TICK_S
        try:
            while time.perf_counter() < until:
                done = next(self._steps)
        except StopIteration as finished:
            return self._end(context, self._done(*reversed(self._names), finished.value))
        except RigRemoved as removed:
            self.report({"ERROR"}, str(removed))
            return self._end(context, {"CANCELLED"})
        context.window_manager.progress_update(done)
        context.workspace.status_text_set(f"Retargeting onto {self._names[0]}: {100 * done:.0f}% (Esc to cancel)")
        return {"RUNNING_MODAL"}

    def _end(self, context, result: set[str]) -> set[str]:
        context.window_manager.event_timer_remove(self._timer)
        context.window_manager.progress_end()
        context.workspace.status_text_set(None)
        return result

    def _done(self, source: str, target: str, action) -> set[str]:
        self.report({"INFO"}, f"Retargeted {source} onto {target} as the action {action.name}")
        return {"FINISHED"}
