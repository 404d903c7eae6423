"""Motions on disk (``.npz``), and finding the best motion a take folder holds."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from . import atomic
from .errors import InputError
from .motion import Motion
from .skeleton import Skeleton

#: A take's motion artefacts, most refined first.
TAKE_MOTIONS = ("motion_opt.npz", "motion_est.npz")


def save_motion(path: str | os.PathLike, motion: Motion) -> None:
    skel = motion.skeleton
    atomic.write_npz(
        path, names=np.array(skel.names), parents=np.array(skel.parents), offsets=skel.offsets,
        fps=np.array(motion.fps), root_translation=motion.root_translation, local_rotations=motion.local_rotations,
    )


def load_motion(path: str | os.PathLike) -> Motion:
    try:
        with np.load(path) as data:
            skel = Skeleton(tuple(str(n) for n in data["names"]), tuple(int(p) for p in data["parents"]), data["offsets"])
            return Motion(skel, float(data["fps"]), data["root_translation"], data["local_rotations"])
    except (OSError, KeyError, ValueError) as exc:
        raise InputError(path, f"is not a motion file this version can read ({exc})", "Re-run the stage that wrote it") from exc


def take_motion(take: str | os.PathLike) -> Motion:
    """The most refined motion in a take folder: optimised if present, else estimated."""
    folder = Path(take)
    for name in TAKE_MOTIONS:
        if (folder / name).exists():
            return load_motion(folder / name)
    raise InputError(folder, f"has no motion yet (looked for {', '.join(TAKE_MOTIONS)})", "Run the pipeline on the take first: python -m mee_addon run TAKE")
