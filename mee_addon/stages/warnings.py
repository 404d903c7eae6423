"""Every warning a take's stages left, in words, for the CLI to print and the panel to show.

The stages keep their warnings where their results are (import.json, stage_slam.json,
calibration.json); this gathers them per stage so that a user running ``mee run`` in a
shell sees the same cautions as one clicking through the panel.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from .record import read_stage


def _json(path: Path) -> dict:
    return json.loads(path.read_text()) if path.exists() else {}


def stage_warnings(take: str | os.PathLike, stage: str) -> list[str]:
    """The warnings of ``stage``'s last run on ``take``; [] for a stage that has not run."""
    folder = Path(take)
    if stage == "import":
        imported = _json(folder / "import.json")
        found = list(imported.get("video", {}).get("warnings", []))
        for side, watch in imported.get("watches", {}).items():
            found += [f"{side} watch ({watch['file']}): {w}" for w in watch.get("warnings", [])]
        return found
    if stage == "slam":
        record = read_stage(folder, "slam") or {}
        warning = record.get("stabilisation", {}).get("warning")
        return [warning] if warning else []
    if stage == "calibrate":
        return [f["message"] for f in _json(folder / "calibration.json").get("findings", [])]
    return []
