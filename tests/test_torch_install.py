"""Install PyTorch (CPU) as the engine does it: what it would fetch, and that a cancelled
install leaves the previous one exactly as it was. The full install runs in Blender, in
test_extension_package.py."""

import json
import subprocess
import sys

import pytest

from mee_addon import torch_install
from mee_addon.errors import InputError


def test_the_plan_names_each_pinned_wheel_with_its_size_and_no_numpy(torch_wheels):
    plan = torch_install.plan(str(torch_wheels))
    versions = {p["name"].lower(): p["version"] for p in plan["packages"]}
    assert versions["torch"] == "2.13.0+cpu" and versions["roma"] == "1.8.0"
    assert len(versions) == len(torch_install.PINS) and "numpy" not in versions
    assert plan["download_bytes"] == sum(p["bytes"] for p in plan["packages"]) > 150e6


def test_a_cancelled_install_leaves_the_previous_one_and_no_scratch(torch_wheels, tmp_path):
    target = tmp_path / "torch-cpu"
    target.mkdir()
    (target / "previous.txt").write_text("the install that worked")
    child = subprocess.Popen([sys.executable, "-m", "mee_addon", "install-torch", "--target", str(target),
                              "--source", str(torch_wheels), "--progress", "json"], stdout=subprocess.PIPE, text=True)
    first = json.loads(child.stdout.readline())
    child.terminate()
    assert child.wait(timeout=60) != 0
    assert first["type"] == "progress" and 0 < first["fraction"] < 0.8
    assert [p.name for p in target.iterdir()] == ["previous.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["torch-cpu"]


def test_a_source_without_pytorch_is_refused_with_what_to_do(tmp_path):
    with pytest.raises(InputError, match="pip could not find PyTorch there.*MEE_TORCH_INDEX"):
        torch_install.plan(str(tmp_path))
    assert torch_install.source_arguments(str(tmp_path)) == ["--no-index", "--find-links", str(tmp_path)]
    assert torch_install.source_arguments("https://mirror.example/simple")[:2] == ["--index-url", "https://mirror.example/simple"]
