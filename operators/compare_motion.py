"""Switch the performer between the estimate and the optimised motion, to compare the two."""

from __future__ import annotations

import bpy
from bpy.props import EnumProperty

from ..bl_scene.keypoint_tracks import use_motion


class MEE_OT_use_motion(bpy.types.Operator):
    """Show the estimated or the optimised motion on the performer"""

    bl_idname = "mee.use_motion"
    bl_label = "Use Motion"
    bl_options = {"REGISTER", "UNDO"}

    which: EnumProperty(name="Motion", items=[("estimated", "Estimated", "F_est's motion from the watches and head"),
                                              ("optimised", "Optimised", "F_opt's motion, fitted to the hand keypoints")])

    def execute(self, context):
        if not use_motion(self.which):
            self.report({"ERROR"}, f"there is no {self.which} motion on the performer yet; run the pipeline's stages first")
            return {"CANCELLED"}
        return {"FINISHED"}
