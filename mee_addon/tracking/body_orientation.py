"""The camera body's orientation in each frame, when the camera stabilised the picture.

The solved trajectory is the stabilised image's; calibration and the head pose need the
body's. Where the video carries IORI, the image's turn is undone with the reading and axes
the data itself supports (``capture.stabilisation.check_convention`` against the solved
frames); where the check cannot decide (a head that hardly turned), GoPro's documented
reading and its ACCL axes are used, and the record says so.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from .. import rotations as rot
from ..capture import stabilisation as stab
from ..capture.frame_telemetry import telemetry_at_frames
from ..capture.gpmf import STABILISED_IORI_DEG, turn_angles_deg
from .trajectory import SOLVED, Trajectory

#: Fewer frame pairs than this cannot choose among the readings.
MIN_PAIRS = 20


@dataclass(frozen=True)
class BodyOrientation:
    R_wc_body: np.ndarray | None  # (N, 3, 3); None when there was nothing to undo
    axes: np.ndarray  # (3, 3) OpenCV camera axes from the telemetry's axes
    record: dict  # what stage_slam.json keeps


def undo_stabilisation(video: str | os.PathLike, traj: Trajectory, fps: float) -> BodyOrientation:
    """The body's orientations from the image's in ``traj``, and what was done and why."""
    telemetry = telemetry_at_frames(video, len(traj.time_s), fps)
    if telemetry.iori is None:
        return BodyOrientation(None, stab.default_axes(), {"corrected": False, "reason": "the video has no IORI"})
    turned = turn_angles_deg(telemetry.iori)
    record = {"iori_median_deg": round(float(np.median(turned)), 3), "iori_max_deg": round(float(turned.max()), 3)}
    # Checked even when there is nothing to undo: the axes found also serve GRAV in calibration.
    check = _check(traj, telemetry.cori, telemetry.iori, fps)
    record["checked_against_pixels"] = check.to_json() if check else None
    if turned.max() <= STABILISED_IORI_DEG:
        axes = check.axes if check and check.axes_decisive else stab.default_axes()
        return BodyOrientation(None, axes, {**record, "corrected": False,
                                            "reason": "IORI stays at identity: the picture was not turned"})
    decisive = check is not None and check.decisive
    convention, axes = (check.best, check.axes) if decisive else (stab.DEFAULT_CONVENTION, stab.default_axes())
    cori = telemetry.cori if telemetry.cori is not None else np.tile([0.0, 0.0, 0.0, 1.0], (len(telemetry.iori), 1))
    turn = stab.image_from_body(cori, telemetry.iori, convention, axes)
    record.update({"corrected": True, "convention": convention})
    if not decisive:
        record["warning"] = ("the solved rotations could not tell how GoPro's IORI is composed (too little head rotation "
                             f"or no CORI); used {stab.DEFAULT_CONVENTION} in GoPro's ACCL axes")
    return BodyOrientation(traj.R_wc @ np.swapaxes(turn, 1, 2), axes, record)


def _check(traj: Trajectory, cori: np.ndarray | None, iori: np.ndarray, fps: float) -> stab.ConventionCheck | None:
    """What the solved frames say about CORI/IORI's reading and axes; None without CORI or
    with too few solved frame pairs to tell."""
    pairs = stab.comparison_pairs(traj.status == SOLVED, traj.segment, fps)
    if cori is None or len(pairs) < MIN_PAIRS:
        return None
    return stab.check_convention(rot.matrix_to_quat(traj.R_wc), cori, iori, pairs)
