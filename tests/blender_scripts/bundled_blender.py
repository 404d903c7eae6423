# ruff: noqa: I001
"""Run in a fresh process with hide_project_packages on PYTHONPATH: a platform zip with its
bundled wheels installed into a Blender that has numpy only, then the capture stages run
through the operators with no Engine Python set. Reports JSON.

argv: the platform zip, a take folder, and optionally a folder of PyTorch's wheels: then
Install PyTorch (CPU) runs from it and estimation is tried again.
"""

import json
import os
import subprocess
import sys

import bpy

import addon_utils  # importing bpy first is what puts addon_utils on the path
from operator_calls import attempt  # beside this script
from session_end import end_session  # beside this script, on the path as its directory

zip_path, take = sys.argv[1:3]
torch_wheels = sys.argv[3] if len(sys.argv) > 3 else None
MODULE = "bl_ext.user_default.mee_mocap"
CAPTURE_MODULES = ("scipy", "cv2", "pycolmap", "matplotlib", "safetensors")
WHERE = "import json, {0}; print(json.dumps({{m: __import__(m).__file__ for m in {1!r}}}))"
report = {"hidden_before": [], "blender_version": list(bpy.app.version)}
for name in CAPTURE_MODULES:
    try:
        __import__(name)
    except ModuleNotFoundError:
        report["hidden_before"].append(name)


bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True)
report["enabled"] = addon_utils.check(MODULE)[1]
report["blender_imports"] = {name: __import__(name).__file__ for name in CAPTURE_MODULES}
jobs = sys.modules[f"{MODULE}.operators.jobs"]
command, env = jobs.engine_command()
child = subprocess.run([command[0], "-c", WHERE.format(", ".join(CAPTURE_MODULES), CAPTURE_MODULES)],
                       capture_output=True, text=True, env=env)
report["engine_imports"] = json.loads(child.stdout) if child.returncode == 0 else child.stderr[-2000:]
report["engine_command"] = command
bpy.ops.wm.read_homefile(use_empty=True)
report["import_take"] = attempt(bpy.ops.mee.import_take, directory=take)
report["slam"] = attempt(bpy.ops.mee.run_stage, stage="slam")
report["calibrate"] = attempt(bpy.ops.mee.run_stage, stage="calibrate")
report["estimate"] = attempt(bpy.ops.mee.run_stage, stage="estimate")
if torch_wheels:
    os.environ["MEE_TORCH_INDEX"] = torch_wheels
    report["install_torch"] = attempt(bpy.ops.mee.install_torch)
    report["torch_installed"] = sys.modules[f"{MODULE}.operators.install_torch"].installed_text()
    report["estimate_after_install"] = attempt(bpy.ops.mee.run_stage, stage="estimate")
report["outputs"] = sorted(os.listdir(take))
end_session(report)
