"""``slam``: the head camera's pose in every frame of the take's video, and a sparse point cloud.

Writes ``camera.npz`` and ``points.ply`` (see ``mee_addon.tracking``) and records the frame
counts, lost spans, segments and intrinsics in ``stage_slam.json``. Intrinsics come from
``take.json``'s ``camera_intrinsics`` (fx, fy, cx, cy in the video's pixels) when the user
knows them; otherwise they are estimated, and the estimate is recorded.
"""

from __future__ import annotations

import numbers
import time
from pathlib import Path

from ..errors import InputError
from ..progress import Report
from ..take import TAKE_FILE, read_take
from ..tracking.solve import SolveOptions, solve_video
from .record import record_stage

#: The options every run of the stage uses; all cores by default.
OPTIONS = SolveOptions()
_KEYS = ("fx", "fy", "cx", "cy")


def _intrinsics(take: dict, folder: Path) -> dict[str, float] | None:
    given = take.get("camera_intrinsics")
    if given is None:
        return None
    if not isinstance(given, dict) or any(not isinstance(given.get(k), numbers.Real) for k in _KEYS):
        raise InputError(folder / TAKE_FILE, f"camera_intrinsics is {given!r}",
                         'Give it as {"fx": ..., "fy": ..., "cx": ..., "cy": ...} in pixels of the video, or remove it')
    return {k: float(given[k]) for k in _KEYS}


def run(folder: Path, report: Report) -> dict:
    start = time.perf_counter()
    take = read_take(folder)
    summary = solve_video(folder / take["video"], folder, _intrinsics(take, folder), OPTIONS, report)
    record_stage(folder, "slam", inputs=[take["video"], TAKE_FILE], outputs=["camera.npz", "points.ply"],
                 seconds=time.perf_counter() - start, **summary)
    return summary
