"""The engine runs without Blender: no module of mee_addon imports bpy, and the CLI says so kindly."""

import subprocess
import sys

from conftest import DEMO_BVH, ROOT

IMPORT_ALL = """
import importlib, pkgutil, sys
import mee_addon
for info in pkgutil.walk_packages(mee_addon.__path__, "mee_addon."):
    if info.name != "mee_addon.__main__":
        importlib.import_module(info.name)
print(sorted(m for m in sys.modules if m == "bpy" or m.startswith("bpy.")))
"""


def test_no_engine_module_imports_bpy():
    done = subprocess.run([sys.executable, "-c", IMPORT_ALL], cwd=ROOT, capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"


def test_export_without_blender_names_the_way_out(tmp_path):
    # -S and no site-packages on the path: an interpreter that cannot see the bpy module.
    code = (
        "import sys; sys.path.insert(0, {!r}); sys.path = [p for p in sys.path if 'site-packages' not in p]\n"
        "from mee_addon.cli import main; sys.exit(main(['export', {!r}, '--format', 'fbx', '--out', {!r}]))"
    ).format(str(ROOT), str(DEMO_BVH), str(tmp_path / "x.fbx"))
    done = subprocess.run([sys.executable, "-S", "-c", code], cwd=tmp_path, capture_output=True, text=True)
    assert done.returncode == 2
    assert "needs Blender" in done.stderr and "blender -b --command mee" in done.stderr
    assert not (tmp_path / "x.fbx").exists()
