"""Run one pipeline stage on the current take as a background job, then show what it made."""

from __future__ import annotations

from pathlib import Path

import bpy
from bpy.props import StringProperty

from ..bl_scene.take_scene import STAGE_PREPARATIONS, STAGE_RESULTS
from ..mee_addon.errors import InputError
from ..mee_addon.stages import STAGES
from . import jobs
from .import_take import TAKE_PROP


class MEE_OT_run_stage(bpy.types.Operator):
    """Run a pipeline stage on the current take in the background"""

    bl_idname = "mee.run_stage"
    bl_label = "Run Stage"

    stage: StringProperty(name="Stage")

    @classmethod
    def description(cls, context, properties):
        stage = STAGES.get(properties.stage)
        return f"{stage.description} (in the background)" if stage else "Run a pipeline stage on the current take"

    @classmethod
    def poll(cls, context):
        return bool(context.scene.get(TAKE_PROP))

    def execute(self, context):
        if self.stage not in STAGES:
            self.report({"ERROR"}, f"unknown stage '{self.stage}'; the stages are {list(STAGES)}")
            return {"CANCELLED"}
        folder = Path(context.scene[TAKE_PROP])
        show = STAGE_RESULTS.get(self.stage)
        prepare = STAGE_PREPARATIONS.get(self.stage)
        try:
            changed = prepare(folder) if prepare else None
        except InputError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        if changed and any(changed.values()):
            self.report({"INFO"}, "keypoints from your markers: " + ", ".join(f"{n} {k}" for k, n in changed.items() if n))
        if bpy.app.background:
            error = jobs.run_stage_now(folder, self.stage)
            if error:
                self.report({"ERROR"}, error)
                return {"CANCELLED"}
            if show:
                show(folder)
            return {"FINISHED"}
        try:
            jobs.start(str(folder), ["run", str(folder), "--stage", self.stage], self.stage.title(),
                       lambda job: show(folder) if show else None)
        except RuntimeError as exc:
            self.report({"WARNING"}, str(exc))
            return {"CANCELLED"}
        return {"FINISHED"}
