"""IMU calibration, supplement equations 1 and 2, in the engine's notation.

The paper's ``R_x^y`` is our ``R_xy`` (it maps frame ``y`` into frame ``x``): the watch
reports ``R_r^S`` (``ImuStream.quat_xyzw``, reference <- device). On the board the device
axes are the world's, so the averaged board attitude is ``R_r^g``; in the T-pose every joint's
global rotation ``R_g^j`` is the identity (it is the rest pose), so equation 2 reduces to
``R_S^j = (R_r^S_T)^-1 R_r^g``. Every sample then gives ``R_g^j = (R_r^g)^-1 R_r^S R_S^j`` and
``a_g = (R_r^g)^-1 a_r``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from ..capture.imu_stream import ImuStream
from ..errors import InputError
from ..rotations import axis_rotation_matrix
from .segment_ranges import Segment

#: Seconds left out at each end of a segment: its edges are where the user starts moving.
SEGMENT_MARGIN_S = 0.25
MIN_SAMPLES = 10


@dataclass(frozen=True)
class WatchCalibration:
    R_ref_world: np.ndarray  # R_r^g: the watch's reference frame <- world (a yaw)
    R_device_wrist: np.ndarray  # R_S^j: device <- wrist joint, the strap's mounting
    board_spread_deg: float  # how far board samples stray from their mean (noise, or a nudge)
    tpose_spread_deg: float

    @property
    def R_wrist_device(self) -> np.ndarray:
        return self.R_device_wrist.T


def segment_rotations(stream: ImuStream, clock_offset_s: float, segment: Segment, name: str) -> Rotation:
    """The watch's attitudes during ``segment`` (video seconds), edges left out."""
    chosen = segment.contains(stream.time_s - clock_offset_s, SEGMENT_MARGIN_S)
    if chosen.sum() < MIN_SAMPLES:
        raise InputError(
            stream.source, f"has only {int(chosen.sum())} samples in the {name} segment "
            f"({segment.start:.2f}-{segment.end:.2f} s of the video)",
            f"Set the {name} segment to a longer range with --segment {name}=START:END, or record the protocol again",
        )
    return stream.rotation[chosen]


def _mean_and_spread(rotations: Rotation) -> tuple[Rotation, float]:
    mean = rotations.mean()
    spread = np.degrees(np.percentile((mean.inv() * rotations).magnitude(), 95))
    return mean, float(spread)


def best_yaw(matrix: np.ndarray) -> np.ndarray:
    """The rotation about z closest to ``matrix``: both the reference frame and the world have
    z up, so their relation is a yaw, and any tilt on the board is the watch's, not the frame's."""
    yaw = np.arctan2(matrix[1, 0] - matrix[0, 1], matrix[0, 0] + matrix[1, 1])
    return axis_rotation_matrix("Z", yaw)


def calibrate_watch(stream: ImuStream, clock_offset_s: float, board: Segment, tpose: Segment) -> WatchCalibration:
    board_mean, board_spread = _mean_and_spread(segment_rotations(stream, clock_offset_s, board, "board"))
    R_ref_world = best_yaw(board_mean.as_matrix())
    tpose_mean, tpose_spread = _mean_and_spread(segment_rotations(stream, clock_offset_s, tpose, "tpose"))
    R_device_wrist = tpose_mean.as_matrix().T @ R_ref_world
    return WatchCalibration(R_ref_world, R_device_wrist, board_spread, tpose_spread)


def wrist_rotations(quat_xyzw: np.ndarray, calibration: WatchCalibration) -> np.ndarray:
    """``R_g^j`` (T, 3, 3) from raw attitudes ``R_r^S`` (T, 4)."""
    return calibration.R_ref_world.T @ Rotation.from_quat(quat_xyzw).as_matrix() @ calibration.R_device_wrist


def world_acceleration(accel_ref_ms2: np.ndarray, calibration: WatchCalibration) -> np.ndarray:
    """``a_g`` (T, 3) from accelerations in the watch's reference frame (T, 3)."""
    return accel_ref_ms2 @ calibration.R_ref_world
