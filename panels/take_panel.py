"""The take box of the MEE tab: what the readers found, and the job running on the take."""

import json
from pathlib import Path

import bpy

from ..operators import jobs
from ..operators.import_take import TAKE_PROP
from .sidebar import MEESidebar


def _draw_summary(layout, folder: Path) -> None:
    summary_path = folder / "import.json"
    if not summary_path.exists():
        layout.label(text="Not imported yet", icon="INFO")
        return
    summary = json.loads(summary_path.read_text())
    video = summary["video"]
    layout.label(text=f"Video: {video['frames']} frames, {video['fps']:.3f} fps, {video['duration_s']:.1f} s", icon="FILE_MOVIE")
    for warning in video.get("warnings", []):
        layout.label(text=warning, icon="ERROR")
    for side, watch in summary["watches"].items():
        col = layout.column(align=True)
        col.label(text=f"{side.title()} watch: {watch['rate_hz']:.1f} Hz, {watch['duration_s']:.1f} s", icon="TIME")
        col.label(text=f"    starts {watch['first_sample_on_video_s']:+.3f} s on the video clock")
        for warning in watch["warnings"]:
            col.label(text=warning, icon="ERROR")


class MEE_PT_take(MEESidebar, bpy.types.Panel):
    bl_idname = "MEE_PT_take"
    bl_label = "Take"

    def draw(self, context):
        layout = self.layout
        layout.operator("mee.import_take", icon="IMPORT")
        take = context.scene.get(TAKE_PROP)
        if not take:
            return
        folder = Path(take)
        layout.label(text=folder.name, icon="FILE_FOLDER")
        job = jobs.RUNNING.get(take)
        if job is not None:
            row = layout.row()
            row.progress(factor=job.progress, text=f"{job.label}: {job.message}")
            row.operator("mee.cancel_job", text="", icon="CANCEL")
        ended = jobs.FINISHED.get(take)
        if job is None and ended is not None and ended.error:
            layout.label(text=ended.error, icon="ERROR")
        _draw_summary(layout.box(), folder)
