"""The inputs of the stages a person sets between runs: the board's height, where the camera
sits on a mark, the head camera's lens and rolling-shutter readout, the hand detector and
whether planted feet are held still, all kept in take.json.

Kept in take.json, not in Blender, so the command line, a re-run and the next session see
the same choices, and every stage that read take.json is then out of date by the same rule
as for any changed input (``stages.status``). Each value is checked by take.json's own
reader before anything is written, so a bad one names its key and leaves the file as it was.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

from .protocol import ABOVE_MARK_M, BOARD
from .take import TakeSpec, read_take_spec, write_take


@dataclass(frozen=True)
class TakeSettings:
    """The values the stages will use: take.json's, else the protocol's defaults."""

    board_height_m: float
    camera_above_mark_m: float
    #: ``camera_intrinsics`` (any OpenCV model, the video's pixels); None: tracking finds the lens.
    lens: dict[str, Any] | None
    #: ``camera_readout_ms`` (0: a global shutter); None: tracking reads it off the map.
    readout_ms: float | None
    hand_detector: str
    hold_planted_feet: bool


def current_settings(take_dir: str | os.PathLike) -> TakeSettings:
    return _settings_of(read_take_spec(take_dir))


def _settings_of(spec: TakeSpec) -> TakeSettings:
    above = spec.camera_rig.camera_above_mark_m
    return TakeSettings((spec.board or BOARD).height_m, ABOVE_MARK_M if above is None else above, spec.camera_intrinsics,
                        spec.camera_readout_ms, spec.hand_detector, spec.hold_planted_feet)


def save_settings(take_dir: str | os.PathLike, **changes: Any) -> list[str]:
    """Write the ``TakeSettings`` fields in ``changes`` into take.json; the names of those that
    changed (nothing is written when none did). InputError, naming the key, for a bad value."""
    spec = read_take_spec(take_dir)
    before = _settings_of(spec)
    changed = [name for name, value in changes.items() if getattr(before, name) != value]
    if changed:
        write_take(take_dir, _with(spec, changes))
    return changed


def _with(spec: TakeSpec, changes: dict[str, Any]) -> dict[str, Any]:
    """take.json's entries with ``changes`` made, for ``write_take`` to check and write."""
    entries = spec.to_json()
    if "board_height_m" in changes:
        marks = (spec.board or BOARD).camera_marks_m
        entries["board"] = {"height_m": changes["board_height_m"], "camera_marks_m": marks.tolist()}
    if "camera_above_mark_m" in changes:
        entries["camera_rig"] = {**entries.get("camera_rig", {}), "camera_above_mark_m": changes["camera_above_mark_m"]}
    if "lens" in changes:
        entries.pop("camera_intrinsics", None)
        if changes["lens"] is not None:
            entries["camera_intrinsics"] = dict(changes["lens"])
    if "readout_ms" in changes:
        entries.pop("camera_readout_ms", None)
        if changes["readout_ms"] is not None:
            entries["camera_readout_ms"] = changes["readout_ms"]
    if "hand_detector" in changes:
        entries["hand_detector"] = changes["hand_detector"]
    if "hold_planted_feet" in changes:
        entries["hold_planted_feet"] = changes["hold_planted_feet"]
    return entries
