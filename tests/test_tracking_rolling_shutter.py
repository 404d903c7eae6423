"""A GoPro's rolling shutter undone with its gyro: the readout read off the map, every keypoint
turned to its frame's middle row before mapping and PnP.

The clip walks 8 m down the synthetic street (``tracking.walk_clip``'s path, glancing ±10° at
0.7 Hz, up to 44°/s, about the median of the street takes' happy walks) through the HERO9 Wide
lens, filmed with a 20 ms readout and nothing else of a GoPro's effects, with the GYRO a
HERO8-or-later writes with HyperSmooth off. Its twin is filmed with a global shutter.
"""

from __future__ import annotations

import numpy as np
import pycolmap
import pytest

from mee_addon import rotations as rot
from mee_addon.capture.video import TelemetryStream
from mee_addon.synth import stabilise
from mee_addon.synth.camera_effects import CameraEffects
from mee_addon.synth.lenses import WIDE
from mee_addon.synth.render import render_video
from mee_addon.synth.street import Street
from mee_addon.tracking.accuracy import slam_metrics
from mee_addon.tracking.rolling_shutter import RollingShutter
from mee_addon.tracking.solve import SolveOptions, solve_video
from mee_addon.tracking.walk_clip import walk_path

FPS = 30.0
SECONDS = 6.0
READOUT_S = 0.02
GLANCE_DEG, GLANCE_HZ = 10.0, 0.7


def _poses() -> tuple[np.ndarray, np.ndarray]:
    R_wc, p_wc = walk_path(SECONDS, FPS)
    t = np.arange(len(R_wc)) / FPS
    yaw = np.radians(GLANCE_DEG) * np.sin(2 * np.pi * GLANCE_HZ * t)
    turn = rot.quat_to_matrix(rot.axis_angle_to_quat(np.stack([np.zeros_like(t), yaw, np.zeros_like(t)], axis=-1)))
    return R_wc @ turn, p_wc


def _filmed(folder, readout_s: float, runs_read: int = 1) -> tuple[tuple[dict, dict], ...]:
    """The clip filmed with ``readout_s``, tracked with its readout read off the map
    (``runs_read`` times) and with none: (summary, metrics) of each run, the readout's first."""
    R_wc, p_wc = _poses()
    video = folder / "head.mp4"
    render_video(Street.lay_out(0, p_wc[:, :2]), WIDE, R_wc, p_wc, video, fps=FPS, effects=CameraEffects(readout_s=readout_s))
    stabilise.write_telemetry(video, "hypersmooth-off", R_wc, np.tile(np.eye(3), (len(R_wc), 1, 1)), FPS, p_wc=p_wc)
    runs = []
    for n, readout in enumerate([None] * runs_read + [0.0]):
        summary = solve_video(video, folder / f"run{n}", WIDE.intrinsics(), SolveOptions(threads=2, readout_s=readout))
        with np.load(folder / f"run{n}" / "camera.npz") as camera:
            runs.append((summary, slam_metrics(dict(camera), R_wc, p_wc, performance_start=0), dict(camera)))
    return tuple(runs[:1] + runs[-1:]) + tuple(runs[1:-1])


@pytest.fixture(scope="module")
def rolling(tmp_path_factory):
    return _filmed(tmp_path_factory.mktemp("rolling"), READOUT_S, runs_read=2)


@pytest.fixture(scope="module")
def global_shutter(tmp_path_factory):
    return _filmed(tmp_path_factory.mktemp("global"), 0.0)


def _gyro(rate: np.ndarray) -> TelemetryStream:
    times = np.linspace(-1.0, 1.0, 401)
    return TelemetryStream("GYRO", times, np.tile(rate, (len(times), 1)), "rad/s", None, None, "camera")


def test_unrolling_puts_each_point_where_a_global_shutter_at_mid_readout_saw_it():
    camera = pycolmap.Camera(model="OPENCV_FISHEYE", width=640, height=360, params=[290.3, 290.3, 320, 180, 0.05, 0.07, -0.11, 0.05])
    rate = np.radians([20.0, 60.0, -10.0])  # camera axes: mostly a yaw
    points = np.random.default_rng(0).uniform([-4, -2, 3], [4, 2, 8], (200, 3))

    def seen(at_s: float) -> np.ndarray:  # the camera turned R(t) = exp(rate t), at rest
        return camera.img_from_cam(points @ rot.quat_to_matrix(rot.axis_angle_to_quat(rate * at_s)))

    global_xy = seen(0.0)
    rolled = global_xy.copy()
    for _ in range(10):  # each point's row fixes its time, its time the row
        rows = rolled[:, 1]
        rolled = np.array([seen((y / 360 - 0.5) * READOUT_S)[k] for k, y in enumerate(rows)])
    shutter = RollingShutter(_gyro(rate), READOUT_S, 360, FPS)
    assert np.max(np.abs(rolled - global_xy)) > 1.5  # what the readout moves them by
    assert np.max(np.linalg.norm(shutter.unroll(rolled, camera, 0) - global_xy, axis=1)) < 0.02
    assert np.max(np.linalg.norm(shutter.roll(global_xy, camera, 0) - rolled, axis=1)) < 0.02


def test_the_readout_is_read_off_the_map_within_a_few_milliseconds(rolling):
    (summary, _, _), _, _ = rolling
    record = summary["rolling_shutter"]
    assert record["source"] == "map" and 15.0 <= record["readout_ms"] <= 23.0, record
    errors = {float(k): v for k, v in record["map_error_px"].items()}
    assert min(errors, key=errors.get) == pytest.approx(1000 * READOUT_S, abs=5.0)


def test_undone_the_camera_is_tracked_twice_as_closely(rolling):
    (_, read, _), (untouched, none, _), _ = rolling
    assert untouched["rolling_shutter"]["readout_ms"] == 0.0 and untouched["rolling_shutter"]["source"] == "given"
    assert read["slam_registered_fraction"] == none["slam_registered_fraction"] == 1.0
    # Measured: 1.90 -> 0.86 cm and 1.29 -> 0.36 degrees.
    assert read["slam_pos_err_cm"] < 0.6 * none["slam_pos_err_cm"], (read, none)
    assert read["slam_rot_err_deg"] < 0.5 * none["slam_rot_err_deg"], (read, none)


def test_a_global_shutter_is_left_as_filmed(global_shutter):
    (summary, read, _), (_, none, _) = global_shutter
    record = summary["rolling_shutter"]
    assert record["source"] == "map" and record["readout_ms"] == 0.0, record
    assert read == none


def test_two_runs_read_the_same_readout_and_give_the_same_trajectory(rolling):
    (first, _, camera), _, (again, _, camera_again) = rolling
    assert first["rolling_shutter"] == again["rolling_shutter"]
    for key in ("R_wc", "p_wc", "status"):
        assert np.array_equal(camera[key], camera_again[key]), key
