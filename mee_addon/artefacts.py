"""Typed views of what stages leave in a take folder (numpy only).

Several places read what another stage wrote: the calibration reads the import summary, the
estimate and the Blender layer read the calibration's SLAM-to-world transform, the panel and
the command line read every stage's warnings. Each file is read and decoded here, once, so
a renamed entry breaks one function instead of six modules, and a damaged file is an
``InputError`` that says to run its stage again.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError
from .similarity import Similarity
from .tracking.main_segment import main_segment

IMPORT_JSON = "import.json"
CALIBRATION_JSON = "calibration.json"


def stage_record_name(stage: str) -> str:
    return f"stage_{stage}.json"


def _read_json(path: Path, stage: str) -> dict[str, Any]:
    fix = f"Run the '{stage}' stage again"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise InputError(path, f"cannot be read ({exc})", fix) from exc
    if not isinstance(data, dict):
        raise InputError(path, "is not a JSON object", fix)
    return data


def _decode(path: Path, stage: str, build):
    """``build(data)`` on the file's JSON; a missing or mistyped entry names the file and the stage to re-run."""
    data = _read_json(path, stage)
    try:
        return build(data)
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise InputError(path, f"lacks or mistypes an entry ({exc!r})", f"Run the '{stage}' stage again") from exc


@dataclass(frozen=True)
class VideoSummary:
    file: str
    frames: int
    fps: float
    duration_s: float
    width: int
    height: int
    stabilised: bool | None
    telemetry: dict[str, Any]
    camera_start_wall_time: str
    warnings: list[str]

    @classmethod
    def from_json(cls, d: dict) -> VideoSummary:
        return cls(str(d["file"]), int(d["frames"]), float(d["fps"]), float(d["duration_s"]), int(d["width"]),
                   int(d["height"]), d.get("stabilised"), dict(d.get("telemetry", {})), str(d["camera_start_wall_time"]),
                   [str(w) for w in d.get("warnings", [])])


@dataclass(frozen=True)
class WatchSummary:
    file: str
    samples: int
    rate_hz: float
    duration_s: float
    #: Where the watch's first sample falls on the video's clock, by the two wall clocks.
    first_sample_on_video_s: float
    #: Watch motion clock minus video time, by wall clock: what the swing sync refines.
    coarse_clock_offset_s: float
    warnings: list[str]

    @classmethod
    def from_json(cls, d: dict) -> WatchSummary:
        return cls(str(d["file"]), int(d["samples"]), float(d["rate_hz"]), float(d["duration_s"]),
                   float(d["first_sample_on_video_s"]), float(d["coarse_clock_offset_s"]), [str(w) for w in d.get("warnings", [])])


@dataclass(frozen=True)
class ImportSummary:
    """``import.json``: what the readers found in the take's files."""

    video: VideoSummary
    watches: dict[str, WatchSummary]

    def to_json(self) -> dict:
        from dataclasses import asdict

        return {"video": asdict(self.video), "watches": {side: asdict(w) for side, w in self.watches.items()}}

    @classmethod
    def from_json(cls, d: dict) -> ImportSummary:
        return cls(VideoSummary.from_json(d["video"]), {side: WatchSummary.from_json(w) for side, w in d["watches"].items()})

    def warnings(self) -> list[str]:
        found = list(self.video.warnings)
        for side, watch in self.watches.items():
            found += [f"{side} watch ({watch.file}): {w}" for w in watch.warnings]
        return found


@dataclass(frozen=True)
class Finding:
    """Something the calibration noticed that the user should know: an error or a note."""

    code: str
    severity: str  # "error" or "info"
    message: str

    def to_json(self) -> dict:
        return {"code": self.code, "severity": self.severity, "message": self.message}


@dataclass(frozen=True)
class SegmentSpan:
    start_s: float
    end_s: float
    confidence: float
    source: str


@dataclass(frozen=True)
class CalibrationSummary:
    """``calibration.json``, in the parts that other stages and the interface read."""

    segments: dict[str, SegmentSpan]
    performance_start: int
    findings: list[Finding]
    plots: list[str]
    world_from_slam: Similarity | None
    #: How far the aligned vertical is from the camera's gravity sensor, when the video has GRAV.
    vertical_vs_grav: dict[str, Any] | None
    #: Per watch: its clock offset (``sync.offset_s``) and calibration, as written.
    watches: dict[str, dict[str, Any]] = field(default_factory=dict)
    #: The SLAM model (camera.npz ``segment``) the alignment holds for, when it ran.
    slam_model: int | None = None
    #: Other SLAM models joined to that one across a gap: each one's coordinates into its.
    joined_models: dict[int, Similarity] = field(default_factory=dict)

    @classmethod
    def from_json(cls, d: dict) -> CalibrationSummary:
        camera = d.get("camera") or {}
        fit = camera.get("world_from_slam")
        return cls(
            segments={name: SegmentSpan(float(s["start_s"]), float(s["end_s"]), float(s["confidence"]), str(s["source"]))
                      for name, s in d["segments"].items()},
            performance_start=int(d["performance_start"]),
            findings=[Finding(str(f["code"]), str(f["severity"]), str(f["message"])) for f in d.get("findings", [])],
            plots=[str(p) for p in d.get("plots", [])],
            world_from_slam=None if fit is None else Similarity.from_json(fit),
            vertical_vs_grav=camera.get("vertical_vs_grav"),
            watches=dict(d.get("watches", {})),
            slam_model=None if camera.get("slam_model") is None else int(camera["slam_model"]),
            joined_models={int(b["model"]): Similarity.from_json(b["main_from_model"])
                           for b in camera.get("other_models", []) if b.get("joined")},
        )

    def clock_offset_s(self, side: str) -> float:
        return float(self.watches[side]["sync"]["offset_s"])

    def aligned_models(self, segment: np.ndarray, counted: np.ndarray) -> list[tuple[np.ndarray, Similarity]]:
        """Which of the ``counted`` items of a per-item SLAM model index (``camera.npz``'s
        frames, ``points.ply``'s points) the world alignment holds for, per model: a mask and
        the transform into the aligned model's coordinates (the aligned model's own first, then
        each joined one's). Items of any other model are in coordinates of their own and would
        land anywhere. A calibration from before it named its model held for the model of most
        counted items."""
        model = self.slam_model if self.slam_model is not None else main_segment(segment[counted])
        parts = [(counted & (segment == model), Similarity(1.0, np.eye(3), np.zeros(3)))]
        return parts + [(counted & (segment == joined), into) for joined, into in self.joined_models.items()]


@dataclass(frozen=True)
class StageRecord:
    """``stage_<name>.json``: when a stage last finished, what it read and wrote, what it warned."""

    stage: str
    seconds: float
    finished: str
    inputs: list[dict[str, Any]]
    outputs: list[str]
    warnings: list[str]
    #: The stage's own summary (its result on the command line).
    summary: dict[str, Any]

    @classmethod
    def from_json(cls, d: dict) -> StageRecord:
        return cls(str(d["stage"]), float(d["seconds"]), str(d["finished"]), list(d.get("inputs", [])),
                   [str(o) for o in d.get("outputs", [])], [str(w) for w in d.get("warnings", [])], dict(d.get("summary", {})))


def read_import(folder: str | os.PathLike) -> ImportSummary:
    path = Path(folder) / IMPORT_JSON
    if not path.exists():
        raise InputError(folder, f"has not been imported (no {IMPORT_JSON})", "Run the import stage first")
    return _decode(path, "import", ImportSummary.from_json)


def read_calibration(folder: str | os.PathLike) -> CalibrationSummary | None:
    """The calibration, or None before the calibrate stage has run."""
    path = Path(folder) / CALIBRATION_JSON
    return _decode(path, "calibrate", CalibrationSummary.from_json) if path.exists() else None


def read_stage_record(folder: str | os.PathLike, stage: str) -> StageRecord | None:
    """The stage's last record, or None if it has not run."""
    path = Path(folder) / stage_record_name(stage)
    return _decode(path, stage, StageRecord.from_json) if path.exists() else None
