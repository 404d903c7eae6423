"""``slam``: the head camera's pose in every frame of the take's video, and a sparse point cloud.

Writes ``camera.npz`` and ``points.ply`` (see ``mee_addon.tracking``); the frame counts, lost
spans, segments and the lens are its summary in ``stage_slam.json``. The lens is
``take.json``'s ``camera_intrinsics`` (any OpenCV model, in the video's pixels) when the user
knows it; otherwise the ChArUco board in view, the GoPro lens table or self-calibration
(``tracking.lens_choice``), and the record says which, with the values used. The rolling
shutter's readout is ``camera_readout_ms`` where the user knows it, else read off the map
(``tracking.rolling_shutter``). The summary's
warnings (a self-calibration held at a bound, stabilisation that could not be read) become the
stage's warnings.
"""

from __future__ import annotations

import dataclasses

from ..take import TakeSpec
from ..tracking.solve import SolveOptions, solve_video
from .stage import StageRun

#: The options every run of the stage uses; all cores by default.
OPTIONS = SolveOptions()


def options_for(spec: TakeSpec) -> SolveOptions:
    """The stage's options with what take.json knows of the camera."""
    if spec.camera_readout_ms is None:
        return OPTIONS
    return dataclasses.replace(OPTIONS, readout_s=spec.camera_readout_ms / 1000.0)


def run(run: StageRun) -> dict:
    take = run.take
    summary = solve_video(run.use(take.video_path), run.output("camera.npz").parent, take.spec.camera_intrinsics,
                          options_for(take.spec), run.report)
    for warning in summary["warnings"]:
        run.warn(warning)
    return summary
