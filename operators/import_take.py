"""Import a take: a take folder, or two watch CSVs and a head-camera video that become one.

The readers run as a background job (``run TAKE --stage import``); when it ends the video
becomes a Movie Clip, the scene takes the video's rate and length, and the panel shows what
the readers found: durations, rates, the watches' clock offsets and every warning.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import bpy
from bpy.props import StringProperty

from .. import job_state
from ..bl_scene.action import set_scene_timing
from ..mee_addon.artefacts import read_import
from ..mee_addon.errors import InputError
from ..mee_addon.take import TAKE_FILE, TakeSpec, read_take_spec, write_take
from . import jobs

TAKE_PROP = "mee_take"


def take_from_files(left_csv: str, right_csv: str, video: str) -> Path:
    """A new take folder beside the video, naming the three files where they are."""
    missing = [p for p in (left_csv, right_csv, video) if not p or not Path(p).is_file()]
    if missing:
        raise InputError(missing[0] or None, "is not a file", "Choose the two watch CSVs and the video, or a take folder")
    folder = Path(video).with_name(Path(video).stem + "_take")
    folder.mkdir(exist_ok=True)
    files = {"watch_left": str(Path(left_csv).resolve()), "watch_right": str(Path(right_csv).resolve()),
             "video": str(Path(video).resolve())}
    spec = dataclasses.replace(read_take_spec(folder), **files) if (folder / TAKE_FILE).exists() else TakeSpec(**files)
    write_take(folder, spec)
    return folder


def show_take(context, folder: Path) -> bpy.types.MovieClip:
    """The imported take in the scene: its video as a Movie Clip, the timeline on its frames."""
    video = read_import(folder).video
    path = (folder / video.file).resolve()
    clip = next((c for c in bpy.data.movieclips if Path(bpy.path.abspath(c.filepath)).resolve() == path), None)
    clip = clip or bpy.data.movieclips.load(str(path))
    scene = context.scene
    scene[TAKE_PROP] = str(folder)
    scene.active_clip = clip
    set_scene_timing(scene, video.fps, 1, video.frames)
    return clip


class MEE_OT_import_take(bpy.types.Operator):
    """Import a capture: a take folder, or the two watch CSVs and the head-camera video"""

    bl_idname = "mee.import_take"
    bl_label = "Import Take"
    bl_options = {"REGISTER", "UNDO"}

    directory: StringProperty(name="Take Folder", subtype="DIR_PATH", description="A folder with take.json")
    watch_left: StringProperty(name="Left Watch CSV", subtype="FILE_PATH")
    watch_right: StringProperty(name="Right Watch CSV", subtype="FILE_PATH")
    video: StringProperty(name="Head Camera Video", subtype="FILE_PATH")

    def invoke(self, context, event):
        return context.window_manager.invoke_props_dialog(self, width=420)

    def draw(self, context):
        layout = self.layout
        layout.prop(self, "directory")
        layout.label(text="or the three files of a new take:")
        for name in ("watch_left", "watch_right", "video"):
            layout.prop(self, name)

    def execute(self, context):
        try:
            if self.directory and (Path(bpy.path.abspath(self.directory)) / TAKE_FILE).exists():
                folder = Path(bpy.path.abspath(self.directory))
            else:
                folder = take_from_files(*(bpy.path.abspath(getattr(self, n)) for n in ("watch_left", "watch_right", "video")))
            read_take_spec(folder)
        except InputError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        if bpy.app.background:
            error = jobs.run_stage_now(folder, "import")
            if error:
                self.report({"ERROR"}, error)
                return {"CANCELLED"}
            show_take(context, folder)
            return {"FINISHED"}

        context.scene[TAKE_PROP] = str(folder)
        try:
            jobs.start(str(folder), ["run", str(folder), "--stage", "import"], "Import take", lambda job: show_take(bpy.context, folder))
        except RuntimeError as exc:
            self.report({"WARNING"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"Importing {folder.name}...")
        return {"FINISHED"}


class MEE_OT_cancel_job(bpy.types.Operator):
    """Stop the running job of the current take; what earlier stages wrote stays as it was"""

    bl_idname = "mee.cancel_job"
    bl_label = "Cancel"

    def execute(self, context):
        job = job_state.running(context.scene.get(TAKE_PROP, ""))
        if job is not None:
            job.cancel()
        return {"FINISHED"}
