"""What a synthetic head camera's own IMU reads: GYRO and ACCL, as every GoPro writes them.

A GoPro records its gyroscope and accelerometer whatever its settings (HERO5 and later, at
about 200 Hz), so every synthetic take carries them, stabilised or not. The gyro reads the
body's rotation rate in its own axes; the accelerometer reads specific force, the body's
acceleration minus gravity's, so a camera at rest reads +9.81 m/s² upward. Both through a
sensor with a bias and white noise, quantised as GoPro stores them (int16 over SCAL), with the
columns in the order a stream's ORIN names. The samples lie where ``capture.gpmf.sample_times``
puts them when it reads the file back: spread evenly over each payload's span.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import rotations as rot
from ..capture.gpmf import orin_matrix, sample_times
from .gpmf_writer import UNIT_SCALE as INT16_FULL_SCALE
from .gpmf_writer import StreamData
from .true_acceleration import acceleration_at

RATE_HZ = {"ACCL": 200.0, "GYRO": 200.0}
#: Column order of both streams (GoPro axes Z, X, Y: up, right, forward), as a HERO5 stores them.
ORIN = "ZXY"
#: int16 counts per unit, as a HERO5 writes SCAL for each: about ±78 m/s² and ±87 rad/s full scale.
SCALE = {"ACCL": 418.0, "GYRO": 374.0}
UNITS = {"ACCL": "m/s\xb2", "GYRO": "rad/s"}
NAMES = {"ACCL": "Accelerometer", "GYRO": "Gyroscope"}
GRAVITY_MS2 = 9.81
#: Per-axis sensor bias (standard deviation of the constant drawn per take) and white noise per sample.
BIAS = {"ACCL": 0.05, "GYRO": 0.01}
NOISE = {"ACCL": 0.08, "GYRO": 0.01}


@dataclass(frozen=True)
class PayloadSpans:
    """Where each GPMF payload lies on the video's clock, as the reader will time its samples."""

    starts_s: np.ndarray
    ends_s: np.ndarray  # clipped to the video's end, as the reader clips them

    @classmethod
    def of(cls, durations_ms: list[int], video_s: float) -> PayloadSpans:
        ends = np.cumsum(durations_ms) / 1000.0
        starts = ends - np.asarray(durations_ms) / 1000.0
        return cls(starts, np.maximum(np.minimum(ends, video_s), starts))

    def counts(self, rate_hz: float) -> np.ndarray:
        return np.round(rate_hz * (self.ends_s - self.starts_s)).astype(int)


def _frame_position(times: np.ndarray, frames: int, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """The frame before each time and how far towards the next it is (held at the ends)."""
    position = np.clip(times * fps, 0.0, frames - 1.0)
    before = np.minimum(np.floor(position).astype(int), frames - 2)
    return before, position - before


def body_rates(R_wc: np.ndarray, fps: float, times: np.ndarray) -> np.ndarray:
    """Angular velocity (rad/s) in the body's own axes at ``times``: the rotation between
    consecutive frames, per second, placed midway between them and interpolated, so the
    rate leads or lags nothing."""
    steps = rot.quat_to_axis_angle(rot.matrix_to_quat(np.swapaxes(R_wc[:-1], 1, 2) @ R_wc[1:])) * fps
    middles = (np.arange(len(steps)) + 0.5) / fps
    return np.stack([np.interp(times, middles, steps[:, k]) for k in range(3)], axis=1)


def specific_force(R_wc: np.ndarray, p_wc: np.ndarray | None, fps: float, times: np.ndarray) -> np.ndarray:
    """What an accelerometer on the body reads at ``times`` (m/s², body axes): its acceleration
    (none when ``p_wc`` is None) plus gravity's upward reaction.

    The body moves along the cubic spline through the frames' centres (``true_acceleration``).
    (Second differences interpolated linearly, as before 2026-12-24, are the
    acceleration of a smoothing spline that passes beside the frames: twice integrated, they
    gave the true camera paths of eight street and room takes 1.02-1.12 times their scale.)"""
    before, w = _frame_position(times, len(R_wc), fps)
    q = rot.matrix_to_quat(R_wc)
    R = rot.quat_to_matrix(rot.quat_slerp(q[before], q[before + 1], w))
    force = np.tile([0.0, 0.0, GRAVITY_MS2], (len(times), 1))
    if p_wc is not None:
        force += acceleration_at(p_wc, fps, times)
    return np.einsum("tji,tj->ti", R, force)


def imu_streams(R_wc: np.ndarray, p_wc: np.ndarray | None, fps: float, spans: PayloadSpans,
                rng: np.random.Generator) -> list[tuple[StreamData, np.ndarray]]:
    """ACCL and GYRO for the payloads ``spans``, each with its sample count per payload.

    ``R_wc`` (T, 3, 3) are the camera body's orientations at the frames (OpenCV camera axes),
    ``p_wc`` (T, 3) its centres or None for a camera whose acceleration is left out.
    """
    stored_from_camera = orin_matrix(ORIN).T
    out = []
    for key in ("ACCL", "GYRO"):
        counts = spans.counts(RATE_HZ[key])
        times = sample_times(counts, spans.starts_s, spans.ends_s)
        true = specific_force(R_wc, p_wc, fps, times) if key == "ACCL" else body_rates(R_wc, fps, times)
        read = true + rng.normal(0.0, BIAS[key], size=3) + rng.normal(0.0, NOISE[key], size=true.shape)
        # Beyond full scale (8 g) a sensor saturates: the synthetic performer's step from the protocol
        # into a clip that starts mid-stride jolts the head camera by 5 g for a frame, which the
        # spline through the frames overshoots to 8.
        read = np.clip(read, -INT16_FULL_SCALE / SCALE[key], INT16_FULL_SCALE / SCALE[key])
        stream = StreamData(key, NAMES[key], read @ stored_from_camera.T, scale=SCALE[key], units=UNITS[key], orin=ORIN)
        out.append((stream, counts))
    return out
