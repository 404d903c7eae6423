"""The camera's orientation telemetry (CORI, IORI, GRAV) on the video's frames, and its IMU.

GoPro writes the orientation streams about once a frame but on the telemetry track's own
timing (payloads of about a second, samples spread across each), so they are interpolated
onto frame times: quaternions by slerp, the gravity direction linearly and renormalised.
Values keep the stored axes; ``capture.stabilisation`` finds how CORI/IORI's map to the
camera's, ``calibration.grav_axes`` how GRAV's do. The IMU (ACCL, GYRO) is kept at its own
rate of about 200 Hz, for what needs it whole (the gyro sync), and only where its column
order is known, so that it is in the camera's axes.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from .. import rotations as rot
from .video import TelemetryStream, read_telemetry


@dataclass(frozen=True)
class FrameTelemetry:
    """Per-frame values, None for a stream the file does not hold."""

    cori: np.ndarray | None  # (N, 4) x, y, z, w: the body's orientation since the first frame
    iori: np.ndarray | None  # (N, 4) the image's turn against the body
    grav: np.ndarray | None  # (N, 3) unit gravity direction in the body frame
    accl: TelemetryStream | None = None  # m/s², OpenCV camera axes, about 200 Hz
    gyro: TelemetryStream | None = None  # rad/s, OpenCV camera axes


def _quaternions_at(stream: TelemetryStream, times: np.ndarray) -> np.ndarray:
    q = rot.quat_continuous(stream.values)
    right = np.clip(np.searchsorted(stream.time_s, times), 1, len(q) - 1)
    left = right - 1
    span = np.maximum(stream.time_s[right] - stream.time_s[left], 1e-9)
    w = np.clip((times - stream.time_s[left]) / span, 0.0, 1.0)
    return rot.quat_slerp(q[left], q[right], w)


def _directions_at(stream: TelemetryStream, times: np.ndarray) -> np.ndarray:
    v = np.stack([np.interp(times, stream.time_s, stream.values[:, k]) for k in range(3)], axis=1)
    return v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-12)


def telemetry_at_frames(path: str | os.PathLike, frames: int, fps: float) -> FrameTelemetry:
    """CORI, IORI and GRAV at each of the video's ``frames`` (frame i at i / fps), and the IMU."""
    streams = read_telemetry(path)
    times = np.arange(frames) / fps

    def pick(key: str, width: int, at) -> np.ndarray | None:
        stream = streams.get(key)
        if stream is None or len(stream.time_s) < 2 or stream.values.shape[1] != width:
            return None
        return at(stream, times)

    return FrameTelemetry(pick("CORI", 4, _quaternions_at), pick("IORI", 4, _quaternions_at), pick("GRAV", 3, _directions_at),
                          camera_imu(streams, "ACCL"), camera_imu(streams, "GYRO"))


def camera_imu(streams: dict[str, TelemetryStream], key: str) -> TelemetryStream | None:
    """``streams``' ACCL or GYRO where its axes are known to be the camera's, else None."""
    stream = streams.get(key)
    return stream if stream is not None and stream.frame == "camera" and len(stream.time_s) >= 2 else None
