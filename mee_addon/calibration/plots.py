"""Pictures of a calibration, as in the supplement's figures 3 and 4, for a user to check it by eye.

Drawn with matplotlib's Agg canvas directly (no pyplot), so no global backend is switched
in whichever process, Blender's included, runs the stage.
"""

from __future__ import annotations

import os

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from scipy.spatial.transform import Rotation

from ..atomic import atomic_path
from ..rotations import quat_continuous
from .segment_ranges import Segment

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


def plot_signals(path: str | os.PathLike, times: np.ndarray, raw: dict[str, dict[str, np.ndarray]],
                 calibrated: dict[str, dict[str, np.ndarray]], video_t: np.ndarray, video_change: np.ndarray,
                 video_hands: np.ndarray, segments: dict[str, Segment]) -> None:
    """Raw (reference frame) and calibrated (world) accelerations and attitudes of both
    watches, and the video's two signals, with the segments shaded (manual ones starred).

    ``raw[side]`` and ``calibrated[side]`` hold ``acc`` (T, 3) and ``rot`` (T, 3, 3) at ``times``.
    """
    figure = Figure(figsize=(15, 12))
    axes = figure.subplots(5, 1, sharex=True)
    rows = [("acc", raw, "raw acceleration\nreference frame (m/s²)"),
            ("acc", calibrated, "calibrated acceleration\nworld, filtered (m/s²)"),
            ("rot", raw, "raw attitude R_r^S\nquaternion"),
            ("rot", calibrated, "calibrated wrist\nrotation R_g^j, quaternion")]
    for ax, (key, source, title) in zip(axes, rows, strict=False):
        for side, style in (("left", "-"), ("right", ":")):
            values = source[side][key] if key == "acc" else _quaternions(source[side][key])
            for axis in range(values.shape[1]):
                ax.plot(times, values[:, axis], style, color=_AXIS_COLOURS[axis], lw=0.8)
        ax.set_ylabel(title, fontsize=8)
    video_ax = axes[4]
    video_ax.semilogy(video_t, np.maximum(video_change, 1e-3), color="black", lw=0.8)
    video_ax.set_ylabel("video: frame change,\ngrey levels (black);\nhand signal (orange)", fontsize=8)
    hands_ax = video_ax.twinx()
    hands_ax.plot(video_t, video_hands, color="tab:orange", lw=0.8)
    for n, ax in enumerate(axes):
        _shade(ax, segments, label=n == 0)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("video time (s); solid: left watch, dotted: right watch; x red, y green, z blue, w black")
    figure.tight_layout()
    _save(figure, path)


def plot_sync(path: str | os.PathLike, window: tuple[float, float], video_t: np.ndarray, video_hands: np.ndarray,
              watch_curves: dict[str, tuple[np.ndarray, np.ndarray, float, float]], video_tops: np.ndarray,
              title: str) -> None:
    """The swings: each watch's downward acceleration on the video clock by the coarse
    (dotted) and the refined (solid) offset, against the video's hand signal, with the
    video's swing tops marked. ``watch_curves[side]`` is (watch clock times, downward
    acceleration, coarse offset, refined offset)."""
    figure = Figure(figsize=(12, 5))
    ax = figure.subplots()
    inside = (video_t >= window[0]) & (video_t <= window[1])
    hands = video_hands[inside]
    ax.plot(video_t[inside], hands / max(hands.max(), 1e-9), color="black", lw=1.5, label="video hand signal")
    for (side, (clock_t, down, coarse, refined)), colour in zip(watch_curves.items(), ("tab:blue", "tab:red"), strict=True):
        for offset, style, what in ((coarse, ":", "coarse"), (refined, "-", "refined")):
            t = clock_t - offset
            keep = (t >= window[0]) & (t <= window[1])
            scale = max(np.abs(down[keep]).max(), 1e-9) if keep.any() else 1.0
            ax.plot(t[keep], down[keep] / scale, style, color=colour, lw=1, label=f"{side} watch, {what} offset")
    for top in video_tops:
        ax.axvline(top, color="grey", lw=0.8)
    ax.set_xlabel("video time (s); grey lines: frames with the hands closest (sub-frame)")
    ax.set_ylabel("normalised: -vertical acceleration, hand signal")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="lower left")
    ax.grid(alpha=0.3)
    figure.tight_layout()
    _save(figure, path)


def plot_alignment(path: str | os.PathLike, slam_points: list[np.ndarray], world_points: list[np.ndarray],
                   targets: np.ndarray, order: list[int]) -> None:
    """As the supplement's figure 2: the camera on its four placements in SLAM coordinates
    (seen along their plane's normal), and aligned into the world over the board's marks
    (top view, centimetres). ``order[k]`` is the mark (1-4) placement ``k`` was fitted to."""
    figure = Figure(figsize=(12, 5.5))
    before, after = figure.subplots(1, 2)
    stacked = np.concatenate(slam_points)
    centre = stacked.mean(0)
    normal = np.linalg.svd(stacked - centre)[2]  # rows: the plane's two axes, then its normal
    for k, (slam, world) in enumerate(zip(slam_points, world_points, strict=True)):
        flat = (slam - centre) @ normal[:2].T
        before.plot(flat[:, 0], flat[:, 1], ".", ms=2, label=f"placement {k + 1}")
        after.plot(100 * world[:, 0], 100 * world[:, 1], ".", ms=2, label=f"placement {k + 1} -> mark {order[k]}")
    after.plot(100 * targets[:, 0], 100 * targets[:, 1], "k+", ms=14, mew=1.5, label="board marks")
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
