"""``mee doctor``: what a Python can run, read without importing the heavy packages."""

import json
import subprocess
import sys

from conftest import ROOT

from mee_addon.doctor import DISTRIBUTIONS, NEEDS


def _pins() -> dict[str, str]:
    lines = (ROOT / "requirements.txt").read_text().splitlines()
    return dict(line.split("==") for line in lines if "==" in line and not line.startswith("#"))


def test_the_project_environment_can_run_everything_at_the_pinned_versions():
    done = subprocess.run([sys.executable, "-m", "mee_addon", "doctor", "--json"], cwd=ROOT, capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0, done.stderr
    found = json.loads(done.stdout.strip().splitlines()[-1])
    assert found["missing"] == [] and all(found["can_run"].values()) and "fix" not in found
    pins = _pins()
    for module, version in found["packages"].items():
        assert version.split("+")[0] == pins[DISTRIBUTIONS[module]], module  # torch reports 2.13.0+cpu


def test_every_package_it_asks_for_is_pinned_and_every_kind_of_work_is_named():
    assert set(DISTRIBUTIONS.values()) <= set(_pins())
    assert set(NEEDS) == {"bvh_and_export", "import_slam_calibrate", "estimate"}
    assert all(set(modules) <= set(DISTRIBUTIONS) for modules in NEEDS.values())


def test_a_python_without_numpy_gets_an_answer_and_the_pip_line(tmp_path):
    bare = tmp_path / "bare"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(bare)], check=True, timeout=120)
    python = bare / "bin" / "python"
    done = subprocess.run([str(python), "-m", "mee_addon", "doctor", "--json"], cwd=ROOT, capture_output=True, text=True,
                          timeout=60, env={"PATH": "/usr/bin:/bin", "PYTHONNOUSERSITE": "1"})
    assert done.returncode == 0, done.stderr
    found = json.loads(done.stdout.strip().splitlines()[-1])
    assert found["python"] == str(python) and not any(found["can_run"].values())
    assert "numpy" in found["missing"] and found["fix"].startswith(f"{python} -m pip install numpy")
