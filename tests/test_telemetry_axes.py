"""The synthetic camera's IMU (ACCL, GYRO) read back as a real GoPro's is, and GRAV's axis
convention read off ACCL at rest, for GRAV written as gravity and as a HERO11 writes it."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest

from mee_addon import rotations as rot
from mee_addon.calibration.camera_calibration import camera_gravity
from mee_addon.calibration.grav_axes import grav_axes
from mee_addon.capture.frame_telemetry import telemetry_at_frames
from mee_addon.capture.gpmf import OPENCV_FROM_GOPRO
from mee_addon.capture.video import read_telemetry
from mee_addon.synth import camera_imu, stabilise

FPS, FRAMES = 30.0, 240
#: Poses the camera rests in, a second each, turned between them: (roll, pitch) in degrees.
RESTS = [(0.0, -15.0), (8.0, -25.0), (-6.0, 5.0), (3.0, -40.0)]


def _path() -> tuple[np.ndarray, np.ndarray]:
    """A head camera resting in each of RESTS for a second, turning between them, swaying along x."""
    t = np.arange(FRAMES) / FPS
    keys = np.radians(np.array(RESTS))
    phase = np.clip(t / 2.0, 0, len(RESTS) - 1)  # 1 s rest, 1 s turn
    k = np.minimum(phase.astype(int), len(RESTS) - 2)
    w = np.clip((phase - k - 0.5) * 2, 0, 1)
    w = w * w * (3 - 2 * w)
    roll, pitch = ((1 - w)[:, None] * keys[k] + w[:, None] * keys[k + 1]).T
    level = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])  # OpenCV camera looking along +y, y down
    R_wc = level @ rot.axis_rotation_matrix("Z", roll) @ rot.axis_rotation_matrix("X", pitch)
    p_wc = np.stack([0.01 * np.sin(2 * np.pi * 0.5 * t), np.zeros_like(t), np.full_like(t, 1.6)], axis=1)
    return R_wc, p_wc


def _clip(path, grav_convention: str) -> tuple[np.ndarray, np.ndarray]:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), FPS, (64, 48))
    for n in range(FRAMES):
        writer.write(np.full((48, 64, 3), n % 200, np.uint8))
    writer.release()
    R_wc, p_wc = _path()
    identity = np.broadcast_to(np.eye(3), R_wc.shape).copy()
    stabilise.write_telemetry(path, "hypersmooth-off", R_wc, identity, FPS, p_wc=p_wc, grav_convention=grav_convention, seed=4)
    return R_wc, p_wc


def test_the_camera_imu_reads_back_in_camera_axes_like_a_real_gopros(tmp_path):
    video = tmp_path / "imu.mp4"
    R_wc, p_wc = _clip(video, "down")
    streams = read_telemetry(video)
    accl, gyro = streams["ACCL"], streams["GYRO"]
    assert accl.frame == gyro.frame == "camera" and accl.axes_order == "ZXY" and accl.units == "m/s²"
    assert len(gyro.time_s) == pytest.approx(camera_imu.RATE_HZ["GYRO"] * FRAMES / FPS, abs=1)
    rate = camera_imu.body_rates(R_wc, FPS, gyro.time_s)
    assert np.abs(rate).max() > 0.5  # the camera does turn
    assert np.median(np.linalg.norm(gyro.values - rate, axis=1)) < 0.05  # bias and noise of a real gyro
    resting = np.abs(accl.time_s - 0.5) < 0.3  # the first rest
    up = -R_wc[15].T @ [0.0, 0.0, -1.0]
    mean = accl.values[resting].mean(axis=0)
    assert np.linalg.norm(mean) == pytest.approx(9.81, abs=0.2)
    assert np.degrees(np.arccos(mean @ up / np.linalg.norm(mean))) < 1.0  # reads up, as an accelerometer does
    force = camera_imu.specific_force(R_wc, p_wc, FPS, accl.time_s)
    assert np.median(np.linalg.norm(accl.values - force, axis=1)) < 0.3
    still = camera_imu.specific_force(R_wc, None, FPS, accl.time_s)
    assert np.abs(force - still).max() > 0.08  # the sway's acceleration is in it


def test_the_accelerometer_integrated_twice_lands_where_the_frames_were_filmed_from():
    """The inertial scale of a take rests on this: a walk's bob at 2 Hz and a step's jolt at the
    frame rate's reach, read at 200 Hz and integrated twice, give back the camera's positions at
    the frames (second differences interpolated linearly, as
    before, give 1.07 times the scale here)."""
    t = np.arange(FRAMES) / FPS
    jolt = 0.01 * np.sin(2 * np.pi * 9.0 * t + 1.0) + 0.02 * np.sin(2 * np.pi * 4.0 * t)
    p_wc = np.stack([0.03 * np.sin(2 * np.pi * 2.0 * t), 0.8 * t, 1.6 + jolt], axis=1)
    R_wc = np.broadcast_to(np.eye(3), (FRAMES, 3, 3))
    times = np.arange(int((FRAMES - 1) / FPS * 200) + 1) / 200.0
    accel = camera_imu.specific_force(R_wc, p_wc, FPS, times) - [0.0, 0.0, camera_imu.GRAVITY_MS2]
    velocity = np.concatenate([[0.0 * accel[0]], np.cumsum((accel[1:] + accel[:-1]) / 2, axis=0) / 200.0])
    travel = np.concatenate([[0.0 * accel[0]], np.cumsum((velocity[1:] + velocity[:-1]) / 2, axis=0) / 200.0])
    at_frames = np.stack([np.interp(t, times, travel[:, k]) for k in range(3)], axis=1)
    moved = p_wc - p_wc[0]
    # The start's velocity is the integration's unknown: fitted, as a track's would be.
    fitted = at_frames + t[:, None] * np.linalg.lstsq(t[:, None], moved - at_frames, rcond=None)[0]
    scale = np.sum(fitted[:, [0, 2]] * moved[:, [0, 2]]) / np.sum(fitted[:, [0, 2]] ** 2)
    assert scale == pytest.approx(1.0, abs=0.01)
    assert np.abs(fitted - moved).max() < 0.005


@pytest.mark.parametrize("convention", list(stabilise.GRAV_CONVENTIONS))
def test_gravs_axes_are_read_off_the_accelerometer_at_rest(tmp_path, convention):
    video = tmp_path / f"{convention}.mp4"
    R_wc, _ = _clip(video, convention)
    times = np.arange(FRAMES) / FPS
    telemetry = telemetry_at_frames(video, FRAMES, FPS)
    found = grav_axes(telemetry.grav, telemetry.accl, telemetry.gyro, times)
    signs = stabilise.GRAV_CONVENTIONS[convention]
    np.testing.assert_array_equal(found.up_from_grav, -OPENCV_FROM_GOPRO @ np.diag(signs))
    assert found.decisive and found.error_deg < 1.0 and found.runner_up_deg > 5.0 and found.resolved.all()
    assert found.frames > 60  # the four rests, not the turns
    down = camera_gravity(telemetry, found, tmp_path / "unused.npz")
    true_down = np.einsum("tji,j->ti", R_wc, [0.0, 0.0, -1.0])
    assert np.degrees(np.arccos(np.clip(np.sum(down * true_down, axis=1), -1, 1))).max() < 0.05
    record = found.to_json()
    assert record["checked_against"] == "ACCL at rest" and record["decisive"]


def test_a_camera_always_moving_or_without_accl_gives_no_convention(tmp_path):
    video = tmp_path / "down.mp4"
    _clip(video, "down")
    times = np.arange(FRAMES) / FPS
    telemetry = telemetry_at_frames(video, FRAMES, FPS)
    assert grav_axes(telemetry.grav, None, telemetry.gyro, times) is None
    turning = dataclasses.replace(telemetry.gyro, values=telemetry.gyro.values + 1.0)
    assert grav_axes(telemetry.grav, telemetry.accl, turning, times) is None  # never at rest
