"""Where the preferences install PyTorch, and putting it on Blender's path.

torch goes into the extension's own user folder, which Blender keeps across upgrades of the
extension (its install folder is wiped by each one). It is appended to ``sys.path``, after
Blender's site-packages, so Blender's numpy stays the one imported; the background jobs get it
the same way (``jobs.child_environment``). A checkout loaded as a plain add-on (the tests'
way) has no extension folder and uses Blender's user scripts folder instead.
"""

from __future__ import annotations

import sys
from pathlib import Path

import bpy

ROOT_PACKAGE = __package__.rpartition(".")[0]
FOLDER_NAME = "torch-cpu"


def folder() -> Path:
    """Where Install PyTorch (CPU) puts it, whether or not it is there yet."""
    try:
        return Path(bpy.utils.extension_path_user(ROOT_PACKAGE, path=FOLDER_NAME))
    except ValueError:  # not installed as an extension
        return Path(bpy.utils.user_resource("SCRIPTS", path=f"{ROOT_PACKAGE}_data")) / FOLDER_NAME


def installed_folder() -> Path | None:
    """The folder if an install has completed there (a cancelled one never gets this far)."""
    found = folder()
    return found if any(found.glob("torch-*.dist-info")) else None


def use_installed() -> None:
    """Make an installed PyTorch importable in Blender's own Python (in-process stages under ``blender -b``)."""
    found = installed_folder()
    if found is not None and str(found) not in sys.path:
        sys.path.append(str(found))
