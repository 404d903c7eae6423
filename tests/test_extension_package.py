"""The extension as users get it: validated and built by Blender's own tool, installed, toggled."""

import json
import os
import shutil
import subprocess
import sys
import zipfile

import bpy
import pytest
from conftest import DEMO_BVH, ROOT

BLENDER_EXT = os.path.join(bpy.utils.system_resource("SCRIPTS"), "addons_core", "bl_pkg", "cli", "blender_ext.py")


def _blender_ext(*args):
    return subprocess.run([sys.executable, BLENDER_EXT, *args], capture_output=True, text=True)


@pytest.fixture(scope="module")
def built_zip(tmp_path_factory):
    out = tmp_path_factory.mktemp("build")
    done = _blender_ext("build", "--source-dir", str(ROOT), "--output-dir", str(out))
    assert done.returncode == 0, done.stdout + done.stderr
    (zip_path,) = out.glob("*.zip")
    return zip_path


def test_manifest_passes_blenders_validator():
    done = _blender_ext("validate", str(ROOT))
    assert done.returncode == 0, done.stdout + done.stderr
    assert "Success" in done.stdout


def test_built_zip_holds_the_extension_and_not_the_workbench(built_zip):
    names = set(zipfile.ZipFile(built_zip).namelist())
    for needed in ("blender_manifest.toml", "__init__.py", "LICENSE", "mee_addon/cli.py", "bl_scene/action.py",
                   "operators/import_bvh.py", "panels/main_panel.py", "mee_addon/data/README.md"):
        assert needed in names
    assert not any(n.startswith(("tests/", ".venv", ".git/", ".pytest_cache", ".ruff_cache")) for n in names)


def test_installs_enables_runs_and_toggles_cleanly(built_zip, tmp_path):
    user = tmp_path / "blender_user"
    env = {**os.environ, "BLENDER_USER_RESOURCES": str(user)}
    done = subprocess.run(
        [sys.executable, str(ROOT / "tests" / "blender_scripts" / "install_extension.py"), str(built_zip), str(DEMO_BVH), str(tmp_path)],
        capture_output=True, text=True, env=env, timeout=300,
    )
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert "Traceback" not in done.stdout + done.stderr
    line = next(ln for ln in done.stdout.splitlines() if ln.startswith("REPORT "))
    report = json.loads(line[len("REPORT "):])
    everything = {"import_operator": True, "export_operator": True, "panel": True, "take_panel": True, "import_take_operator": True}
    nothing = dict.fromkeys(everything, False)
    assert report["enabled_after_install"]
    assert report["after_install"] == everything
    assert report["after_disable"] == nothing
    assert report["after_reenable"] == everything
    assert report["after_second_disable"] == nothing
    assert report["cli_handle_cleared"]
    assert report["cli_inspect"]["status"] == 0 and report["cli_inspect"]["result"]["frames"] == 165
    assert report["cli_export"]["status"] == 0 and (tmp_path / "installed.glb").stat().st_size > 10_000
    assert len(report["import_operator_objects"]) == 2  # the armature and its body
    assert (user / "extensions" / "user_default" / "mee_mocap" / "blender_manifest.toml").exists()


def test_every_icon_the_panels_and_operators_name_exists_in_blender():
    """A misspelt icon only fails when the panel is drawn, in front of the user."""
    import re

    known = {item.identifier for item in bpy.types.UILayout.bl_rna.functions["label"].parameters["icon"].enum_items}
    named = set()
    for path in [*(ROOT / "panels").glob("*.py"), *(ROOT / "operators").glob("*.py"), ROOT / "preferences.py"]:
        text = path.read_text()
        for expression in re.findall(r"icon=([^,)\n]+)", text):
            named.update(re.findall(r'"([A-Z][A-Z0-9_]+)"', expression))
        named.update(re.findall(r',\s*"([A-Z][A-Z0-9_]+)"\)', text))  # (text, icon) lines of a panel
    assert len(named) >= 10
    assert named <= known, sorted(named - known)


def test_in_a_blender_without_the_capture_packages_the_stages_run_in_the_engine_python(built_zip, short_take, tmp_path,
                                                                                      engine_python):
    """Blender ships numpy only: the extension still registers, BVH and exports work, a stage says
    what is missing and where to fix it, and with *Engine Python* set the stage runs there."""
    user, take = tmp_path / "blender_user", tmp_path / "take"
    shutil.copytree(short_take["dir"], take)
    hide = ROOT / "tests" / "blender_scripts" / "hide_capture_packages"
    env = {**os.environ, "BLENDER_USER_RESOURCES": str(user), "PYTHONPATH": str(hide)}
    done = subprocess.run(
        [sys.executable, str(ROOT / "tests" / "blender_scripts" / "stock_blender.py"), str(built_zip), str(DEMO_BVH),
         str(tmp_path), str(take), engine_python],
        capture_output=True, text=True, env=env, timeout=300,
    )
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    report = json.loads(next(ln for ln in done.stdout.splitlines() if ln.startswith("REPORT "))[len("REPORT "):])
    assert report["scipy_hidden"] and report["enabled"] and report["stage_button"]
    assert report["bvh_objects"] == 2 and report["export_status"] == 0 and (tmp_path / "stock.glb").exists()
    refused = report["own_python_import"]
    assert "needs the Python package 'scipy'" in refused and "'Engine Python'" in refused
    assert ["Import BVH, Export Performer: ready", "CHECKMARK"] in report["own_python_check"]
    assert ["Estimate Motion: missing packages", "ERROR"] in report["own_python_check"]
    assert any(text.startswith("Install: ") and "pycolmap" in text for text, _ in report["own_python_check"])
    assert "no-such-python" in report["missing_python_import"] and "is not a program" in report["missing_python_import"]
    assert report["engine_python_import"] is None and report["clip_loaded"]
    assert json.loads((take / "import.json").read_text())["video"]["frames"] == short_take["summary"]["frames"]
    assert ["Estimate Motion: ready", "CHECKMARK"] in report["engine_python_check"]
    assert report["engine_command"] == [engine_python, "-m", "mee_addon"]


@pytest.fixture(scope="module")
def linux_zip(tmp_path_factory):
    """The Linux zip as ``make extension`` builds it, with its bundled wheels."""
    out = tmp_path_factory.mktemp("platform-build")
    done = subprocess.run([sys.executable, str(ROOT / "scripts" / "build_extension.py"), "--platforms", "linux-x64",
                           "--output-dir", str(out)], capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    (zip_path,) = out.glob("*linux_x64.zip")
    return zip_path


def test_the_linux_zip_runs_the_capture_stages_on_its_own_wheels_and_installs_pytorch_on_demand(
        linux_zip, short_take, tmp_path, engine_python, request):
    """A Blender with numpy only: the zip's wheels give import, camera tracking and calibration,
    in Blender and in its background jobs, with no Engine Python; estimation asks for PyTorch,
    and after *Install PyTorch (CPU)* (from a folder of wheels, into the extension's own user
    folder) it runs. The other Blender legs, whose Engine Python is the project's environment,
    check everything up to the request."""
    user, take = tmp_path / "blender_user", tmp_path / "take"
    shutil.copytree(short_take["dir"], take)
    names = set(zipfile.ZipFile(linux_zip).namelist())
    for package in ("scipy", "pycolmap", "matplotlib", "contourpy"):
        for python in ("cp311", "cp313"):
            assert any(n.startswith(f"wheels/{package}-") and f"-{python}-" in n for n in names), (package, python)
    assert not any("win_amd64" in n or "macosx" in n for n in names)
    installs_torch = engine_python == sys.executable
    argv = [str(linux_zip), str(take), *([str(request.getfixturevalue("torch_wheels"))] if installs_torch else [])]
    env = {**os.environ, "BLENDER_USER_RESOURCES": str(user),
           "PYTHONPATH": str(ROOT / "tests" / "blender_scripts" / "hide_project_packages")}
    env.pop("MEE_ENGINE_PYTHON", None)
    done = subprocess.run([sys.executable, str(ROOT / "tests" / "blender_scripts" / "bundled_blender.py"), *argv],
                          capture_output=True, text=True, env=env, timeout=900)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    report = json.loads(next(ln for ln in done.stdout.splitlines() if ln.startswith("REPORT "))[len("REPORT "):])
    bundled = str(user / "extensions" / ".local")
    # Blender 4.3 skips stable-ABI wheels (OpenCV's, safetensors'); the add-on unpacks those itself,
    # there only.
    unpacked = str(user / "extensions" / ".user" / "user_default" / "mee_mocap" / "skipped-wheels" / "cp3")
    skips = report["blender_version"][:2] == [4, 3]
    assert report["hidden_before"] == ["scipy", "cv2", "pycolmap", "matplotlib", "safetensors"]
    assert report["enabled"]
    for where in (report["blender_imports"], report["engine_imports"]):
        assert set(where) == set(report["hidden_before"]), where
        assert all(path.startswith(unpacked if skips and name in ("cv2", "safetensors") else bundled)
                   for name, path in where.items()), where
    assert report["engine_command"][0] == sys.executable
    assert report["import_take"] is None and report["slam"] is None and report["calibrate"] is None
    assert {"camera.npz", "calibration.json", "calibrated.npz"} <= set(report["outputs"])
    assert "needs PyTorch" in report["estimate"] and "Install PyTorch (CPU)" in report["estimate"]
    if installs_torch:
        assert report["install_torch"] is None and report["torch_installed"] == "PyTorch 2.13.0+cpu"
        torch_folder = user / "extensions" / ".user" / "user_default" / "mee_mocap" / "torch-cpu"
        assert (torch_folder / "torch" / "__init__.py").exists() and not (torch_folder / "numpy").exists()
        assert report["estimate_after_install"] is None and "motion_est.npz" in report["outputs"]
