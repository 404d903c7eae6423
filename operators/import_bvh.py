"""Import a BVH clip as an SMPL-like performer with its motion as one action."""

from pathlib import Path

import bpy
from bpy.props import FloatProperty, StringProperty
from bpy_extras.io_utils import ImportHelper

from ..bl_scene.performer import add_performer, motion_from_source
from ..mee_addon.errors import InputError
from ..mee_addon.retarget import scale_motion


class MEE_OT_import_bvh(bpy.types.Operator, ImportHelper):
    """Retarget a BVH clip (Bandai Namco, CMU, ...) onto the SMPL-like performer"""

    bl_idname = "mee.import_bvh"
    bl_label = "Import BVH as Performer"
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".bvh"
    filter_glob: StringProperty(default="*.bvh", options={"HIDDEN"})
    height: FloatProperty(
        name="Performer Height", description="Scale the performer to this height (0 keeps the clip's own)",
        default=0.0, min=0.0, max=2.5, unit="LENGTH",
    )

    def execute(self, context):
        try:
            motion = motion_from_source(self.filepath)
        except InputError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        if self.height > 0:
            motion = scale_motion(motion, self.height / motion.skeleton.stature())
        armature = add_performer(motion, name=Path(self.filepath).stem[:48] or "MEE_Performer")
        self.report({"INFO"}, f"{armature.name}: {motion.num_frames} frames at {motion.fps:g} fps")
        return {"FINISHED"}
