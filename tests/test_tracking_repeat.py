"""The same video tracked twice gives the same trajectory, with several threads at work.

Before every random choice was seeded and the keyframes entered COLMAP's database in order,
two runs of the real GoPro clip differed by up to 3 degrees and 2.6 % of the path
(``scripts/slam_repeat.py``); multi-threaded feature extraction numbered the images in the
order its threads finished, and the mapper breaks ties by those numbers.
"""

from __future__ import annotations

import numpy as np

from mee_addon.synth.demo_clip import render_demo_clip
from mee_addon.tracking.solve import SolveOptions, solve_video


def test_two_runs_agree_exactly(tmp_path):
    render_demo_clip(tmp_path / "clip.mp4", 2.5, seed=4)
    runs = []
    for name in ("first", "second"):
        summary = solve_video(tmp_path / "clip.mp4", tmp_path / name, options=SolveOptions(threads=2))
        with np.load(tmp_path / name / "camera.npz") as data:
            runs.append((summary, dict(data)))
    (a, first), (b, second) = runs
    assert a["registered_fraction"] == b["registered_fraction"] == 1.0
    for key in ("R_wc", "p_wc", "status", "K", "segment", "inliers"):
        assert np.array_equal(first[key], second[key]), key
    assert a["camera"] == b["camera"] and a["keyframes"] == b["keyframes"]
