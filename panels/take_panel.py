"""The take box of the MEE tab: what the readers found, and the job running on the take."""

import json
from pathlib import Path

import bpy

from ..mee_addon.stages import STAGES
from ..mee_addon.stages.record import read_stage
from ..mee_addon.stages.warnings import stage_warnings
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


#: Button labels of the stages after import, as animators know them.
STAGE_LABELS = {"slam": "Solve Camera", "calibrate": "Calibrate", "estimate": "Estimate Motion"}


def _draw_stages(layout, folder: Path, busy: bool) -> None:
    for stage in STAGES:
        if stage == "import":
            continue
        record = read_stage(folder, stage)
        row = layout.row(align=True)
        row.enabled = not busy
        op = row.operator("mee.run_stage", text=STAGE_LABELS.get(stage, stage.title()), icon="CHECKMARK" if record else "PLAY")
        op.stage = stage
        if record:
            row.label(text=f"{record['seconds']:.1f} s")
        if record and stage == "slam":
            _draw_stabilisation(layout, folder, record.get("stabilisation", {}))


def _draw_stabilisation(layout, folder: Path, stabilisation: dict) -> None:
    if stabilisation.get("corrected"):
        layout.label(text=f"Stabilisation undone with the camera's IORI (up to {stabilisation['iori_max_deg']:.1f}°)",
                     icon="CON_ROTLIKE")
    for warning in stage_warnings(folder, "slam"):
        layout.label(text=warning, icon="ERROR")


def _draw_calibration(layout, folder: Path) -> None:
    calibration = json.loads((folder / "calibration.json").read_text())
    layout.label(text="Calibration", icon="ORIENTATION_GIMBAL")
    for finding in calibration.get("findings", []):
        layout.label(text=finding["message"], icon="ERROR" if finding["severity"] == "error" else "INFO")
    vertical = calibration.get("camera", {}).get("vertical_vs_grav")
    if vertical:
        levelled = vertical.get("levelled_by_grav") or {}
        done = f"levelled by it ({levelled['tilt_deg']:.2f}° off before), " if levelled.get("applied") else ""
        layout.label(text=f"Camera gravity sensor: {done}{vertical['median_deg']:.2f}° from the vertical", icon="EMPTY_SINGLE_ARROW")
    col = layout.column(align=True)
    for name, seg in calibration.get("segments", {}).items():
        hand = "set by hand" if seg["source"] != "detected" else f"detected, {seg['confidence']:.0%}"
        col.label(text=f"{name}: {seg['start_s']:.2f}-{seg['end_s']:.2f} s ({hand})")
    row = layout.row(align=True)
    row.operator("mee.set_segment", icon="TIME")
    row.operator("mee.swap_watches", icon="ARROW_LEFTRIGHT")
    for name in calibration.get("plots", []):
        image = bpy.data.images.get(name)
        if image is not None:
            layout.template_icon(icon_value=image.preview_ensure().icon_id, scale=8.0)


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
        _draw_stages(layout.column(align=True), folder, busy=job is not None)
        if (folder / "calibration.json").exists():
            _draw_calibration(layout.box(), folder)
