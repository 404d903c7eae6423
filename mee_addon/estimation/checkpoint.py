"""Model checkpoints as safetensors: tensors plus the model config and recipe as metadata.

safetensors holds only arrays and strings, so loading a checkpoint can never run code, and
the file says by itself how the model is built and how it was trained. F_est and the motion
manifold are both stored this way; a model may be stored in float16 to ship small, and is
always loaded in float32.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import torch
from safetensors.torch import load_file, safe_open, save_file

from ..errors import InputError
from .model import FEst, ModelConfig

DEFAULT_WEIGHTS = Path(__file__).resolve().parents[1] / "weights" / "fest.safetensors"
Model = TypeVar("Model", bound=torch.nn.Module)


def save_checkpoint(path: str | os.PathLike, model: torch.nn.Module, info: dict, half: bool = False) -> None:
    """Write ``model`` (which carries its config as ``cfg``) atomically; ``half`` stores its
    floating-point tensors in float16."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tensors = {k: v.detach().contiguous().clone() for k, v in model.state_dict().items()}
    if half:
        tensors = {k: v.half() if v.is_floating_point() else v for k, v in tensors.items()}
    tmp = path.with_name(path.name + ".partial")
    save_file(tensors, str(tmp), metadata={"config": model.cfg.to_json(), "info": json.dumps(info, sort_keys=True)})
    os.chmod(tmp, 0o644)  # shipped with the extension: readable by everyone
    os.replace(tmp, path)


def read_checkpoint(path: str | os.PathLike, build: Callable[[str], Model], what: str, train_command: str) -> tuple[Model, dict]:
    """The model ``build`` makes from the stored config, with the stored weights, in eval mode,
    and the training information stored with it."""
    path = Path(path)
    if not path.exists():
        raise InputError(path, f"no {what} weights there", f"Train them with: {train_command} --out {path}")
    try:
        with safe_open(str(path), framework="pt") as handle:
            meta = handle.metadata() or {}
        model = build(meta["config"])
        tensors = {k: v.float() if v.is_floating_point() else v for k, v in load_file(str(path)).items()}
        loaded = model.load_state_dict(tensors, strict=False)
        missing = sorted(set(loaded.missing_keys) - set(getattr(model, "OPTIONAL_BUFFERS", ())))
        if missing or loaded.unexpected_keys:
            raise RuntimeError(f"missing tensors {missing}, unexpected {sorted(loaded.unexpected_keys)}")
    except (KeyError, OSError, RuntimeError, ValueError, TypeError) as exc:
        raise InputError(path, f"is not a {what} checkpoint this version can read ({exc})", f"Train again with: {train_command}") from exc
    model.eval()
    return model, json.loads(meta.get("info", "{}"))


def load_checkpoint(path: str | os.PathLike = DEFAULT_WEIGHTS) -> tuple[FEst, dict]:
    """F_est in eval mode and the training information stored with it."""
    return read_checkpoint(path, lambda config: FEst(ModelConfig.from_json(config)), "F_est", "python -m mee_addon train")
