"""Wheels the extension ships that Blender left uninstalled, unpacked into a folder of its own.

Blender 4.3's extension installer reads a stable-ABI wheel's tag (``cp37-abi3``: OpenCV;
``cp310-abi3``: safetensors) as that one Python version and skips it ("Skipping wheel for other
Python version (cp37=>(3.7) not in 3.11)"), so on 4.3 camera tracking found no cv2. Blender 4.2,
4.4 and later install them. A wheel is a zip laid out as its site-packages entries, so for these
(no ``.data`` folder: nothing outside the package) unpacking it is installing it.

Each set of wheels gets a folder named by its hash, written under a scratch name and renamed
into place once whole: a folder in use (its libraries loaded by this Blender, another one or a
background job, which Windows will not let be moved) is never renamed or overwritten, only
left behind to be removed at a later start.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import os
import re
import shutil
import sys
import tempfile
import zipfile
from pathlib import Path

#: ``name-version[-build]-pythons-abis-platforms.whl``, each tag field possibly dotted (cp37.cp38).
_WHEEL = re.compile(r"^(?P<name>[^-]+)-[^-]+(?:-\d[^-]*)?-(?P<pythons>[^-]+)-(?P<abis>[^-]+)-[^-]+\.whl$")
#: Lists the wheels a folder was unpacked from; a folder without it is not finished.
MANIFEST = "unpacked-wheels.txt"


def _stable_abi_minimum(wheel: Path) -> tuple[int, int] | None:
    """The oldest CPython a stable-ABI wheel runs on, None for any other wheel."""
    tags = _WHEEL.match(wheel.name)
    if not tags or "abi3" not in tags["abis"].split("."):
        return None
    versions = [(int(m[1]), int(m[2])) for p in tags["pythons"].split(".") if (m := re.fullmatch(r"cp(\d)(\d+)", p))]
    return min(versions) if versions else None


def _installed(distribution: str, ours: Path) -> bool:
    """Whether ``distribution`` is importable from somewhere other than the folders under ``ours``."""
    try:
        found = importlib.metadata.distribution(distribution)
    except importlib.metadata.PackageNotFoundError:
        return False
    return Path(str(found.locate_file(""))).resolve().parent != ours.resolve()


def skipped_wheels(wheels_dir: Path, ours: Path, python: tuple[int, int] = sys.version_info[:2]) -> list[Path]:
    """The stable-ABI wheels in ``wheels_dir`` (sorted by file name) that this ``python`` can
    use and whose distribution is installed nowhere but in our folders under ``ours``."""
    wheels = []
    for wheel in sorted(Path(wheels_dir).glob("*.whl")):
        oldest = _stable_abi_minimum(wheel)
        if oldest is not None and oldest <= python and not _installed(_WHEEL.match(wheel.name)["name"], ours):
            wheels.append(wheel)
    return wheels


def folder_for(wheels: list[Path], ours: Path, python: tuple[int, int] = sys.version_info[:2]) -> Path:
    """The folder under ``ours`` that holds exactly ``wheels`` unpacked, for this ``python``."""
    digest = hashlib.sha256("\n".join(w.name for w in wheels).encode()).hexdigest()[:12]
    return ours / f"cp{python[0]}{python[1]}-{digest}"


def unpack(wheels: list[Path], ours: Path) -> Path:
    """The folder holding ``wheels`` unpacked (made if it is not there yet), with other sets'
    folders under ``ours`` removed where nothing holds them. A wheel with a ``.data`` folder
    is refused (ValueError): unpacking would put its data in the wrong place."""
    folder = folder_for(wheels, ours)
    if not (folder / MANIFEST).is_file():
        ours.mkdir(parents=True, exist_ok=True)
        scratch = Path(tempfile.mkdtemp(prefix=".unpacking-", dir=ours))
        try:
            for wheel in wheels:
                with zipfile.ZipFile(wheel) as archive:
                    if any(name.split("/", 1)[0].endswith(".data") for name in archive.namelist()):
                        raise ValueError(f"{wheel.name} has a .data folder, which unpacking cannot place")
                    for member in archive.infolist():
                        path = archive.extract(member, scratch)
                        if mode := member.external_attr >> 16:  # keep the wheel's permissions
                            os.chmod(path, mode & 0o777)
            (scratch / MANIFEST).write_text("\n".join(w.name for w in wheels) + "\n")
            shutil.rmtree(folder, ignore_errors=True)  # an unfinished one, no manifest
            scratch.rename(folder)
        finally:
            shutil.rmtree(scratch, ignore_errors=True)
    for other in ours.glob("cp*-*"):  # other sets' (not another start's scratch folder)
        if other != folder:
            shutil.rmtree(other, ignore_errors=True)  # in use elsewhere: removed at a later start
    return folder
