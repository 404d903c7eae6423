"""How a script standing in for a Blender session ends: its report printed, then the process
ended as ``mee_addon.process_exit`` ends one, past the teardown of Blender 4.2's bpy module,
which crashes at exit once the glTF exporter has been imported (Blender's binary exits by its
own path). Later modules exit as usual, so a crash at exit there fails the test."""

import json
import os
import sys

import bpy


def end_session(report: dict) -> None:
    print("REPORT " + json.dumps(report), flush=True)
    sys.stderr.flush()
    if tuple(bpy.app.version[:2]) < (4, 3):
        os._exit(0)
    sys.exit(0)
