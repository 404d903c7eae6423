"""A take's calibration as one value: every step's result, and the two artefacts made from it.

``calibrated.npz`` is what motion estimation reads (``estimation.inputs``), on the video's
frame times; ``calibration.json`` is everything found, for the user (panel, plots, findings)
and for the stages after it (``artefacts.CalibrationSummary`` reads it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..artefacts import Finding
from ..capture.video import TelemetryStream
from .camera_calibration import CameraResult
from .clock_choice import WatchClock
from .grav_axes import GravAxes
from .segment_ranges import Segment
from .swing_sync import SwingSync
from .video_signals import VideoSignals
from .watches import Watch
from .wrists import WristResult


@dataclass(frozen=True)
class Calibration:
    times: np.ndarray  # the video's frame times
    segments: dict[str, Segment]  # video seconds, in the order performed
    performance_start: int  # first frame of the performance
    swap_watches: bool
    watches: dict[str, Watch]  # by wrist
    sync: SwingSync
    clocks: dict[str, WatchClock]  # by wrist: the swing's and the gyro's offsets, and the one used
    wrists: dict[str, WristResult]
    camera: CameraResult
    grav_axes: GravAxes | None  # GRAV's convention read off ACCL, where the video has both
    video: VideoSignals
    camera_gyro: TelemetryStream | None  # the camera's GYRO, for the sync plot
    findings: list[Finding]

    def arrays(self) -> dict[str, np.ndarray]:
        """``calibrated.npz``; the head's poses only when the camera was aligned."""
        head = {"head_rot": self.camera.head_rot, "head_pos": self.camera.head_pos} if self.camera.aligned else {}
        return {"time_s": self.times,
                "wrist_rot": np.stack([wrist.calibrated.rot for wrist in self.wrists.values()], axis=1),
                "wrist_acc": np.stack([wrist.calibrated.acc for wrist in self.wrists.values()], axis=1),
                "wrist_acc_measured": np.stack([~wrist.unmeasured for wrist in self.wrists.values()], axis=1),
                "performance_start": np.array(self.performance_start), **head}

    def to_json(self, plots: list[str]) -> dict:
        """``calibration.json``, naming the ``plots`` drawn of it."""
        return {
            "segments": {name: segment.to_json() for name, segment in self.segments.items()},
            "performance_start": self.performance_start, "swap_watches": self.swap_watches,
            "watches": {side: self._watch_json(side) for side in self.watches},
            "camera": self.camera.summary, "hand_detector": self.video.hand_detector,
            "grav_axes": self.grav_axes.to_json() if self.grav_axes is not None else None,
            "findings": [finding.to_json() for finding in self.findings], "plots": plots,
        }

    def _watch_json(self, side: str) -> dict:
        wrist, calibration = self.wrists[side], self.wrists[side].calibration
        return {"file": self.watches[side].file, "R_r_g": calibration.R_ref_world.tolist(),
                "R_S_j": calibration.R_device_wrist.tolist(), "board_spread_deg": round(calibration.board_spread_deg, 3),
                "tpose_spread_deg": round(calibration.tpose_spread_deg, 3), "sync": self.clocks[side].to_json(),
                "held_frames": int(wrist.held.sum()), "unmeasured_frames": int(wrist.unmeasured.sum())}
