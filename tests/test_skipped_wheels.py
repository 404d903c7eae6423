"""The extension's stable-ABI wheels that Blender 4.3 does not install, unpacked by the add-on
(``mee_addon.skipped_wheels``); ``test_extension_package`` runs the real zip in each Blender."""

from __future__ import annotations

import stat
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from mee_addon.skipped_wheels import MANIFEST, skipped_wheels, unpack


def _wheel(folder: Path, name: str, tag: str, value: int, extra: dict[str, str] | None = None) -> Path:
    """A wheel of module ``name`` holding ``VALUE``, with its dist-info (and ``extra`` files)."""
    path = folder / f"{name}-1.0-{tag}-manylinux_2_17_x86_64.manylinux2014_x86_64.whl"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr(f"{name}/__init__.py", f"VALUE = {value}\n")
        tool = zipfile.ZipInfo(f"{name}/tool.sh")
        tool.external_attr = (stat.S_IFREG | 0o755) << 16
        archive.writestr(tool, "#!/bin/sh\n")
        archive.writestr(f"{name}-1.0.dist-info/METADATA", f"Metadata-Version: 2.1\nName: {name}\nVersion: 1.0\n")
        for member, text in (extra or {}).items():
            archive.writestr(member, text)
    return path


def _imports(folder: Path, module: str) -> str:
    done = subprocess.run([sys.executable, "-c", f"import sys; sys.path.append({str(folder)!r}); "
                           f"import {module}; print({module}.VALUE)"], capture_output=True, text=True)
    return done.stdout.strip() or done.stderr


def test_stable_abi_wheels_this_python_can_use_and_lacks_are_unpacked_and_import(tmp_path):
    wheels, ours = tmp_path / "wheels", tmp_path / "user" / "skipped-wheels"
    wheels.mkdir()
    wanted = _wheel(wheels, "mee_abi3_probe", "cp37-abi3", 1)
    _wheel(wheels, "mee_future_probe", "cp399-abi3", 2)  # needs Python 3.99
    _wheel(wheels, "mee_plain_probe", "cp311-cp311", 3)  # Blender installs these itself
    _wheel(wheels, "scikit_image", "cp37-abi3", 4)  # installed already, as 'scikit-image'
    found = skipped_wheels(wheels, ours)
    assert found == [wanted]
    folder = unpack(found, ours)
    assert _imports(folder, "mee_abi3_probe") == "1"
    assert (folder / "mee_abi3_probe" / "tool.sh").stat().st_mode & 0o777 == 0o755  # the wheel's permissions kept
    written = (folder / MANIFEST).stat().st_mtime_ns
    assert unpack(found, ours) == folder and (folder / MANIFEST).stat().st_mtime_ns == written  # not again
    # Unpacked, the wheel's distribution is found only in our folder, which does not count.
    sys.path.append(str(folder))
    try:
        assert skipped_wheels(wheels, ours) == [wanted]
    finally:
        sys.path.remove(str(folder))


def test_a_changed_set_of_wheels_gets_a_folder_of_its_own_and_the_old_one_goes(tmp_path):
    wheels, ours = tmp_path / "wheels", tmp_path / "skipped-wheels"
    wheels.mkdir()
    first = unpack([_wheel(wheels, "mee_abi3_probe", "cp37-abi3", 1)], ours)
    second = unpack([_wheel(wheels, "mee_other_probe", "cp310.cp311-abi3", 2)], ours)
    assert second != first and _imports(second, "mee_other_probe") == "2"
    assert [p.name for p in ours.iterdir()] == [second.name]  # the old set and every scratch folder gone


def test_a_wheel_with_a_data_folder_is_refused_and_leaves_nothing(tmp_path):
    wheels, ours = tmp_path / "wheels", tmp_path / "skipped-wheels"
    wheels.mkdir()
    odd = _wheel(wheels, "mee_abi3_probe", "cp37-abi3", 1, {"mee_abi3_probe-1.0.data/scripts/run": "#!/bin/sh\n"})
    with pytest.raises(ValueError, match="has a .data folder"):
        unpack([odd], ours)
    assert list(ours.iterdir()) == []
