"""The take's settings dialog: the inputs of the stages that are not files (the board's
height, the camera on a mark, the lens and its rolling-shutter readout, the hand detector,
whether planted feet are held), written into take.json.

From a script only the properties passed are changed (``is_property_set``), so
``bpy.ops.mee.take_settings(board_height_m=0.72)`` leaves the lens and the detector alone.
"""

from pathlib import Path

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, StringProperty

from ..mee_addon.errors import InputError
from ..mee_addon.stages import STAGES
from ..mee_addon.stages.status import stage_states
from ..mee_addon.take import HAND_DETECTORS, MAX_READOUT_MS
from ..mee_addon.take_settings import current_settings, save_settings
from .import_take import TAKE_PROP

#: Settings in metres are kept to a tenth of a millimetre: Blender's float properties are
#: single precision, and 0.72 would otherwise be written as 0.7200000286.
_DIGITS = 4


class MEE_OT_take_settings(bpy.types.Operator):
    """Set the take's board height, the camera's height on a mark, its lens and readout, the hand detector and
    whether planted feet are held (kept in take.json; the stages that read them are then out of date)"""

    bl_idname = "mee.take_settings"
    bl_label = "Take Settings"

    board_height_m: FloatProperty(name="Board Height", description="The board's top above the floor", unit="LENGTH",
                                  min=0.2, max=1.5, precision=3)
    camera_above_mark_m: FloatProperty(name="Camera Above Mark", description="The camera's centre above a mark when it "
                                       "lies there", unit="LENGTH", min=0.0, max=0.5, precision=3)
    lens_source: EnumProperty(name="Lens", items=[
        ("find", "Find It", "Tracking finds the lens: the ChArUco board in view, the GoPro table, or self-calibration"),
        ("file", "From File", "A lens JSON (model, fx, fy, cx, cy, dist), such as stage_slam.json's summary.lens of "
                              "another take filmed with this camera and settings")])
    lens_file: StringProperty(name="Lens File", subtype="FILE_PATH", description="Empty: keep the lens take.json has")
    readout_source: EnumProperty(name="Rolling Shutter", items=[
        ("read", "Read It Off the Map", "Camera tracking finds the readout with the camera's gyro (GoPro files carry one)"),
        ("given", "Given", "The camera's readout, top row to bottom, where you know it (0 for a global shutter)")])
    readout_ms: FloatProperty(name="Readout (ms)", description="Time the sensor takes to read a frame from its top row "
                              "to its bottom row; 0 for a global shutter", min=0.0, max=MAX_READOUT_MS, precision=1)
    hand_detector: EnumProperty(name="Hand Detector", items=[
        (name, name.replace("_", " ").title(), "MediaPipe Hands, for real footage" if name == "mediapipe"
         else "The renderer's skin colour, for synthetic takes only") for name in HAND_DETECTORS])
    hold_planted_feet: BoolProperty(name="Hold Planted Feet", default=True,
                                    description="Keep each foot still and its toes down while it is on the floor; turn off "
                                                "for performances whose feet slide on purpose (a skate, a slide)")

    @classmethod
    def poll(cls, context):
        return bool(context.scene.get(TAKE_PROP))

    def invoke(self, context, event):
        try:
            now = current_settings(context.scene[TAKE_PROP])
        except InputError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.board_height_m, self.camera_above_mark_m = now.board_height_m, now.camera_above_mark_m
        self.lens_source, self.hand_detector = ("file" if now.lens else "find"), now.hand_detector
        self.hold_planted_feet = now.hold_planted_feet
        self.readout_source = "read" if now.readout_ms is None else "given"
        self.readout_ms = 20.0 if now.readout_ms is None else now.readout_ms
        return context.window_manager.invoke_props_dialog(self, width=420)

    def draw(self, context):
        layout = self.layout
        for name in ("board_height_m", "camera_above_mark_m", "lens_source"):
            layout.prop(self, name)
        if self.lens_source == "file":
            layout.prop(self, "lens_file")
        layout.prop(self, "readout_source")
        if self.readout_source == "given":
            layout.prop(self, "readout_ms")
        layout.prop(self, "hand_detector")
        layout.prop(self, "hold_planted_feet")

    def execute(self, context):
        folder = Path(context.scene[TAKE_PROP])
        try:
            changes = self._changes(folder)
            changed = save_settings(folder, **changes)
        except InputError as exc:
            self.report({"ERROR"}, f"take.json was left as it was: {exc}")
            return {"CANCELLED"}
        if not changed:
            self.report({"INFO"}, "Nothing changed")
            return {"FINISHED"}
        stale = [STAGES[s.stage].label for s in stage_states(folder) if s.state == "out_of_date"]
        after = f"; out of date now: {', '.join(stale)}" if stale else ""
        self.report({"INFO"}, f"Saved {', '.join(name.removesuffix('_m').replace('_', ' ') for name in changed)}{after}")
        return {"FINISHED"}

    def _changes(self, folder: Path) -> dict:
        """The settings this call sets: all of them from the dialog, those passed from a script."""
        given = self.properties.is_property_set
        changes = {name: round(getattr(self, name), _DIGITS) for name in ("board_height_m", "camera_above_mark_m")
                   if given(name)}
        for name in ("hand_detector", "hold_planted_feet"):
            if given(name):
                changes[name] = getattr(self, name)
        if given("readout_source") and self.readout_source == "read":
            changes["readout_ms"] = None
        elif given("readout_ms"):
            changes["readout_ms"] = round(self.readout_ms, 2)
        if given("lens_source") and self.lens_source == "find":
            changes["lens"] = None
        elif self.lens_file:
            from ..mee_addon.tracking.lens_choice import read_lens_file  # OpenCV: only when a lens is read

            changes["lens"] = read_lens_file(bpy.path.abspath(self.lens_file))
        elif given("lens_source") and current_settings(folder).lens is None:
            raise InputError(None, "the lens is to come from a file, but no file is chosen",
                             "Choose the lens JSON, or set Lens to Find It")
        return changes
