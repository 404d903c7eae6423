"""What each watch records during a synthetic session, written as a SensorLog CSV.

A watch does not know the world: it reports its attitude in its own reference frame
(z up, yaw arbitrary), its acceleration in its own device frame, on its own clock, at
about 30 Hz with jitter, through a sensor with noise, strapped on at an angle nobody
measured. Each of those is drawn here and written to the ground truth so the calibration
stages can be scored against it.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime, timedelta
from pathlib import Path

import numpy as np

from .. import rotations as rot
from ..capture.watch_csv import angular_velocity_device, write_watch_csv
from . import protocol as proto
from .true_acceleration import acceleration_at

RATE_HZ = 30.0
JITTER_S = 0.003
ACCEL_NOISE_MS2 = 0.06
ATTITUDE_NOISE_DEG = 0.15
GYRO_NOISE_RADS = 0.01
#: A watch accelerometer's usual full scale (16 g). The performer's step from the protocol into a clip
#: that starts mid-stride comes nearest: up to 14 g on the clips of the pipeline's figures.
FULL_SCALE_MS2 = 16 * 9.81
#: Where the watches lie on the board (board frame; device axes along the board's).
ON_BOARD = {"left": np.array([0.12, 0.25, 0.01]), "right": np.array([-0.12, 0.25, 0.01])}


@dataclass(frozen=True)
class WatchTruth:
    """The unknowns the calibration stages must recover for one watch."""

    side: str
    R_wrist_device: np.ndarray  # mounting rotation: device axes in the wrist joint's frame
    device_in_wrist: np.ndarray  # device centre in the wrist joint's frame, metres
    R_ref_world: np.ndarray  # the watch's reference frame: a yaw only
    motion_clock_at_video_zero: float  # seconds since reboot when the video started
    wall_clock_error_s: float  # its loggingTime minus the true wall time


def nominal_mount(side: str) -> np.ndarray:
    """Device axes on the wrist in the T-pose: face up, x along the forearm towards the hand."""
    x = np.array([1.0, 0.0, 0.0]) if side == "left" else np.array([-1.0, 0.0, 0.0])
    z = np.array([0.0, 0.0, 1.0])
    return np.stack([x, np.cross(z, x), z], axis=1)


def draw_truth(side: str, rng: np.random.Generator) -> WatchTruth:
    tilt = rng.normal(size=3)
    tilt *= np.radians(rng.uniform(8.0, 20.0)) / np.linalg.norm(tilt)
    mount = rot.quat_to_matrix(rot.axis_angle_to_quat(tilt)) @ nominal_mount(side)
    yaw = rng.uniform(-np.pi, np.pi)
    return WatchTruth(
        side=side,
        R_wrist_device=mount,
        device_in_wrist=np.array([-0.03 if side == "left" else 0.03, 0.0, 0.025]),
        R_ref_world=rot.axis_rotation_matrix("Z", yaw),
        motion_clock_at_video_zero=float(rng.uniform(20_000.0, 90_000.0)),
        wall_clock_error_s=float(rng.choice([-1, 1]) * rng.uniform(0.15, 0.45)),
    )


def device_world_poses(
    wrist_pos: np.ndarray, wrist_rot: np.ndarray, truth: WatchTruth, times: np.ndarray, board_origin: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Device rotation (T, 3, 3) and centre (T, 3) in the world, frame by frame.

    On the board until the strap-on segment, then carried to the wrist and worn.
    """
    worn_rot = wrist_rot @ truth.R_wrist_device
    worn_pos = wrist_pos + (wrist_rot @ truth.device_in_wrist[:, None])[..., 0]
    board_pos = board_origin + ON_BOARD[truth.side]
    s0, s1 = proto.SEGMENTS["strap_on"]
    w = proto.ramp(times, s0, s1)
    q = rot.quat_slerp(np.broadcast_to(rot.matrix_to_quat(np.eye(3)), (len(times), 4)), rot.matrix_to_quat(worn_rot), w)
    lift = 0.15 * np.sin(np.pi * w)[:, None] * [0.0, 0.0, 1.0]
    pos = board_pos * (1 - w[:, None]) + worn_pos * w[:, None] + lift
    return rot.quat_to_matrix(q), pos


def sample_times(duration_s: float, rng: np.random.Generator) -> np.ndarray:
    """Jittered ~30 Hz sample times (video clock) inside the video, with two duplicated rows."""
    steps = 1.0 / RATE_HZ + rng.normal(0.0, JITTER_S, size=int(duration_s * RATE_HZ) + 10)
    times = rng.uniform(0.1, 0.3) + np.cumsum(np.clip(steps, 0.01, None))
    times = times[times < duration_s - 0.3]
    dup = rng.choice(np.arange(10, len(times) - 10), size=2, replace=False)
    return np.sort(np.concatenate([times, times[dup]]))


def write_watch(
    path: Path,
    truth: WatchTruth,
    device_rot: np.ndarray,
    device_pos: np.ndarray,
    fps: float,
    camera_wall_start: datetime,
    rng: np.random.Generator,
    separator: str = ",",
) -> None:
    """Sample the device's true motion at the watch's times, add sensor noise, write the CSV."""
    frames = len(device_pos)
    times = sample_times(frames / fps, rng)
    src = times * fps
    lo = np.minimum(np.floor(src).astype(int), frames - 2)
    t = src - lo
    q_world = rot.matrix_to_quat(device_rot)
    q = rot.quat_slerp(q_world[lo], q_world[lo + 1], t)
    # A watch reports its true acceleration (not equation 3's, which training derives from positions),
    # averaged over its sample period, up to its accelerometer's full scale.
    acc = np.clip(acceleration_at(device_pos, fps, times, 1.0 / RATE_HZ), -FULL_SCALE_MS2, FULL_SCALE_MS2)
    # The gyro measures the true rotation rate; the fused attitude carries its own noise.
    gyro = angular_velocity_device(times, q) + rng.normal(0.0, GYRO_NOISE_RADS, size=(len(times), 3))
    noise = rng.normal(size=(len(times), 3)) * np.radians(ATTITUDE_NOISE_DEG)
    q = rot.quat_multiply(rot.axis_angle_to_quat(noise), q)
    q_ref = rot.quat_multiply(rot.matrix_to_quat(truth.R_ref_world), q)
    acc_ref = (acc + rng.normal(0.0, ACCEL_NOISE_MS2, size=acc.shape)) @ truth.R_ref_world.T
    wall = camera_wall_start + timedelta(seconds=float(times[0]) + truth.wall_clock_error_s)
    write_watch_csv(
        path, times + truth.motion_clock_at_video_zero, rot.quat_continuous(q_ref), acc_ref,
        start_wall_time=wall, gyro_rads=gyro, separator=separator,
    )
