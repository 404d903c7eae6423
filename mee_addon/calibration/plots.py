"""Pictures of a calibration, as in the supplement's figures 3 and 4, for a user to check it by eye.

Drawn with matplotlib's Agg canvas directly (no pyplot), so no global backend is switched
in whichever process, Blender's included, runs the stage.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from scipy.spatial.transform import Rotation

from ..atomic import atomic_path
from ..capture.imu_stream import smooth_acceleration
from ..capture.video import TelemetryStream
from ..rotations import quat_continuous
from .camera_calibration import AlignmentPlot
from .clock_choice import WatchClock
from .gyro_sync import STEP_S, rate_on_grid
from .result import Calibration
from .segment_ranges import Segment
from .swing_sync import SwingSync
from .video_signals import VideoSignals
from .watches import Watch
from .wrists import WristResult

SIGNALS_PNG, SYNC_PNG, CAMERA_PNG = "calibration_signals.png", "calibration_sync.png", "calibration_camera.png"
_SEGMENT_COLOURS = {"board": "tab:blue", "tpose": "tab:green", "still": "tab:olive", "swing": "tab:red"}
_AXIS_COLOURS = ("tab:red", "tab:green", "tab:blue", "black")


def _save(figure: Figure, path: str | os.PathLike) -> None:
    FigureCanvasAgg(figure)
    with atomic_path(path) as tmp:
        figure.savefig(tmp, format="png", dpi=80)


def _shade(ax, segments: dict[str, Segment], label: bool) -> None:
    for name, segment in segments.items():
        colour = _SEGMENT_COLOURS.get(name, "tab:purple")
        ax.axvspan(segment.start, segment.end, color=colour, alpha=0.15, lw=0)
        if label:
            tag = f"{name}{'*' if segment.source == 'manual' else ''}\n{segment.confidence:.2f}"
            ax.text((segment.start + segment.end) / 2, 1.02, tag, transform=ax.get_xaxis_transform(),
                    ha="center", va="bottom", fontsize=7)


def _quaternions(R: np.ndarray) -> np.ndarray:
    """Sign-continuous (x, y, z, w): unlike Euler angles they never wrap, so the curves are smooth."""
    return quat_continuous(Rotation.from_matrix(R).as_quat())


def plot_signals(path: str | os.PathLike, times: np.ndarray, wrists: dict[str, WristResult], video: VideoSignals,
                 segments: dict[str, Segment]) -> None:
    """Raw (reference frame) and calibrated (world) accelerations and attitudes of both
    watches at the frame ``times``, and the video's two signals, with the segments shaded
    (manual ones starred)."""
    figure = Figure(figsize=(15, 12))
    axes = figure.subplots(5, 1, sharex=True)
    rows = [("acc", "raw", "raw acceleration\nreference frame (m/s²)"),
            ("acc", "calibrated", "calibrated acceleration\nworld, filtered (m/s²)"),
            ("rot", "raw", "raw attitude R_r^S\nquaternion"),
            ("rot", "calibrated", "calibrated wrist\nrotation R_g^j, quaternion")]
    for ax, (key, which, title) in zip(axes, rows, strict=False):
        for side, style in (("left", "-"), ("right", ":")):
            signals = getattr(wrists[side], which)
            values = signals.acc if key == "acc" else _quaternions(signals.rot)
            for axis in range(values.shape[1]):
                ax.plot(times, values[:, axis], style, color=_AXIS_COLOURS[axis], lw=0.8)
        ax.set_ylabel(title, fontsize=8)
    video_ax = axes[4]
    video_ax.semilogy(video.time_s, np.maximum(video.change, 1e-3), color="black", lw=0.8)
    video_ax.set_ylabel(f"video: frame change,\ngrey levels (black);\nhand signal (orange,\n{video.hand_detector})", fontsize=8)
    hands_ax = video_ax.twinx()
    hands_ax.plot(video.time_s, video.hands, color="tab:orange", lw=0.8)
    for n, ax in enumerate(axes):
        _shade(ax, segments, label=n == 0)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("video time (s); solid: left watch, dotted: right watch; x red, y green, z blue, w black")
    figure.tight_layout()
    _save(figure, path)


def _clock_title(side: str, clock: WatchClock) -> str:
    text = (f"{side}: {clock.method} {1000 * (clock.offset_s - clock.coarse_offset_s):+.0f} ms from the wall clocks "
            f"(swing residual {1000 * clock.swing.residual_s:.1f} ms")
    if clock.gyro is not None:
        text += f", gyro correlation {clock.gyro.peak_correlation:.2f}, swing - gyro {1000 * clock.swing_minus_gyro_s:+.1f} ms"
    return text + ")"


def plot_sync(path: str | os.PathLike, swing: Segment, video: VideoSignals, watches: dict[str, Watch], sync: SwingSync,
              clocks: dict[str, WatchClock], camera_gyro: TelemetryStream | None) -> None:
    """The swings: each watch's downward acceleration on the video clock by the coarse
    (dotted) and the swing's (solid) offset, against the video's hand signal, with the
    video's swing tops marked; and, where the camera has a gyro, the rotation rates while
    the camera was carried to the marks, each watch's by its gyro offset."""
    gyros = {side: clock.gyro for side, clock in clocks.items() if clock.gyro is not None}
    figure = Figure(figsize=(12, 9 if gyros and camera_gyro is not None else 5))
    axes = figure.subplots(2 if gyros and camera_gyro is not None else 1, 1, squeeze=False)[:, 0]
    window = (swing.start - 0.5, swing.end + 0.5)
    ax = axes[0]
    inside = (video.time_s >= window[0]) & (video.time_s <= window[1])
    hands = video.hands[inside]
    ax.plot(video.time_s[inside], hands / max(hands.max(), 1e-9), color="black", lw=1.5,
            label=f"video hand signal ({video.hand_detector})")
    for (side, watch), colour in zip(watches.items(), ("tab:blue", "tab:red"), strict=True):
        down = -smooth_acceleration(watch.stream.accel_ms2[:, 2])
        clock = sync.clocks[side]
        for offset, style, what in ((clock.coarse_offset_s, ":", "coarse"), (clock.offset_s, "-", "swing")):
            t = watch.stream.time_s - offset
            keep = (t >= window[0]) & (t <= window[1])
            scale = max(np.abs(down[keep]).max(), 1e-9) if keep.any() else 1.0
            ax.plot(t[keep], down[keep] / scale, style, color=colour, lw=1, label=f"{side} watch, {what} offset")
    for top in sync.video_tops_s:
        ax.axvline(top, color="grey", lw=0.8)
    ax.set_xlabel("video time (s); grey lines: frames with the hands closest (sub-frame)")
    ax.set_ylabel("normalised: -vertical acceleration, hand signal")
    ax.set_title("\n".join(_clock_title(side, clock) for side, clock in clocks.items()), fontsize=8)
    ax.legend(fontsize=7, loc="lower left")
    ax.grid(alpha=0.3)
    if len(axes) > 1:
        _plot_gyro(axes[1], camera_gyro, watches, clocks)
    figure.tight_layout()
    _save(figure, path)


def _plot_gyro(ax, camera_gyro: TelemetryStream, watches: dict[str, Watch], clocks: dict[str, WatchClock]) -> None:
    """Rotation rates while the camera is carried: the camera's, and each watch's by the clock it was given."""
    start, end = next(clock.gyro for clock in clocks.values() if clock.gyro is not None).window_s
    grid = np.arange(start, end, STEP_S)
    ax.plot(grid, rate_on_grid(camera_gyro.time_s, camera_gyro.values, grid, 0.0), color="black", lw=1.2, label="camera |ω|")
    for (side, clock), colour in zip(clocks.items(), ("tab:blue", "tab:red"), strict=True):
        stream = watches[side].stream
        t = stream.time_s - clock.offset_s
        keep = (t >= start) & (t <= end)
        gyro = clock.gyro
        shared = "" if gyro is None else f" (gyro correlation {gyro.peak_correlation:.2f}, {len(gyro.burst_offsets_s)} turns matched)"
        ax.plot(t[keep], np.linalg.norm(stream.gyro_rads[keep], axis=1), ".-", color=colour, lw=0.8, ms=2,
                label=f"{side} watch |ω| by its {clock.method} clock{shared}")
    ax.set_xlabel("video time (s): the camera carried to the board marks and back")
    ax.set_ylabel("rotation rate (rad/s)")
    ax.legend(fontsize=7, loc="upper right")
    ax.grid(alpha=0.3)


def plot_alignment(path: str | os.PathLike, plot: AlignmentPlot) -> None:
    """As the supplement's figure 2: the camera on its four placements in SLAM coordinates
    (seen along their plane's normal), and aligned into the world over the board's marks
    (top view, centimetres)."""
    figure = Figure(figsize=(12, 5.5))
    before, after = figure.subplots(1, 2)
    stacked = np.concatenate(plot.slam_points)
    centre = stacked.mean(0)
    normal = np.linalg.svd(stacked - centre)[2]  # rows: the plane's two axes, then its normal
    for k, (slam, world) in enumerate(zip(plot.slam_points, plot.world_points, strict=True)):
        flat = (slam - centre) @ normal[:2].T
        before.plot(flat[:, 0], flat[:, 1], ".", ms=2, label=f"placement {plot.numbers[k]}")
        after.plot(100 * world[:, 0], 100 * world[:, 1], ".", ms=2, label=f"placement {plot.numbers[k]} -> mark {plot.order[k]}")
    after.plot(100 * plot.targets[:, 0], 100 * plot.targets[:, 1], "k+", ms=14, mew=1.5, label="board marks")
    before.set_title("camera placements, SLAM coordinates (their plane)", fontsize=9)
    after.set_title("aligned into the world: top view of the board (cm)", fontsize=9)
    for ax in (before, after):
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    after.set_xlabel("world x (cm)")
    after.set_ylabel("world y (cm)")
    figure.tight_layout()
    _save(figure, path)


def draw_plots(calibration: Calibration, output: Callable[[str], Path]) -> list[str]:
    """Every plot of ``calibration``, each written to ``output(name)``; their names."""
    plot_signals(output(SIGNALS_PNG), calibration.times, calibration.wrists, calibration.video, calibration.segments)
    plot_sync(output(SYNC_PNG), calibration.segments["swing"], calibration.video, calibration.watches, calibration.sync,
              calibration.clocks, calibration.camera_gyro)
    if calibration.camera.plot is None:
        return [SIGNALS_PNG, SYNC_PNG]
    plot_alignment(output(CAMERA_PNG), calibration.camera.plot)
    return [SIGNALS_PNG, SYNC_PNG, CAMERA_PNG]
