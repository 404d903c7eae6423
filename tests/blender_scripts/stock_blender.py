# ruff: noqa: I001
"""Run in a fresh process with hide_capture_packages on PYTHONPATH: the built extension in a
Blender that has numpy and none of the capture pipeline's packages, as Blender ships. Reports JSON.

argv: the extension zip, a BVH, an output folder, a take folder, a Python that has the packages.
"""

import contextlib
import io
import sys

import bpy

import addon_utils  # importing bpy first is what puts addon_utils on the path
from operator_calls import attempt  # beside this script
from session_end import end_session  # beside this script, on the path as its directory

zip_path, bvh_path, out_dir, take, engine = sys.argv[1:6]
MODULE = "bl_ext.user_default.mee_mocap"
report = {"scipy_hidden": False}
try:
    import scipy  # noqa: F401
except ModuleNotFoundError:
    report["scipy_hidden"] = True

bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True)
report["enabled"] = addon_utils.check(MODULE)[1]
report["stage_button"] = hasattr(bpy.types, "MEE_OT_run_stage") and hasattr(bpy.types, "MEE_PT_take")
bpy.ops.wm.read_homefile(use_empty=True)
bpy.ops.mee.import_bvh(filepath=bvh_path)
report["bvh_objects"] = len([o for o in bpy.data.objects if o.name.startswith("dataset")])
package = sys.modules[MODULE]
with contextlib.redirect_stdout(io.StringIO()):
    report["export_status"] = package._run_cli(["export", bvh_path, "--format", "glb", "--out", f"{out_dir}/stock.glb", "--json"])


prefs = bpy.context.preferences.addons[MODULE].preferences
jobs = sys.modules[f"{MODULE}.operators.jobs"]
check = sys.modules[f"{MODULE}.operators.check_engine"]
report["own_python_import"] = attempt(bpy.ops.mee.import_take, directory=take)
bpy.ops.mee.check_engine()
report["own_python_check"] = check.check_lines()
prefs.engine_python = f"{out_dir}/no-such-python"
report["missing_python_import"] = attempt(bpy.ops.mee.import_take, directory=take)
prefs.engine_python = engine
report["engine_python_import"] = attempt(bpy.ops.mee.import_take, directory=take)
report["clip_loaded"] = bpy.context.scene.active_clip is not None
bpy.ops.mee.check_engine()
report["engine_python_check"] = check.check_lines()
report["engine_command"] = jobs.engine_command()[0]
end_session(report)
