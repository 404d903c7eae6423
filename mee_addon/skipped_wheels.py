"""Wheels the extension ships that Blender left uninstalled, unpacked into a folder of its own.

Blender 4.3's extension installer reads a stable-ABI wheel's tag (``cp37-abi3``: OpenCV;
``cp310-abi3``: safetensors) as that one Python version and skips it ("Skipping wheel for other
Python version (cp37=>(3.7) not in 3.11)"), so on 4.3 camera tracking found no cv2. Blender 4.2,
4.4 and later install them. A wheel is a zip laid out as its site-packages entries, so for these
(no scripts, no data outside the package) unpacking it is installing it.
"""

from __future__ import annotations

import importlib.metadata
import re
import shutil
import sys
import zipfile
from pathlib import Path

#: ``name-version-cpXY-abi3-platform.whl``: the stable ABI of CPython X.Y and later.
_ABI3 = re.compile(r"^(?P<name>[^-]+)-[^-]+-cp(?P<major>\d)(?P<minor>\d+)-abi3-[^-]+\.whl$")
#: Lists the wheels a folder was unpacked from, so an unchanged set is not unpacked again.
MANIFEST = "unpacked-wheels.txt"


def _installed(distribution: str, outside: Path) -> bool:
    """Whether ``distribution`` is importable from somewhere other than ``outside``."""
    try:
        found = importlib.metadata.distribution(distribution)
    except importlib.metadata.PackageNotFoundError:
        return False
    location = Path(str(found.locate_file(""))).resolve()
    return location != outside.resolve()


def skipped_wheels(wheels_dir: Path, folder: Path, python: tuple[int, int] = sys.version_info[:2]) -> list[Path]:
    """The stable-ABI wheels in ``wheels_dir`` this ``python`` can use whose distribution is not
    installed other than in ``folder`` (where they are unpacked), by name."""
    wheels = []
    for wheel in sorted(Path(wheels_dir).glob("*.whl")):
        tag = _ABI3.match(wheel.name)
        if tag and (int(tag["major"]), int(tag["minor"])) <= python and not _installed(tag["name"], folder):
            wheels.append(wheel)
    return wheels


def unpack(wheels: list[Path], folder: Path) -> bool:
    """Make ``folder`` hold exactly ``wheels`` unpacked; whether anything had to be done. Unpacked
    beside it first and swapped in whole, so an interrupted unpack leaves no half a package."""
    listing = "\n".join(w.name for w in wheels) + "\n"
    manifest = folder / MANIFEST
    if manifest.is_file() and manifest.read_text() == listing:
        return False
    partial = folder.with_name(folder.name + ".partial")
    shutil.rmtree(partial, ignore_errors=True)
    partial.mkdir(parents=True)
    for wheel in wheels:
        with zipfile.ZipFile(wheel) as archive:
            archive.extractall(partial)
    (partial / MANIFEST).write_text(listing)
    old = folder.with_name(folder.name + ".old")
    shutil.rmtree(old, ignore_errors=True)
    if folder.exists():
        folder.rename(old)
    partial.rename(folder)
    shutil.rmtree(old, ignore_errors=True)
    return True
