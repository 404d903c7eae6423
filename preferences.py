"""The extension's preferences: the Python that runs the capture pipeline's background jobs.

Blender bundles numpy and none of what the capture stages need (scipy, OpenCV, pycolmap,
torch, about 1.5 GB with their libraries), so a Blender as installed runs BVH import and
the exports, and the stages run in a Python that has those packages: the project's own
environment (``make setup``) or any Python 3.11 with ``requirements.txt`` installed.
"""

import bpy
from bpy.props import StringProperty

from .operators.check_engine import check_lines


class MEE_AP_preferences(bpy.types.AddonPreferences):
    bl_idname = __package__

    engine_python: StringProperty(
        name="Engine Python", subtype="FILE_PATH",
        description="A python executable with the capture pipeline's packages (empty: Blender's own Python)",
    )

    def draw(self, context):
        layout = self.layout
        layout.prop(self, "engine_python")
        layout.operator("mee.check_engine", icon="VIEWZOOM")
        column = layout.column(align=True)
        for text, icon in check_lines():
            column.label(text=text, icon=icon)


CLASSES = (MEE_AP_preferences,)

register, unregister = bpy.utils.register_classes_factory(CLASSES)
