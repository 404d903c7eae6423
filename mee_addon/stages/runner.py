"""The one way to run a stage: inputs checked, timed, outputs committed together, one record.

Every caller (``mee run``, Blender's jobs and background operators, the demo, the tests)
goes through ``run_stage``, so a stage behaves the same wherever it runs.

Committing several files is made all-or-nothing with a journal. The stage writes into
``.staging-<stage>/`` inside the take (same file system, so a rename is atomic); when it has
finished, the record joins them there, a journal listing the renames is written atomically,
the files are renamed into place and the journal removed. A run killed before the journal
exists leaves only the staging folder, which the next run of the stage deletes; one killed
after it is rolled forward by the next run of any stage. Renames replace symlinks in the
take with the new file instead of writing through them to wherever they point.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from .. import __version__, atomic
from ..artefacts import StageRecord, read_stage_record, stage_record_name
from ..errors import InputError, OutputError
from ..pipeline import STAGES, Stage, producer_of
from ..progress import Report, silent
from ..take import Take
from .stage import StageRun


def staging_dir(folder: Path, stage: str) -> Path:
    return folder / f".staging-{stage}"


def journal_path(folder: Path, stage: str) -> Path:
    return folder / f".commit-{stage}.json"


def _remove(path: Path) -> None:
    """Remove a file, a symlink (never its target) or a folder left by an interrupted run."""
    if path.is_symlink() or path.is_file():
        path.unlink()
    elif path.is_dir():
        shutil.rmtree(path)


def recover(folder: Path, stage: str | None = None) -> list[str]:
    """Finish commits that a killed run had decided on; with ``stage``, drop that stage's
    uncommitted staging folder too. Returns what was done, for the record."""
    done = []
    for journal in sorted(folder.glob(".commit-*.json")):
        name = journal.name[len(".commit-"):-len(".json")]
        try:
            plan = json.loads(journal.read_text(encoding="utf-8"))
            _apply(folder, staging_dir(folder, name), plan["files"], plan["remove"])
        except (OSError, ValueError, KeyError, TypeError):
            pass  # a journal not written whole never was one: atomic writes make this a stray
        _remove(journal)
        _remove(staging_dir(folder, name))
        done.append(f"finished the interrupted commit of '{name}'")
    if stage is not None and os.path.lexists(staging_dir(folder, stage)):
        _remove(staging_dir(folder, stage))
        done.append(f"removed what an interrupted '{stage}' run left")
    for stray in folder.glob(".*.partial*"):
        _remove(stray)
    return done


def _apply(folder: Path, staging: Path, files: list[str], remove: list[str]) -> None:
    for name in files:
        source = staging / name
        if source.exists():  # already moved by an earlier, interrupted attempt
            os.replace(source, folder / name)
    for name in remove:
        if os.path.lexists(folder / name):
            (folder / name).unlink()


def _commit(folder: Path, staging: Path, stage: Stage, record: dict[str, Any]) -> None:
    written = [name for name in stage.outputs if (staging / name).is_file()]
    record["outputs"] = written
    atomic.write_json(staging / stage_record_name(stage.name), record)
    files = [*written, stage_record_name(stage.name)]
    stale = [name for name in stage.outputs if name not in written and os.path.lexists(folder / name)]
    atomic.write_json(journal_path(folder, stage.name), {"files": files, "remove": stale})
    _apply(folder, staging, files, stale)
    journal_path(folder, stage.name).unlink()
    shutil.rmtree(staging)


def fingerprint(path: Path, folder: Path) -> dict[str, Any]:
    info = path.stat()
    name = path.name if path.parent == folder else str(path)
    return {"file": name, "bytes": info.st_size, "modified": datetime.fromtimestamp(info.st_mtime, UTC).isoformat()}


def _check_inputs(take: Take, stage: Stage) -> None:
    for name in stage.inputs:
        if not take.has(name):
            raise InputError(take.folder, f"has no {name}, which the '{stage.name}' stage needs",
                             f"Run {producer_of(name)} first")


def _make_staging(folder: Path, stage: Stage) -> Path:
    staging = staging_dir(folder, stage.name)
    try:
        staging.mkdir()
    except OSError as exc:
        raise OutputError(f"cannot write in the take folder {folder} ({exc.strerror}): nothing was changed. "
                          "Make the folder writable, free some disk space, or copy the take elsewhere") from exc
    return staging


def run_stage(take_dir: str | os.PathLike, name: str, report: Report = silent) -> dict[str, Any]:
    """Run the stage ``name`` on the take; its summary. InputError or OutputError on failure,
    with the take's artefacts exactly as they were."""
    if name not in STAGES:
        raise InputError(None, f"unknown stage {name!r}", f"Choose from {', '.join(STAGES)}")
    stage = STAGES[name]
    take = Take(take_dir)
    folder = take.folder
    recover(folder, stage.name)
    _check_inputs(take, stage)
    staging = _make_staging(folder, stage)
    run = StageRun(take, stage, staging, report)
    start = time.perf_counter()
    try:
        summary = stage.function()(run)
        record = {
            "stage": stage.name, "engine_version": __version__, "finished": datetime.now(UTC).isoformat(),
            "seconds": round(time.perf_counter() - start, 3),
            "inputs": [fingerprint(p, folder) for p in [*(take.path(n) for n in (*stage.inputs, *stage.optional_inputs)), *run.used]
                       if p.is_file()],
            "warnings": run.warnings, "summary": summary,
        }
        _commit(folder, staging, stage, record)
    except BaseException as exc:
        if not journal_path(folder, stage.name).exists():  # else the next run rolls the commit forward
            _remove(staging)
        if isinstance(exc, OSError) and exc.errno in atomic.WRITE_ERRNOS:
            raise atomic.write_error(exc, exc.filename or folder) from exc
        raise
    report(1.0, f"{stage.label}: done")
    return summary


def stage_warnings(take_dir: str | os.PathLike, name: str) -> list[str]:
    """The warnings of the stage's last run; [] for a stage that has not run."""
    record: StageRecord | None = read_stage_record(take_dir, name)
    return record.warnings if record else []
