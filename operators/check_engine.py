"""Check which pipeline stages the engine's Python can run, for the preferences to show."""

from __future__ import annotations

import bpy

from ..mee_addon.stages import STAGES
from . import jobs

#: The last check's answer (``mee_addon doctor``), or its error, for the preferences to draw.
LAST_CHECK: dict = {}

#: How long ``mee_addon doctor`` may take; it imports no heavy package, so a few seconds.
CHECK_TIMEOUT_S = 60

#: Button labels of what the doctor can answer for, as the panel names them.
WORK_LABELS = {"bvh_and_export": "Import BVH, Export Performer", **{name: stage.label for name, stage in STAGES.items()}}


def check_lines() -> list[tuple[str, str]]:
    """The last check as (text, icon) lines: the interpreter, what it can run, how to fix the rest."""
    if not LAST_CHECK:
        return []
    if "error" in LAST_CHECK:
        return [(LAST_CHECK["error"], "ERROR")]
    lines = [(f"Python {LAST_CHECK['python_version']}: {LAST_CHECK['python']}", "SCRIPT")]
    for work, ready in LAST_CHECK["can_run"].items():
        lines.append((f"{WORK_LABELS.get(work, work)}: {'ready' if ready else 'missing packages'}", "CHECKMARK" if ready else "ERROR"))
    if LAST_CHECK.get("fix"):
        lines.append((f"Install: {LAST_CHECK['fix']}", "INFO"))
    return lines


def _doctor_answer() -> dict:
    """What ``mee_addon doctor`` says in the engine's Python; RuntimeError with the reason
    when that Python cannot be started, does not answer in time, or fails."""
    return jobs.answer(["doctor"], "Check", CHECK_TIMEOUT_S)


class MEE_OT_check_engine(bpy.types.Operator):
    """Ask the engine's Python which stages it can run and which packages it lacks"""

    bl_idname = "mee.check_engine"
    bl_label = "Check Engine Python"

    def execute(self, context):
        LAST_CHECK.clear()
        try:
            LAST_CHECK.update(_doctor_answer())
        except RuntimeError as exc:
            LAST_CHECK["error"] = str(exc)
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        missing = LAST_CHECK["missing"]
        self.report({"WARNING"} if missing else {"INFO"},
                    f"missing: {', '.join(missing)}" if missing else "every stage can run in this Python")
        return {"FINISHED"}
