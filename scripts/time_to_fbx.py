# ruff: noqa: I001
"""How long a new user waits from a fresh Blender to an exported FBX, through the operators alone:
install the platform zip, (install PyTorch,) Import Take, Run All, Export Performer. Prints
each step's wall time as JSON.

Run it in the bpy module's Python as a stock Blender would be (the project's packages hidden,
an empty user folder):

    PYTHONPATH=tests/blender_scripts/hide_project_packages BLENDER_USER_RESOURCES=$(mktemp -d) \\
        .venv/bin/python scripts/time_to_fbx.py dist/mee_mocap-0.1.0-linux_x64.zip TAKE out.fbx --torch-wheels DIR

Without ``--torch-wheels`` the stages that need PyTorch run in ``MEE_ENGINE_PYTHON`` (Blender
5.2 here: this machine has PyTorch's CPU build for Python 3.11 only).
"""

import argparse
import json
import os
import time

import bpy

import addon_utils  # importing bpy first is what puts addon_utils on the path

MODULE = "bl_ext.user_default.mee_mocap"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("zip")
    parser.add_argument("take")
    parser.add_argument("fbx")
    parser.add_argument("--torch-wheels", default=None)
    args = parser.parse_args()
    steps: dict[str, float] = {}
    start = time.perf_counter()

    def step(name, operator, **kwargs):
        began = time.perf_counter()
        operator(**kwargs)
        steps[name] = round(time.perf_counter() - began, 1)

    step("install_extension", bpy.ops.extensions.package_install_files, filepath=args.zip, repo="user_default",
         enable_on_install=True)
    assert addon_utils.check(MODULE)[1], "the extension did not enable"
    if args.torch_wheels:
        os.environ["MEE_TORCH_INDEX"] = args.torch_wheels
        step("install_pytorch", bpy.ops.mee.install_torch)
    bpy.ops.wm.read_homefile(use_empty=True)
    step("import_take", bpy.ops.mee.import_take, directory=args.take)
    step("run_all", bpy.ops.mee.run_all)
    step("export_fbx", bpy.ops.mee.export_performer, filepath=args.fbx, file_format="fbx", preset="unity")
    steps["total"] = round(time.perf_counter() - start, 1)
    print("TIMES " + json.dumps({"blender": bpy.app.version_string, "fbx_bytes": os.path.getsize(args.fbx), **steps}))


main()
