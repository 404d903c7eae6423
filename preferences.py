"""The extension's preferences: PyTorch for the estimate and optimise stages, and, as the
advanced option, another Python for the background jobs.

The extension's zip bundles what import, camera tracking and calibration need (scipy, OpenCV,
pycolmap, matplotlib); PyTorch is too large to bundle, so *Install PyTorch (CPU)* fetches it
into the extension's own folder. *Engine Python* instead names an interpreter that has
everything (the project's own environment, ``make setup``), for studios that manage their own.
"""

import bpy
from bpy.props import StringProperty

from . import job_state
from .operators import install_torch
from .operators.check_engine import check_lines


class MEE_AP_preferences(bpy.types.AddonPreferences):
    bl_idname = __package__

    engine_python: StringProperty(
        name="Engine Python", subtype="FILE_PATH",
        description="A python executable with the capture pipeline's packages (empty: Blender's own Python)",
    )

    def draw(self, context):
        layout = self.layout
        self._draw_torch(layout.box())
        box = layout.box()
        box.label(text="Advanced: run the background jobs in another Python", icon="SCRIPT")
        box.prop(self, "engine_python")
        box.operator("mee.check_engine", icon="VIEWZOOM")
        column = box.column(align=True)
        for text, icon in check_lines():
            column.label(text=text, icon=icon)

    @staticmethod
    def _draw_torch(box):
        box.label(text="PyTorch (CPU): Estimate Motion and Optimise Motion need it", icon="PACKAGE")
        running = job_state.running(install_torch.JOB_KEY)
        if running is not None:
            row = box.row()
            row.progress(factor=running.progress, text=running.message)
            row.operator("mee.cancel_torch_install", icon="CANCEL")
            return
        installed = install_torch.installed_text()
        if installed:
            box.label(text=f"{installed} is installed", icon="CHECKMARK")
        finished = job_state.finished(install_torch.JOB_KEY)
        if finished is not None and finished.error:
            box.label(text=f"The last install did not finish: {finished.error}", icon="ERROR")
        if install_torch.needs_online_access() and not bpy.app.online_access:
            box.label(text="Downloading needs online access: Preferences > System > Network", icon="INFO")
        if installed:
            box.operator("mee.install_torch", text="Reinstall PyTorch (CPU)", icon="IMPORT")
        else:
            box.operator("mee.install_torch", icon="IMPORT")


CLASSES = (MEE_AP_preferences,)

register, unregister = bpy.utils.register_classes_factory(CLASSES)
