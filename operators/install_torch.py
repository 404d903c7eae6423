"""Install PyTorch (CPU) from the preferences: its size first, then a background job with
progress and cancel, into the extension's own folder (``torch_location``).

pip runs in Blender's own Python whatever *Engine Python* says, because that is the Python
that will import it. Downloading needs Blender's online access; a folder of wheels named by
``MEE_TORCH_INDEX`` (an offline studio, the tests) does not.
"""

from __future__ import annotations

import os

import bpy

from .. import job_state
from ..mee_addon.torch_install import INDEX_VARIABLE, installed_version
from . import jobs, torch_location

#: The job key in ``job_state``: one install at a time, beside the takes' jobs.
JOB_KEY = "install-torch"
#: How long finding the download's size may take (pip asks the index; the servers are slow at times).
PLAN_TIMEOUT_S = 180


def needs_online_access() -> bool:
    """Whether the install downloads (anything but a local folder of wheels does)."""
    return not os.path.isdir(os.environ.get(INDEX_VARIABLE, ""))


def plan_text(plan: dict) -> str:
    """The confirmation line: what is downloaded, how much, and where it goes."""
    torch = next((p for p in plan["packages"] if p["name"].lower() == "torch"), {"version": "?"})
    size = "size unknown" if plan["download_bytes"] is None else f"{plan['download_bytes'] / 1e6:.0f} MB"
    return f"Download PyTorch {torch['version']} (CPU, {size}, about 900 MB installed) into {torch_location.folder()}?"


def installed_text() -> str | None:
    """'PyTorch 2.13.0+cpu' when an install has completed, else None."""
    found = torch_location.installed_folder()
    return f"PyTorch {installed_version(found)}" if found else None


class MEE_OT_install_torch(bpy.types.Operator):
    """Download PyTorch's CPU build into this extension's folder, for Estimate Motion and Optimise Motion; the size is shown before anything is downloaded"""

    bl_idname = "mee.install_torch"
    bl_label = "Install PyTorch (CPU)"

    @classmethod
    def poll(cls, context):
        if job_state.running(JOB_KEY):
            cls.poll_message_set("PyTorch is being installed")
            return False
        if needs_online_access() and not bpy.app.online_access:
            cls.poll_message_set("Allow online access (Preferences > System > Network) to download PyTorch")
            return False
        return True

    def invoke(self, context, event):
        try:
            plan = jobs.answer(["install-torch", "--plan"], "Finding PyTorch", PLAN_TIMEOUT_S, own_python=True)
        except RuntimeError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        return context.window_manager.invoke_confirm(self, event, title=self.bl_label, message=plan_text(plan),
                                                     confirm_text="Install", icon="INFO")

    def execute(self, context):
        argv = ["install-torch", "--target", str(torch_location.folder())]
        if bpy.app.background:  # timers never fire: install to the end, then say how it went
            try:
                jobs.answer(argv, self.bl_label, own_python=True)
            except RuntimeError as exc:
                self.report({"ERROR"}, str(exc))
                return {"CANCELLED"}
            torch_location.use_installed()
            self.report({"INFO"}, f"{installed_text()} installed in {torch_location.folder()}")
            return {"FINISHED"}
        try:
            jobs.start(JOB_KEY, argv, self.bl_label, lambda job: torch_location.use_installed(), own_python=True)
        except RuntimeError as exc:
            self.report({"WARNING"}, str(exc))
            return {"CANCELLED"}
        return {"FINISHED"}


class MEE_OT_cancel_torch_install(bpy.types.Operator):
    """Stop installing PyTorch; a PyTorch installed before stays as it was"""

    bl_idname = "mee.cancel_torch_install"
    bl_label = "Cancel"

    def execute(self, context):
        job = job_state.running(JOB_KEY)
        if job is not None:
            job.cancel()
        return {"FINISHED"}
