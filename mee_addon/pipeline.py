"""The pipeline: one ``Stage`` record per step, in the order a take goes through them.

This is the one list a new stage is added to (beside its own module in ``stages/``). Every
caller reads it: ``run_stage`` checks inputs and commits outputs by it, the command line
and the panel take names and labels from it, ``doctor`` and the preferences what packages
each step needs. It imports nothing beyond the standard library, so ``doctor`` can answer
in a Python without numpy, and the extension can register in a Blender without scipy.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Stage:
    """One step of the pipeline, as every caller (command line, Blender, demo, tests) sees it."""

    name: str
    #: What the button says, as animators know the step.
    label: str
    #: The module (under ``mee_addon.stages``) whose ``run(StageRun) -> dict`` does the work;
    #: imported only when the stage runs, so a Blender without its packages still registers.
    module: str
    #: Artefacts that must be in the take before it runs (``take.json`` or an earlier stage's).
    inputs: tuple[str, ...]
    #: Every artefact it may write; one it does not write in a run is removed, so nothing stale stays behind.
    outputs: tuple[str, ...]
    #: Artefacts it uses when they are there.
    optional_inputs: tuple[str, ...] = ()
    #: Import names of the packages it needs beyond numpy (for ``doctor`` and the preferences).
    packages: tuple[str, ...] = ()
    #: One line for tooltips: what the stage does.
    description: str = ""

    def function(self) -> Callable[[Any], dict[str, Any]]:
        """The stage's ``run(StageRun) -> dict``."""
        return importlib.import_module(f"{__package__}.stages.{self.module}").run


_PLOTS = ("calibration_signals.png", "calibration_sync.png", "calibration_camera.png")

#: Stage name -> record, in pipeline order.
STAGES: dict[str, Stage] = {stage.name: stage for stage in (
    Stage("import", "Import", "import_take", inputs=("take.json",),
          outputs=("imu_left.npz", "imu_right.npz", "import.json"), packages=("scipy", "cv2"),
          description="Read the watch CSVs and the video, and what their clocks say"),
    Stage("slam", "Solve Camera", "slam", inputs=("take.json",), outputs=("camera.npz", "points.ply"),
          packages=("scipy", "cv2", "pycolmap"), description="Track the head camera through the video"),
    Stage("calibrate", "Calibrate", "calibrate", inputs=("take.json", "import.json", "imu_left.npz", "imu_right.npz"),
          optional_inputs=("camera.npz",), outputs=("calibration.json", "calibrated.npz", *_PLOTS),
          packages=("scipy", "cv2", "matplotlib"),
          description="Find the protocol, synchronise the clocks, align the watches and the camera to the world"),
    Stage("estimate", "Estimate Motion", "estimate", inputs=("take.json", "calibrated.npz"),
          optional_inputs=("calibration.json", "points.ply"), outputs=("motion_est.npz", "contacts_est.npz"),
          packages=("scipy", "torch", "safetensors", "roma"), description="Full-body motion from the calibrated sensors"),
    Stage("keypoints", "Find Hands", "keypoints", inputs=("take.json", "camera.npz", "calibration.json", "motion_est.npz"),
          outputs=("keypoints.json",), packages=("cv2",),
          description="Each hand's wrist in every frame of the head camera's video"),
    Stage("optimise", "Optimise Motion", "optimise",
          inputs=("motion_est.npz", "contacts_est.npz", "keypoints.json", "camera.npz", "calibration.json"),
          outputs=("motion_opt.npz",), packages=("torch", "safetensors", "roma"),
          description="Refine the motion in the learned manifold so the wrists meet the hand keypoints"),
)}


def producer_of(name: str) -> str:
    """Which stage makes the artefact ``name``, in words for an error message."""
    makers = [stage.name for stage in STAGES.values() if name in stage.outputs]
    return f"the '{makers[0]}' stage" if makers else "Import Take again"
