"""Which stages of a take are up to date: what *Run All* resumes from, and what the panel shows.

A stage is up to date when it has run and nothing it read has changed since: each stage's
record keeps the size and time of every file it read (its artefact inputs and the user's
files, the video and watch CSVs), so a re-run calibration, an edited take.json or a new
keypoints.json makes every later stage that read them out of date. A stage that has not
run waits when an input is missing that an earlier stage makes.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from ..artefacts import read_stage_record
from ..errors import InputError
from ..pipeline import STAGES, producer_of
from ..take import Take
from .outcome import result_line
from .runner import fingerprint

#: The states a stage can be in, as ``StageState.state`` says them.
STATES = ("done", "out_of_date", "not_run", "waiting")


@dataclass(frozen=True)
class StageState:
    stage: str
    state: str
    #: One line for the user: what it did, what changed, or what it waits for.
    reason: str
    seconds: float | None = None
    #: What the last run found, in one line (``outcome.result_line``); "" before a run.
    result: str = ""
    #: The files it reads: those its last run read, else the artefacts it will need.
    reads: tuple[str, ...] = ()


def stage_state(take_dir: str | os.PathLike, name: str) -> StageState:
    """Where the stage ``name`` stands on the take."""
    stage = STAGES[name]
    take = Take(take_dir)
    missing = [n for n in stage.inputs if not take.has(n)]
    declared = (*stage.inputs, *(n for n in stage.optional_inputs if take.has(n)))
    try:
        record = read_stage_record(take.folder, name)
    except InputError as exc:
        return StageState(name, "out_of_date", f"its record is unreadable ({exc}): run it again", reads=declared)
    if record is None:
        if missing:
            return StageState(name, "waiting", f"needs {missing[0]}: run {producer_of(missing[0])} first", reads=declared)
        return StageState(name, "not_run", "not run yet", reads=declared)
    ran = {"seconds": record.seconds, "result": result_line(name, record.summary),
           "reads": tuple(seen["file"] for seen in record.inputs)}
    if missing:
        return StageState(name, "out_of_date", f"{missing[0]} is gone: run {producer_of(missing[0])} again", **ran)
    for seen in record.inputs:
        path = take.folder / seen["file"] if not os.path.isabs(seen["file"]) else Path(seen["file"])
        if not path.is_file():
            return StageState(name, "out_of_date", f"{seen['file']} is gone since it ran", **ran)
        now = fingerprint(path, take.folder)
        if (now["bytes"], now["modified"]) != (seen["bytes"], seen["modified"]):
            return StageState(name, "out_of_date", f"{now['file']} changed since it ran", **ran)
    summary = f"done in {record.seconds:.1f} s"
    if record.warnings:
        summary += f", {len(record.warnings)} warning{'s' if len(record.warnings) > 1 else ''}"
    return StageState(name, "done", summary, **ran)


def stage_states(take_dir: str | os.PathLike) -> list[StageState]:
    """Every stage's state, in pipeline order."""
    return [stage_state(take_dir, name) for name in STAGES]


def stages_to_run(take_dir: str | os.PathLike) -> list[str]:
    """What *Run All* runs: the first stage that is not up to date and every stage after it."""
    names = list(STAGES)
    first = next((i for i, s in enumerate(stage_states(take_dir)) if s.state != "done"), len(names))
    return names[first:]
