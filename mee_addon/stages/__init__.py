"""The pipeline's stages, in the order a take goes through them.

Each stage is a function ``run(take_dir, report) -> dict`` that reads earlier artefacts of
the take, writes its own atomically, and records what it used in ``stage_<name>.json``.
A stage's failure leaves every earlier artefact as it was.

A stage's module is imported when the stage first runs: the extension names the stages at
registration, inside a Blender that may have none of the packages the stages need (scipy,
OpenCV, pycolmap, torch), and must still register for BVH import and export.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from pathlib import Path

from ..progress import Report

StageFn = Callable[[Path, Report], dict]

#: Stage name -> the module that runs it, in pipeline order.
_MODULES = {"import": "import_take", "slam": "slam", "calibrate": "calibrate", "estimate": "estimate"}


def _stage(module: str) -> StageFn:
    def run(take_dir: Path, report: Report) -> dict:
        return importlib.import_module(f"{__name__}.{module}").run(take_dir, report)

    run.__name__ = run.__qualname__ = f"{module}.run"
    return run


#: Stage name -> function, in pipeline order.
STAGES: dict[str, StageFn] = {name: _stage(module) for name, module in _MODULES.items()}
