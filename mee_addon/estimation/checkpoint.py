"""F_est checkpoints as safetensors: tensors plus the model config and recipe as metadata.

safetensors holds only arrays and strings, so loading a checkpoint can never run code, and
the file says by itself how the model is built and how it was trained.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from safetensors.torch import load_file, safe_open, save_file

from ..errors import InputError
from .model import FEst, ModelConfig

DEFAULT_WEIGHTS = Path(__file__).resolve().parents[1] / "weights" / "fest.safetensors"


def save_checkpoint(path: str | os.PathLike, model: FEst, info: dict) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tensors = {k: v.detach().contiguous().clone() for k, v in model.state_dict().items()}
    tmp = path.with_name(path.name + ".partial")
    save_file(tensors, str(tmp), metadata={"config": model.cfg.to_json(), "info": json.dumps(info, sort_keys=True)})
    os.chmod(tmp, 0o644)  # shipped with the extension: readable by everyone
    os.replace(tmp, path)


def load_checkpoint(path: str | os.PathLike = DEFAULT_WEIGHTS) -> tuple[FEst, dict]:
    """The model in eval mode and the training information stored with it."""
    path = Path(path)
    if not path.exists():
        raise InputError(path, "no F_est weights there", "Train them with: python -m mee_addon train --out " + str(path))
    try:
        with safe_open(str(path), framework="pt") as handle:
            meta = handle.metadata() or {}
        model = FEst(ModelConfig.from_json(meta["config"]))
        model.load_state_dict(load_file(str(path)))
    except (KeyError, OSError, RuntimeError, ValueError, TypeError) as exc:
        raise InputError(path, f"is not an F_est checkpoint this version can read ({exc})", "Train again with: python -m mee_addon train") from exc
    model.eval()
    return model, json.loads(meta.get("info", "{}"))
