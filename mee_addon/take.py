"""A take folder: ``take.json`` naming the capture's files, plus one artefact per stage.

``take.json`` is written by people as often as by programs, so it is validated whole when a
take is opened: each entry's type and range, times with a time zone, file names without NUL
bytes, and a size and nesting a text editor would produce. A problem comes back as one
``InputError`` naming the file, the key and what is expected, never as a traceback halfway
through a stage. Stages read the take through ``Take`` and its typed accessors
(``artefacts``), never by string keys into the JSON.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np

from . import atomic
from .errors import InputError
from .input_files import TAKE_JSON_MAX_BYTES, read_limited_text
from .lens import DIST_NAMES
from .protocol import SEGMENT_NAMES, Board

TAKE_FILE = "take.json"
TAKE_VERSION = 1
SIDES = ("left", "right")
#: Deeper JSON than this is no hand-written take; Python's parser would overflow its stack on it.
MAX_DEPTH = 8
#: The entries this version reads; others are kept as they are when the take is written back.
_KNOWN = {"version", "watch_left", "watch_right", "video", "camera_start_wall_time", "board", "camera_rig",
          "camera_intrinsics", "camera_readout_ms", "segments", "swap_watches", "hand_detector", "hold_planted_feet"}
#: The longest rolling-shutter readout take.json accepts (ms): a GoPro reads 10-30 ms a frame,
#: and a readout longer than a 30 fps frame's 33 ms is no camera's.
MAX_READOUT_MS = 40.0
#: How the calibration's time sync sees hands: a learned detector on real footage, the
#: renderer's skin colour on synthetic takes (which is all it can see).
HAND_DETECTORS = ("mediapipe", "skin_colour")


@dataclass(frozen=True)
class CameraRig:
    """How the camera sits on the head and on the board marks, where the user measured it."""

    camera_above_mark_m: float | None = None
    camera_in_head_m: np.ndarray | None = None


@dataclass(frozen=True)
class TakeSpec:
    """What ``take.json`` says, checked."""

    video: str
    #: The watch CSVs; a take may name only its video, to track the camera before the watches are in.
    watch_left: str | None = None
    watch_right: str | None = None
    camera_start_wall_time: datetime | None = None
    board: Board | None = None
    camera_rig: CameraRig = field(default_factory=CameraRig)
    #: The head camera's lens (``_intrinsics``), for ``Lens.from_intrinsics``; None: tracking finds it.
    camera_intrinsics: dict[str, Any] | None = None
    #: The head camera's rolling-shutter readout (ms, top row to bottom; 0: a global shutter);
    #: None: tracking reads it off the map where the camera's gyro allows (``rolling_shutter``).
    camera_readout_ms: float | None = None
    segments: dict[str, tuple[float, float]] = field(default_factory=dict)
    swap_watches: bool = False
    hand_detector: str = "mediapipe"
    #: Whether the estimate holds still the feet F_est calls planted and puts their toes down on the
    #: floor (``estimation.foot_lock``); off for performances whose feet slide on purpose (a skate,
    #: a slide, a moonwalk).
    hold_planted_feet: bool = True
    #: Entries this version does not read, kept so a newer tool's take survives a round trip.
    extra: dict[str, Any] = field(default_factory=dict)

    def watch(self, side: str) -> str | None:
        return self.watch_left if side == "left" else self.watch_right

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {**self.extra, "version": TAKE_VERSION, "video": self.video}
        out.update({f"watch_{side}": self.watch(side) for side in SIDES if self.watch(side) is not None})
        if self.camera_start_wall_time is not None:
            out["camera_start_wall_time"] = self.camera_start_wall_time.isoformat()
        if self.board is not None:
            out["board"] = {"height_m": self.board.height_m, "camera_marks_m": self.board.camera_marks_m.tolist()}
        rig = {k: v for k, v in (("camera_above_mark_m", self.camera_rig.camera_above_mark_m),
                                 ("camera_in_head_m", self.camera_rig.camera_in_head_m)) if v is not None}
        if rig:
            out["camera_rig"] = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in rig.items()}
        if self.camera_intrinsics is not None:
            out["camera_intrinsics"] = dict(self.camera_intrinsics)
        if self.camera_readout_ms is not None:
            out["camera_readout_ms"] = self.camera_readout_ms
        if self.segments:
            out["segments"] = {name: list(span) for name, span in self.segments.items()}
        if self.swap_watches:
            out["swap_watches"] = True
        if self.hand_detector != HAND_DETECTORS[0]:
            out["hand_detector"] = self.hand_detector
        if not self.hold_planted_feet:
            out["hold_planted_feet"] = False
        return out


class _Checker:
    """Reads one take.json's entries, naming the file and the key in every complaint."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, key: str, problem: str, fix: str) -> InputError:
        return InputError(self.path, f"'{key}' {problem}", fix)

    def text(self, obj: dict, key: str, required: bool = True) -> str | None:
        value = obj.get(key)
        if value is None and not required:
            return None
        if not isinstance(value, str) or not value.strip():
            raise self.fail(key, f"is {_shown(value)}; expected a file name (text)",
                            "Name the file relative to the take folder, or give its full path")
        if "\x00" in value:
            raise self.fail(key, "holds a NUL character", "Write the file name again without it")
        return value

    def number(self, obj: dict, key: str, low: float, high: float, where: str | None = None) -> float:
        value = obj.get(key)
        name = where or key
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(name, f"is {_shown(value)}; expected a number", f"Give a number from {low} to {high}")
        number = float(value) if abs(value) < 1e300 else math.inf
        if not (math.isfinite(number) and low <= number <= high):
            raise self.fail(name, f"is {_shown(value)}; expected a number from {low} to {high}", "Measure it again")
        return number

    def vector(self, value: Any, key: str, shape: tuple[int, ...], limit: float) -> np.ndarray:
        fix = f"Give {' x '.join(map(str, shape))} numbers in metres"
        if not _nested_numbers(value) or _shape(value) != shape:
            raise self.fail(key, f"is {_shown(value)}; expected {' x '.join(map(str, shape))} numbers", fix)
        array = np.asarray(value, dtype=np.float64)
        if array.shape != shape or not np.isfinite(array).all() or np.abs(array).max(initial=0.0) > limit:
            raise self.fail(key, f"is {_shown(value)}; expected {shape} finite numbers within ±{limit}", fix)
        return array

    def time(self, obj: dict, key: str) -> datetime | None:
        value = obj.get(key)
        if value is None:
            return None
        fix = "Write it in ISO 8601 with the time zone, e.g. 2026-05-01T14:03:22.120+02:00"
        if not isinstance(value, str) or len(value) > 64:
            raise self.fail(key, f"is {_shown(value)}; expected a time", fix)
        try:
            moment = datetime.fromisoformat(value)
        except ValueError:
            raise self.fail(key, f"is {_shown(value)}, which is not a time", fix) from None
        if moment.tzinfo is None or moment.utcoffset() is None:
            raise self.fail(key, f"is {_shown(value)}, a time without a time zone", fix)
        return moment

    def section(self, obj: dict, key: str) -> dict | None:
        value = obj.get(key)
        if value is None:
            return None
        if not isinstance(value, dict):
            raise self.fail(key, f"is {_shown(value)}; expected an object {{...}}", "See the README's take.json section")
        return value


def _shown(value: Any) -> str:
    text = json.dumps(value) if not isinstance(value, float) or math.isfinite(value) else str(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _shape(value: Any) -> tuple[int, ...] | None:
    """The shape of nested lists, None when ragged (which numpy would refuse to convert)."""
    if not isinstance(value, list):
        return ()
    shapes = {_shape(v) for v in value}
    if len(shapes) > 1 or None in shapes:
        return None
    return (len(value), *(shapes.pop() if shapes else ()))


def _nested_numbers(value: Any) -> bool:
    if isinstance(value, list):
        return all(_nested_numbers(v) for v in value)
    return isinstance(value, (int, float)) and not isinstance(value, bool) and abs(value) < 1e300


def _nesting(text: str) -> int:
    """How deep brackets nest outside strings."""
    depth = deepest = 0
    in_string = escaped = False
    for char in text:
        if in_string:
            escaped, in_string = (False, True) if escaped else (char == "\\", char != '"')
        elif char == '"':
            in_string = True
        elif char in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif char in "]}":
            depth -= 1
    return deepest


def _parse(path: Path, text: str) -> dict[str, Any]:
    # Nesting measured before parsing: the parser recurses once a level, and a hostile file
    # 50,000 levels deep would overflow it.
    deepest = _nesting(text)
    if deepest > MAX_DEPTH:
        raise InputError(path, f"nests {deepest} levels deep; a take has at most {MAX_DEPTH}", "Fix the file or import the take again")
    try:
        take = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(path, f"is not valid JSON ({exc.msg})", "Fix the file or import the take again", line=exc.lineno) from exc
    except ValueError as exc:  # an integer of thousands of digits
        raise InputError(path, "holds a number too long to read", "Fix the file or import the take again") from exc
    if not isinstance(take, dict):
        raise InputError(path, f"holds {type(take).__name__}, not an object", "A take.json is one object {...}; import the take again")
    return take


def _intrinsics(check: _Checker, entry: dict) -> dict[str, Any]:
    """``camera_intrinsics``: a lens of any model in the video's pixels (or in those of the
    width and height it names), normalised to model, fx, fy, cx, cy, dist (+ width, height)."""
    model = entry.get("model", "pinhole")
    if model not in DIST_NAMES:
        raise check.fail("camera_intrinsics.model", f"is {_shown(model)}; expected one of {', '.join(DIST_NAMES)}",
                         "Use pinhole (no distortion), opencv (k1, k2, p1, p2, k3) or fisheye (k1, k2, k3, k4)")
    out: dict[str, Any] = {"model": model}
    out.update({k: check.number(entry, k, 1e-3 if k in ("fx", "fy") else -1e5, 1e5, f"camera_intrinsics.{k}")
                for k in ("fx", "fy", "cx", "cy")})
    names = DIST_NAMES[model]
    dist = entry.get("dist", [])
    fix = f"Give the {model} model's {len(names)} coefficients as a list: [{', '.join(names)}]" if names else \
        "A pinhole has no distortion: leave dist out, or pick the opencv or fisheye model"
    if not (isinstance(dist, list) and _nested_numbers(dist) and all(not isinstance(v, list) for v in dist)):
        raise check.fail("camera_intrinsics.dist", f"is {_shown(dist)}; expected a list of numbers", fix)
    if len(dist) != len(names):
        raise check.fail("camera_intrinsics.dist", f"has {len(dist)} coefficients; a {model} lens has {len(names)}", fix)
    if not all(math.isfinite(float(v)) and abs(v) <= 1e3 for v in dist):
        raise check.fail("camera_intrinsics.dist", f"is {_shown(dist)}; coefficients are finite and within ±1000", fix)
    out["dist"] = [float(v) for v in dist]
    if "width" in entry or "height" in entry:
        out.update({k: int(check.number(entry, k, 1, 16384, f"camera_intrinsics.{k}")) for k in ("width", "height")})
    return out


def parse_take(path: Path, take: dict[str, Any]) -> TakeSpec:
    """The checked contents of a take.json already parsed into ``take``."""
    check = _Checker(path)
    version = take.get("version")
    if version != TAKE_VERSION or isinstance(version, bool):
        raise InputError(path, f"has version {_shown(version)}; this add-on reads version {TAKE_VERSION}", "Import the take again")
    board = None
    if (entry := check.section(take, "board")) is not None:
        board = Board(check.number(entry, "height_m", 0.0, 3.0, "board.height_m"),
                      check.vector(entry.get("camera_marks_m"), "board.camera_marks_m", (4, 3), 10.0))
    rig = CameraRig()
    if (entry := check.section(take, "camera_rig")) is not None:
        above = entry.get("camera_above_mark_m")
        offset = entry.get("camera_in_head_m")
        rig = CameraRig(None if above is None else check.number(entry, "camera_above_mark_m", 0.0, 0.5, "camera_rig.camera_above_mark_m"),
                        None if offset is None else check.vector(offset, "camera_rig.camera_in_head_m", (3,), 0.5))
    intrinsics = None
    if (entry := check.section(take, "camera_intrinsics")) is not None:
        intrinsics = _intrinsics(check, entry)
    readout = take.get("camera_readout_ms")
    if readout is not None:
        readout = check.number(take, "camera_readout_ms", 0.0, MAX_READOUT_MS)
    segments = {}
    for name, span in (check.section(take, "segments") or {}).items():
        if name not in SEGMENT_NAMES:
            raise check.fail(f"segments.{name}", "is not a protocol segment", f"Use one of {', '.join(SEGMENT_NAMES)}")
        if not (isinstance(span, list) and len(span) == 2):
            raise check.fail(f"segments.{name}", f"is {_shown(span)}; expected [start, end]", "Give two times in video seconds")
        start, end = (check.number({"s": v}, "s", 0.0, 1e6, f"segments.{name}") for v in span)
        if not end > start:
            raise check.fail(f"segments.{name}", f"is {_shown(span)}, an empty range", "Give start < end in video seconds")
        segments[name] = (start, end)
    swap = take.get("swap_watches", False)
    if not isinstance(swap, bool):
        raise check.fail("swap_watches", f"is {_shown(swap)}; expected true or false", "Write true or false")
    detector = take.get("hand_detector", HAND_DETECTORS[0])
    if detector not in HAND_DETECTORS:
        raise check.fail("hand_detector", f"is {_shown(detector)}", f"Use one of {', '.join(HAND_DETECTORS)}, or leave it out")
    hold_feet = take.get("hold_planted_feet", True)
    if not isinstance(hold_feet, bool):
        raise check.fail("hold_planted_feet", f"is {_shown(hold_feet)}; expected true or false", "Write true or false")
    return TakeSpec(
        video=check.text(take, "video"), watch_left=check.text(take, "watch_left", required=False),
        watch_right=check.text(take, "watch_right", required=False),
        camera_start_wall_time=check.time(take, "camera_start_wall_time"), board=board, camera_rig=rig,
        camera_intrinsics=intrinsics, camera_readout_ms=readout, segments=segments, swap_watches=swap, hand_detector=detector,
        hold_planted_feet=hold_feet, extra={k: v for k, v in take.items() if k not in _KNOWN},
    )


def read_take_spec(folder: str | os.PathLike) -> TakeSpec:
    path = Path(folder) / TAKE_FILE
    if not os.path.lexists(path):
        raise InputError(folder, f"is not a take folder (no {TAKE_FILE})", "Create one with 'synth' or the Import Take operator")
    text = read_limited_text(path, TAKE_JSON_MAX_BYTES, "take.json")
    return parse_take(path, _parse(path, text))


def write_take(folder: str | os.PathLike, spec: TakeSpec | dict[str, Any]) -> None:
    """Write ``take.json`` atomically (checked first when given as a dict); a symlinked
    take.json is replaced by the file, its target left alone."""
    path = Path(folder) / TAKE_FILE
    if isinstance(spec, dict):
        spec = parse_take(path, {"version": TAKE_VERSION, **spec})
    atomic.write_json(path, spec.to_json())


class Take:
    """One take folder, its checked ``take.json`` and where its files are."""

    def __init__(self, folder: str | os.PathLike) -> None:
        self.folder = Path(folder)
        self.spec = read_take_spec(self.folder)

    def path(self, name: str) -> Path:
        """An artefact of the take, or a file take.json names (relative to the folder, or absolute)."""
        return self.folder / name

    @property
    def video_path(self) -> Path:
        return self.path(self.spec.video)

    def watch_path(self, side: str) -> Path:
        name = self.spec.watch(side)
        if name is None:
            raise InputError(self.path(TAKE_FILE), f"names no watch_{side}", f"Add \"watch_{side}\": the {side} watch's CSV file")
        return self.path(name)

    def has(self, name: str) -> bool:
        return self.path(name).is_file()

    def __repr__(self) -> str:
        return f"Take({str(self.folder)!r})"
