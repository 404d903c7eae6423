"""What a stage used and made, written beside its artefacts as ``stage_<name>.json``.

So a take can say which inputs, parameters and software produced each file, and a user
can tell a stale artefact from a fresh one without re-running anything.
"""

from __future__ import annotations

import json
import os
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from .. import __version__, atomic


def _fingerprint(path: Path) -> dict[str, Any]:
    stat = path.stat()
    return {"file": path.name, "bytes": stat.st_size, "modified": datetime.fromtimestamp(stat.st_mtime, UTC).isoformat()}


def record_stage(take: Path, stage: str, *, inputs: list[str], outputs: list[str], seconds: float, **details: Any) -> dict:
    record = {
        "stage": stage,
        "engine_version": __version__,
        "finished": datetime.now(UTC).isoformat(),
        "seconds": round(seconds, 3),
        "inputs": [_fingerprint(take / name) for name in inputs if (take / name).exists()],
        "outputs": outputs,
        **details,
    }
    atomic.write_json(take / f"stage_{stage}.json", record)
    return record


def read_stage(take: str | os.PathLike, stage: str) -> dict[str, Any] | None:
    path = Path(take) / f"stage_{stage}.json"
    return json.loads(path.read_text()) if path.exists() else None
