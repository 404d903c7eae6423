"""The shipped motion manifold: ``weights/manifold.safetensors`` (float16, loaded as float32)."""

from __future__ import annotations

import os
from pathlib import Path

from ..estimation.checkpoint import read_checkpoint
from .manifold import ManifoldConfig, MotionManifold

DEFAULT_MANIFOLD = Path(__file__).resolve().parents[1] / "weights" / "manifold.safetensors"


def load_manifold(path: str | os.PathLike = DEFAULT_MANIFOLD) -> tuple[MotionManifold, dict]:
    """The autoencoder in eval mode, with the training summary stored beside its weights."""
    return read_checkpoint(path, lambda config: MotionManifold(ManifoldConfig.from_json(config)), "motion manifold",
                           "python -m mee_addon train-manifold")
