"""Ending a command-line process that loaded Blender's bpy module.

Blender 4.2's bpy module (the PyPI build, which ``python -m mee_addon`` uses for ``export``)
crashes while it tears itself down at interpreter exit once its glTF exporter has been
imported: the file and the result are written, then the process dies with a segmentation
fault (status 139), and a pipeline script that checks the status reads the export as failed.
Such a process ends without the teardown once its output is flushed; every other process
(no bpy, or Blender's own binary, which exits by its own path) exits as usual.
"""

from __future__ import annotations

import logging
import os
import sys
from typing import NoReturn


def exit_process(code: int) -> NoReturn:
    """Exit with ``code``, past the bpy module's teardown where one is loaded."""
    bpy = sys.modules.get("bpy")
    if bpy is not None and getattr(bpy.app, "binary_path", None) == "":
        logging.shutdown()
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)
