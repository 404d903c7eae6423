"""The motion bundled with the engine (see README.md), for the demo, the benchmarks and the tests.

The clip's path and its looped playback live here, beside the file, rather than in one of
their users, so that the demo, the benchmarks and the demo clip's renderer all reach them
without importing one another (``bench`` -> ``tracking.benchmark`` -> ``synth.demo_clip`` used to
lead back to ``bench``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..bvh import read_bvh
from ..motion import Motion
from ..retarget import retarget

#: One Bandai Namco walk: 165 frames at 30 fps; the demo's default input.
DEMO_BVH = Path(__file__).resolve().parent / "dataset-2_walk-turn-left_youthful_001.bvh"


def looped_demo_motion(seconds: float) -> Motion:
    """The bundled clip played forwards and backwards until it lasts ``seconds``: real motion, any length."""
    clip = retarget(read_bvh(DEMO_BVH))
    frames = int(round(seconds * clip.fps))
    cycle = np.concatenate([np.arange(clip.num_frames), np.arange(clip.num_frames - 2, 0, -1)])
    index = cycle[np.arange(frames) % len(cycle)]
    return Motion(clip.skeleton, clip.fps, clip.root_translation[index], clip.local_rotations[index])
