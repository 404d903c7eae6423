"""How a script standing in for a Blender session ends: its report printed, then the process
ended past the bpy module's teardown, which in Blender 4.2's module crashes at exit once the
glTF exporter has been imported (``mee_addon.process_exit`` says more). Blender's binary
exits by its own path, so the report is all a session leaves to check."""

import json
import os
import sys


def end_session(report: dict) -> None:
    print("REPORT " + json.dumps(report), flush=True)
    sys.stderr.flush()
    os._exit(0)
