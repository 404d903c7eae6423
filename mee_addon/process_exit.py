"""Ending a command-line process that loaded Blender's bpy module.

Blender 4.2's bpy module (the PyPI build, which ``python -m mee_addon`` uses for ``export``)
crashes while it tears itself down at interpreter exit once its glTF exporter has been
imported: the file and the result are written, then the process dies with a segmentation
fault (status 139), and a pipeline script that checks the status reads the export as failed.
There the process ends without the teardown, whichever way the command ended, once its
output is flushed. Every other process (no bpy, a later Blender's module, Blender's own
binary, which exits by its own path) exits as usual, so a crash at exit there stays visible.
"""

from __future__ import annotations

import logging
import os
import sys
import traceback
from collections.abc import Callable
from typing import NoReturn

#: The bpy modules that crash in their teardown (4.3 and later were not seen to).
CRASHING_TEARDOWN_BEFORE = (4, 3)


def run_and_exit(command: Callable[[], int]) -> NoReturn:
    """Run ``command`` and exit with its status: its return value, a ``SystemExit``'s (argparse,
    a cancel), 1 after printing any other exception's traceback, as Python would."""
    try:
        status = command()
    except SystemExit as exc:
        status = exc.code
    except BaseException:  # printed and turned into a status, as the interpreter does
        traceback.print_exc()
        status = 1
    exit_process(status)


def exit_process(status: int | str | None) -> NoReturn:
    """Exit with ``status`` (as ``sys.exit`` reads it), past a crashing bpy teardown."""
    bpy = sys.modules.get("bpy")
    if bpy is None or getattr(bpy.app, "binary_path", None) != "" or tuple(bpy.app.version[:2]) >= CRASHING_TEARDOWN_BEFORE:
        sys.exit(status)
    if status is not None and not isinstance(status, int):
        print(status, file=sys.stderr)
        status = 1
    logging.shutdown()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status or 0)
