# ruff: noqa: I001
"""Run in a fresh process: install the built extension zip into the bpy module, exercise it, report JSON.

Kept out of the pytest process because installing and enabling an extension changes
Blender's preferences and module state for the rest of the process.
"""

import contextlib
import io
import json
import sys

import bpy

import addon_utils  # importing bpy first is what puts addon_utils on the path
from session_end import end_session  # beside this script, on the path as its directory

zip_path, bvh_path, out_dir = sys.argv[1:4]
MODULE = "bl_ext.user_default.mee_mocap"
report = {}


def registered() -> dict:
    return {
        "import_operator": hasattr(bpy.types, "MEE_OT_import_bvh"),
        "export_operator": hasattr(bpy.types, "MEE_OT_export_performer"),
        "panel": hasattr(bpy.types, "MEE_PT_main"),
        "take_panel": hasattr(bpy.types, "MEE_PT_take"),
        "import_take_operator": hasattr(bpy.types, "MEE_OT_import_take"),
    }


bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True)
report["enabled_after_install"] = addon_utils.check(MODULE)[1]
report["after_install"] = registered()

package = sys.modules[MODULE]
# The `mee` command runs the engine inside the installed package (relative imports only).
buf = io.StringIO()
with contextlib.redirect_stdout(buf):
    status = package._run_cli(["inspect", bvh_path, "--json"])
report["cli_inspect"] = {"status": status, "result": json.loads(buf.getvalue().strip().splitlines()[-1])}
buf = io.StringIO()
with contextlib.redirect_stdout(buf):
    status = package._run_cli(["export", bvh_path, "--format", "glb", "--out", f"{out_dir}/installed.glb", "--json"])
report["cli_export"] = {"status": status, "result": json.loads(buf.getvalue().strip().splitlines()[-1])}

bpy.ops.wm.read_homefile(use_empty=True)
bpy.ops.mee.import_bvh(filepath=bvh_path)
report["import_operator_objects"] = sorted(o.name for o in bpy.data.objects if o.name.startswith("dataset"))

bpy.ops.preferences.addon_disable(module=MODULE)
report["after_disable"] = registered()
bpy.ops.preferences.addon_enable(module=MODULE)
report["after_reenable"] = registered()
bpy.ops.preferences.addon_disable(module=MODULE)
report["after_second_disable"] = registered()
report["cli_handle_cleared"] = sys.modules[MODULE]._cli_handle is None
end_session(report)
