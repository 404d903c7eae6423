"""The take box of the MEE tab: what the readers found, and the job running on the take.

What the box says is worked out by the ``*_lines`` functions as (text, icon) pairs, apart
from the drawing, so the messages an animator reads can be checked in background Blender,
where no panel is ever drawn.
"""

from pathlib import Path

import bpy

from .. import job_state
from ..bl_scene.armature import JOINTS_PROP
from ..bl_scene.rig_retarget import BONE_MAP_PROP
from ..mee_addon.artefacts import CalibrationSummary, StageRecord, read_calibration, read_import, read_stage_record
from ..mee_addon.errors import InputError
from ..mee_addon.stages import STAGES
from ..mee_addon.stages.status import StageState, stage_states
from ..operators.export_performer import LAST_EXPORT_PROP
from ..operators.import_take import TAKE_PROP
from .sidebar import MEESidebar

Line = tuple[str, str]
#: How each stage state looks on its button.
STATE_ICONS = {"done": "CHECKMARK", "out_of_date": "FILE_REFRESH", "not_run": "PLAY", "waiting": "LOCKED"}


def stage_line(state: StageState) -> Line:
    """A stage's state as the panel says it: its label and the one-line reason."""
    return f"{STAGES[state.stage].label}: {state.reason}", STATE_ICONS[state.state]


def stage_detail_lines(state: StageState) -> list[Line]:
    """The lines under a stage's button: its state, what its last run found, and what it reads."""
    lines = [(state.reason, "NONE")]
    if state.result:
        lines.append((state.result if state.state == "done" else f"last run: {state.result}", "INFO"))
    if state.reads:
        lines.append(("reads " + ", ".join(Path(name).name for name in state.reads), "FILE"))
    return lines


def summary_lines(folder: Path) -> list[Line]:
    """What the readers found: the video, each watch, and every warning they gave."""
    if not (folder / "import.json").exists():
        return [("Not imported yet", "INFO")]
    summary = read_import(folder)
    video = summary.video
    lines = [(f"Video: {video.frames} frames, {video.fps:.3f} fps, {video.duration_s:.1f} s", "FILE_MOVIE")]
    lines += [(warning, "ERROR") for warning in video.warnings]
    for side, watch in summary.watches.items():
        lines.append((f"{side.title()} watch: {watch.rate_hz:.1f} Hz, {watch.duration_s:.1f} s", "TIME"))
        lines.append((f"    starts {watch.first_sample_on_video_s:+.3f} s on the video clock", "NONE"))
        lines += [(warning, "ERROR") for warning in watch.warnings]
    return lines


def stabilisation_lines(folder: Path, record: StageRecord | None = None) -> list[Line]:
    """Whether the camera-tracking stage undid GoPro stabilisation, or why the head may be off;
    ``record`` is its stage_slam.json when the caller has read it already."""
    record = record or read_stage_record(folder, "slam")
    if record is None:
        return []
    stabilisation = record.summary.get("stabilisation", {})
    lines = []
    if stabilisation.get("corrected"):
        lines.append((f"Stabilisation undone with the camera's IORI (up to {stabilisation['iori_max_deg']:.1f}°)", "CON_ROTLIKE"))
    return lines + [(warning, "ERROR") for warning in record.warnings]


def calibration_lines(calibration: CalibrationSummary) -> list[Line]:
    """The calibration's findings (calibration.json), the gravity sensor's verdict on the
    vertical, and the segments."""
    lines = [("Calibration", "ORIENTATION_GIMBAL")]
    lines += [(f.message, "ERROR" if f.severity == "error" else "INFO") for f in calibration.findings]
    vertical = calibration.vertical_vs_grav
    if vertical:
        levelled = vertical.get("levelled_by_grav") or {}
        done = f"levelled by it ({levelled['tilt_deg']:.2f}° off before), " if levelled.get("applied") else ""
        lines.append((f"Camera gravity sensor: {done}{vertical['median_deg']:.2f}° from the vertical", "EMPTY_SINGLE_ARROW"))
    for name, seg in calibration.segments.items():
        hand = "set by hand" if seg.source != "detected" else f"detected, {seg.confidence:.0%}"
        lines.append((f"{name}: {seg.start_s:.2f}-{seg.end_s:.2f} s ({hand})", "NONE"))
    return lines


def delivery_lines(scene: bpy.types.Scene) -> list[Line]:
    """The two steps after the stages, Retarget and Export, each as its state line. Both work
    on what Blender holds (the performer's action, the user's rig), not on the take's files."""
    armatures = [o for o in scene.objects if o.type == "ARMATURE"]
    moving = [o for o in armatures if JOINTS_PROP in o and o.animation_data and o.animation_data.action]
    rigs = [o.name for o in armatures if BONE_MAP_PROP in o]
    if rigs:
        retarget = (f"Retarget: done onto {', '.join(rigs)}", "CHECKMARK")
    elif not moving:
        retarget = ("Retarget: waiting for a performer with motion (Estimate Motion)", "LOCKED")
    else:
        retarget = ("Retarget: select your character's armature (Mixamo names are found by themselves)", "PLAY")
    last = scene.get(LAST_EXPORT_PROP)
    if last:
        export = (f"Export: {last}", "CHECKMARK")
    elif not moving:
        export = ("Export: waiting for a performer with motion", "LOCKED")
    else:
        export = ("Export: not yet (FBX, glTF, USD or BVH, with presets for Unity, Unreal and Maya)", "PLAY")
    return [retarget, export]


def _draw_delivery(layout, scene: bpy.types.Scene, busy: bool) -> None:
    (retarget, retarget_icon), (export, export_icon) = delivery_lines(scene)
    for text, icon, operator in ((retarget, retarget_icon, "mee.retarget"), (export, export_icon, "mee.export_performer")):
        row = layout.row(align=True)
        row.enabled = not busy and icon != "LOCKED"
        row.operator(operator, icon=icon)
        if operator == "mee.retarget":
            row.operator("mee.edit_bone_map", text="", icon="BONE_DATA")
        layout.label(text=f"    {text.partition(': ')[2]}")


def _labels(layout, lines: list[Line]) -> None:
    for text, icon in lines:
        layout.label(text=text, icon=icon)


def _draw_stages(layout, folder: Path, busy: bool) -> None:
    row = layout.row()
    row.enabled = not busy
    row.operator("mee.run_all", icon="PLAY")
    for state in stage_states(folder):
        stage = STAGES[state.stage]
        if stage.name == "import":  # Import Take above is its button
            text, icon = stage_line(state)
            layout.label(text=text, icon=icon)
            continue
        row = layout.row(align=True)
        row.enabled = not busy and state.state != "waiting"
        op = row.operator("mee.run_stage", text=stage.label, icon=STATE_ICONS[state.state])
        op.stage = stage.name
        for text, icon in stage_detail_lines(state):
            layout.label(text=f"    {text}", icon=icon)
        if state.state == "done" and stage.name == "slam":
            _labels(layout, stabilisation_lines(folder))
        if state.state == "done" and stage.name == "optimise":
            row = layout.row(align=True)
            row.operator("mee.use_motion", text="Estimated", icon="ARMATURE_DATA").which = "estimated"
            row.operator("mee.use_motion", text="Optimised", icon="POSE_HLT").which = "optimised"


def _draw_calibration(layout, calibration: CalibrationSummary) -> None:
    _labels(layout.column(align=True), calibration_lines(calibration))
    row = layout.row(align=True)
    row.operator("mee.set_segment", icon="TIME")
    row.operator("mee.swap_watches", icon="ARROW_LEFTRIGHT")
    for name in calibration.plots:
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
        row = layout.row()
        row.label(text=folder.name, icon="FILE_FOLDER")
        row.operator("mee.take_settings", text="", icon="PREFERENCES")
        job = job_state.running(take)
        if job is not None:
            row = layout.row()
            row.progress(factor=job.progress, text=f"{job.label}: {job.message}")
            row.operator("mee.cancel_job", text="", icon="CANCEL")
        ended = job_state.finished(take)
        if job is None and ended is not None and ended.error:
            layout.label(text=ended.error, icon="ERROR")
        try:
            _labels(layout.box().column(align=True), summary_lines(folder))
            _draw_stages(layout.column(align=True), folder, busy=job is not None)
            _draw_delivery(layout.column(align=True), context.scene, busy=job is not None)
            calibration = read_calibration(folder)
            if calibration is not None:
                _draw_calibration(layout.box(), calibration)
        except InputError as exc:  # a damaged artefact: say which, and keep the panel usable
            layout.label(text=str(exc), icon="ERROR")
