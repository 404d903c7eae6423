"""Run pipeline stages on the current take, one (*Run Stage*) or all that are not up to date
(*Run All*), as one background job, then show what they made. In ``blender -b`` timers never
fire, so there the stages run to their end before the operator returns."""

from __future__ import annotations

from pathlib import Path

import bpy
from bpy.props import StringProperty

from ..bl_scene.take_scene import STAGE_PREPARATIONS, STAGE_RESULTS
from ..mee_addon.errors import InputError
from ..mee_addon.stages import STAGES
from ..mee_addon.stages.status import stages_to_run
from . import jobs
from .import_take import TAKE_PROP


def _prepare(operator: bpy.types.Operator, folder: Path, names: list[str]) -> bool:
    """Write the scene's edits the stages read (marker corrections) into the take; False on a refusal."""
    for name in names:
        prepare = STAGE_PREPARATIONS.get(name)
        try:
            changed = prepare(folder) if prepare else None
        except InputError as exc:
            operator.report({"ERROR"}, str(exc))
            return False
        if changed and any(changed.values()):
            operator.report({"INFO"}, "keypoints from your markers: " + ", ".join(f"{n} {k}" for k, n in changed.items() if n))
    return True


def _show(folder: Path, names: list[str]) -> None:
    for name in names:
        show = STAGE_RESULTS.get(name)
        if show:
            show(folder)


def run_stages(operator: bpy.types.Operator, folder: Path, names: list[str], label: str) -> set[str]:
    """The operators' common work: prepare, run (now in background mode, else as a job), show."""
    if not _prepare(operator, folder, names):
        return {"CANCELLED"}
    if bpy.app.background:
        for done, name in enumerate(names):
            error = jobs.run_stage_now(folder, name)
            if error:
                operator.report({"ERROR"}, error)
                return {"CANCELLED"}
            _show(folder, names[done:done + 1])
        return {"FINISHED"}
    try:
        jobs.start(str(folder), ["run", str(folder), "--stage", *names], label, lambda job: _show(folder, names))
    except RuntimeError as exc:
        operator.report({"WARNING"}, str(exc))
        return {"CANCELLED"}
    return {"FINISHED"}


class MEE_OT_run_stage(bpy.types.Operator):
    """Run a pipeline stage on the current take in the background"""

    bl_idname = "mee.run_stage"
    bl_label = "Run Stage"
    bl_options = {"REGISTER", "UNDO"}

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
        return run_stages(self, Path(context.scene[TAKE_PROP]), [self.stage], self.stage.title())


class MEE_OT_run_all(bpy.types.Operator):
    """Run every stage from the first one that is not up to date (not run, or an input changed since) to the end"""

    bl_idname = "mee.run_all"
    bl_label = "Run All"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return bool(context.scene.get(TAKE_PROP))

    def execute(self, context):
        folder = Path(context.scene[TAKE_PROP])
        try:
            names = stages_to_run(folder)
        except InputError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        if not names:
            self.report({"INFO"}, "Every stage is up to date")
            return {"FINISHED"}
        self.report({"INFO"}, "Running " + ", ".join(STAGES[n].label for n in names))
        return run_stages(self, folder, names, "Run All")
