"""A take folder: ``take.json`` naming the capture's files, plus one artefact per stage.

Every stage reads its inputs through here and writes with ``atomic``, so a take can be
moved, re-run stage by stage, and inspected with nothing but a text editor.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from . import atomic
from .errors import InputError

TAKE_FILE = "take.json"
TAKE_VERSION = 1


def read_take(folder: str | os.PathLike) -> dict[str, Any]:
    path = Path(folder) / TAKE_FILE
    if not path.exists():
        raise InputError(folder, f"is not a take folder (no {TAKE_FILE})", "Create one with 'synth' or the Import Take operator")
    try:
        take = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise InputError(path, f"is not valid JSON ({exc.msg})", "Fix the file or import the take again", line=exc.lineno) from exc
    if take.get("version") != TAKE_VERSION:
        raise InputError(path, f"has version {take.get('version')!r}; this add-on reads version {TAKE_VERSION}", "Import the take again")
    return take


def write_take(folder: str | os.PathLike, take: dict[str, Any]) -> None:
    atomic.write_json(Path(folder) / TAKE_FILE, {"version": TAKE_VERSION, **take})
