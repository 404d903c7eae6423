"""Where the preferences install PyTorch, where the wheels Blender skipped are unpacked, and
putting both on Blender's path.

torch goes into the extension's own user folder, which Blender keeps across upgrades of the
extension (its install folder is wiped by each one). It is appended to ``sys.path``, after
Blender's site-packages, so Blender's numpy stays the one imported; the background jobs get it
the same way (``jobs.child_environment``). A checkout loaded as a plain add-on (the tests'
way) has no extension folder and uses Blender's user scripts folder instead. The stable-ABI
wheels that Blender 4.3 does not install (``mee_addon.skipped_wheels``) go into another such
folder, one per Python version.
"""

from __future__ import annotations

import sys
import zipfile
from pathlib import Path

import bpy

from ..mee_addon.skipped_wheels import skipped_wheels, unpack

ROOT_PACKAGE = __package__.rpartition(".")[0]
FOLDER_NAME = "torch-cpu"
#: The extension's wheels as Blender unpacked its zip.
WHEELS_DIR = Path(__file__).resolve().parents[1] / "wheels"


def _user_folder(name: str) -> Path:
    """A folder of the extension's own that Blender keeps across its upgrades."""
    try:
        return Path(bpy.utils.extension_path_user(ROOT_PACKAGE, path=name))
    except ValueError:  # not installed as an extension
        return Path(bpy.utils.user_resource("SCRIPTS", path=f"{ROOT_PACKAGE}_data")) / name


def folder() -> Path:
    """Where Install PyTorch (CPU) puts it, whether or not it is there yet."""
    return _user_folder(FOLDER_NAME)


#: The folder of wheels unpacked where Blender skipped them, once ``use_skipped_wheels`` made or found it.
_unpacked: Path | None = None


def installed_folder() -> Path | None:
    """The folder if an install has completed there (a cancelled one never gets this far)."""
    found = folder()
    return found if any(found.glob("torch-*.dist-info")) else None


def use_installed() -> None:
    """Make an installed PyTorch importable in Blender's own Python (in-process stages under ``blender -b``)."""
    found = installed_folder()
    if found is not None and str(found) not in sys.path:
        sys.path.append(str(found))


def unpacked_wheels_folder() -> Path | None:
    """The folder of the wheels Blender skipped, unpacked, where this session uses one."""
    return _unpacked


def use_skipped_wheels() -> None:
    """Unpack the extension's stable-ABI wheels that Blender did not install (OpenCV and
    safetensors on Blender 4.3) and make them importable; nothing where Blender installed them.
    A failure (a full disk, files held open) is printed, not raised: the add-on still enables,
    and the stages that need those packages say which one is missing."""
    global _unpacked
    if not WHEELS_DIR.is_dir():
        return
    ours = _user_folder("skipped-wheels")
    try:
        wheels = skipped_wheels(WHEELS_DIR, ours)
        if not wheels:
            return
        _unpacked = unpack(wheels, ours)
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        print(f"MEE Mocap: could not unpack the wheels Blender skipped ({exc}); restart Blender to try again")
        return
    print(f"MEE Mocap: {len(wheels)} wheels Blender skipped are used from {_unpacked}")
    if str(_unpacked) not in sys.path:
        sys.path.append(str(_unpacked))
