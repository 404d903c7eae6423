"""The pipeline's stages, in the order a take goes through them.

Each stage is a function ``run(take_dir, report) -> dict`` that reads earlier artefacts of
the take, writes its own atomically, and records what it used in ``stage_<name>.json``.
A stage's failure leaves every earlier artefact as it was.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from ..progress import Report
from . import calibrate, estimate, import_take, slam

StageFn = Callable[[Path, Report], dict]

#: Stage name -> function, in pipeline order.
STAGES: dict[str, StageFn] = {
    "import": import_take.run,
    "slam": slam.run,
    "calibrate": calibrate.run,
    "estimate": estimate.run,
}
