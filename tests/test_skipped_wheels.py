"""The extension's stable-ABI wheels that Blender 4.3 does not install, unpacked by the add-on
(``mee_addon.skipped_wheels``); ``test_extension_package`` runs the real zip in each Blender."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

from mee_addon.skipped_wheels import skipped_wheels, unpack


def _wheel(folder: Path, name: str, tag: str, value: int) -> Path:
    """A wheel of module ``name`` holding ``VALUE``, with its dist-info."""
    path = folder / f"{name}-1.0-{tag}-manylinux_2_17_x86_64.whl"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr(f"{name}/__init__.py", f"VALUE = {value}\n")
        archive.writestr(f"{name}-1.0.dist-info/METADATA", f"Metadata-Version: 2.1\nName: {name}\nVersion: 1.0\n")
    return path


def test_stable_abi_wheels_this_python_can_use_and_lacks_are_unpacked_and_import(tmp_path):
    wheels, folder = tmp_path / "wheels", tmp_path / "user" / "abi3-wheels"
    wheels.mkdir()
    wanted = _wheel(wheels, "mee_abi3_probe", "cp37-abi3", 1)
    _wheel(wheels, "mee_future_probe", "cp399-abi3", 2)  # needs Python 3.99
    _wheel(wheels, "mee_plain_probe", "cp311-cp311", 3)  # Blender installs these itself
    _wheel(wheels, "numpy", "cp37-abi3", 4)  # installed already
    found = skipped_wheels(wheels, folder)
    assert found == [wanted]
    assert unpack(found, folder) and not unpack(found, folder)  # the second time nothing changes
    done = subprocess.run([sys.executable, "-c", f"import sys; sys.path.append({str(folder)!r}); "
                           "import mee_abi3_probe; print(mee_abi3_probe.VALUE)"], capture_output=True, text=True)
    assert done.stdout.strip() == "1", done.stderr
    # Unpacked, the wheel's distribution is found only in that folder, which does not count.
    sys.path.append(str(folder))
    try:
        assert skipped_wheels(wheels, folder) == [wanted]
    finally:
        sys.path.remove(str(folder))


def test_a_changed_set_of_wheels_replaces_the_folder_whole(tmp_path):
    wheels, folder = tmp_path / "wheels", tmp_path / "abi3-wheels"
    wheels.mkdir()
    first = _wheel(wheels, "mee_abi3_probe", "cp37-abi3", 1)
    unpack([first], folder)
    first.unlink()
    second = _wheel(wheels, "mee_other_probe", "cp310-abi3", 2)
    assert unpack([second], folder)
    assert (folder / "mee_other_probe").is_dir() and not (folder / "mee_abi3_probe").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["abi3-wheels", "wheels"]  # no partial or old copy left
