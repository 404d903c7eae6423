"""Synthetic takes for the SLAM accuracy table: the protocol, then ~30 s of walking and turning.

Each Bandai Namco clip lasts a few seconds, so it is played forwards and backwards until the
performance lasts ``--seconds``; the walk then comes back on itself, which keeps the room
small and still turns the head through the clip's turn many times.

    .venv/bin/python scripts/slam_takes.py --out /tmp/slam_takes CLIP.bvh [CLIP.bvh ...]

Clips come from ../shared/data/bandai-namco-motion.tar.xz, extracted outside the repository.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np

from mee_addon.bvh import read_bvh, write_bvh
from mee_addon.motion import Motion
from mee_addon.retarget import retarget
from mee_addon.synth.session import synthesise


def looped(motion: Motion, seconds: float) -> Motion:
    """``motion`` played back and forth until it lasts ``seconds``."""
    frames = int(round(seconds * motion.fps))
    cycle = np.concatenate([np.arange(motion.num_frames), np.arange(motion.num_frames - 2, 0, -1)])
    index = cycle[np.arange(frames) % len(cycle)]
    return Motion(motion.skeleton, motion.fps, motion.root_translation[index], motion.local_rotations[index])


def make_take(clip: Path, out: Path, seconds: float, seed: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        bvh = Path(tmp) / clip.name
        write_bvh(bvh, looped(retarget(read_bvh(clip)), seconds))
        return synthesise(bvh, out, seed=seed)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("clips", nargs="+", type=Path)
    parser.add_argument("--out", type=Path, required=True, help="folder that receives one take per clip")
    parser.add_argument("--seconds", type=float, default=30.0, help="performance length (default 30)")
    args = parser.parse_args()
    for seed, clip in enumerate(args.clips):
        summary = make_take(clip, args.out / clip.stem, args.seconds, seed)
        print(json.dumps({"clip": clip.name, **summary}))


if __name__ == "__main__":
    main()
