"""``eval``: a take's metrics against its ground truth (``gt.npz``), DESIGN.md section 3.

Each evaluator looks at the artefacts its stage writes and returns nothing when they are
absent, so a metric whose stage did not run is missing from the result, never zero.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..artefacts import read_stage_record
from ..calibration.evaluate import evaluate_calibration
from ..errors import InputError
from ..estimation.metrics import evaluate_take_motion
from ..keypoints.evaluate import evaluate_seen_wrists
from ..stages import STAGES
from ..tracking.accuracy import evaluate_slam
from .head_tracked import evaluate_head_tracked

Evaluator = Callable[[Path, dict, str], dict]

#: Evaluators in pipeline order; each gets (take folder, ground truth arrays, "est" or "opt").
EVALUATORS: list[Evaluator] = [evaluate_slam, evaluate_calibration, evaluate_take_motion, evaluate_head_tracked,
                               evaluate_seen_wrists]


def load_ground_truth(take: Path) -> dict[str, np.ndarray]:
    path = take / "gt.npz"
    if not path.exists():
        raise InputError(take, "has no gt.npz, so there is nothing to score against", "Evaluate a take made by 'synth'")
    with np.load(path) as data:
        return dict(data)


def evaluate_take(take: str | os.PathLike, motion: str = "est") -> dict:
    folder = Path(take)
    gt = load_ground_truth(folder)
    result: dict = {}
    for evaluator in EVALUATORS:
        result.update(evaluator(folder, gt, motion))
    seconds = {name: record.seconds for name in STAGES if (record := read_stage_record(folder, name))}
    result["seconds"] = seconds
    return result
