"""``mee doctor``: what a Python can run, read without importing the heavy packages; and the
preferences' Check Engine Python button, which asks it through a job."""

import json
import subprocess
import sys

import bpy
import pytest
from conftest import ROOT

from mee_addon.doctor import DISTRIBUTIONS, needs
from mee_addon.pipeline import STAGES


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
    assert list(needs()) == ["bvh_and_export", *STAGES]
    assert all(set(modules) <= set(DISTRIBUTIONS) for modules in needs().values())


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


@pytest.fixture(scope="module")
def check_engine(extension):
    return extension.operators.check_engine


def test_check_engine_asks_the_doctor_in_a_job_and_lists_what_can_run(check_engine):
    assert bpy.ops.mee.check_engine() == {"FINISHED"}
    lines = check_engine.check_lines()
    assert lines[0][0].startswith("Python ") and ("Estimate Motion: ready", "CHECKMARK") in lines


def test_check_engine_says_so_when_the_engine_python_does_not_answer(check_engine, monkeypatch):
    jobs = check_engine.jobs
    monkeypatch.setattr(jobs, "engine_command", lambda own_python=False: ([sys.executable, "-c", "import time; time.sleep(30)"], {}))
    monkeypatch.setattr(check_engine, "CHECK_TIMEOUT_S", 0.5)
    with pytest.raises(RuntimeError, match="Check did not finish within 0.5 s"):
        bpy.ops.mee.check_engine()
    assert check_engine.check_lines() == [("Check did not finish within 0.5 s", "ERROR")]
