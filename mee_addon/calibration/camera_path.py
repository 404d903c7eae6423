"""The head camera's path through the world, its frame-to-frame motion taken from its own accelerometer.

Camera tracking places the camera well over seconds and poorly from frame to frame: on the
synthetic street and room takes the head it gives moved 26-54 cm/s off the truth's (its part
faster than half a second, 1.4-4.2 cm rms), and F_est passes that on to the whole body. Every GoPro
since the HERO5 also records its accelerometer (ACCL, about 200 Hz), which knows the motion
from frame to frame and not where it leads. Each frame's acceleration is the samples' specific
force turned into the world by the tracked rotation, less gravity, weighted as a second
difference weighs the acceleration between its three frames (a triangle over one frame each
side); the camera's path is then the one closest to the tracked path whose second difference
matches them, crossing over at about half a hertz (``acceleration_paths``). On the eight
synthetic takes the head's velocity error fell 39.2 -> 8.6 cm/s, its position error 12.9 ->
12.6 cm, and the whole pipeline's MPJVE 29.8 -> 25.1 cm/s (``docs/camera-tracking.md``).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from ..acceleration_paths import eased, path_corrections, second_difference
from ..capture.video import TelemetryStream

GRAVITY_MS2 = 9.81
#: Weight (s⁴) of the accelerations' misfit against the distance from the tracked path: 0.5 Hz.
#: On the eight synthetic takes 0.001, 0.003, 0.03 and 0.1 gave the pipeline's MPJVE 25.4, 25.2,
#: 25.2 and 25.6 cm/s against this 25.1, and MPJPE 13.35-13.43 cm; 1.0 gave 14.7 cm.
ACCELERATION_WEIGHT = 0.01
#: The most the camera is moved (m), eased towards it: a knock on the camera reads as a large
#: acceleration for a sample or two, which would throw the whole body.
MAX_CORRECTION_M = 0.15


def frame_accelerations(accl: TelemetryStream, times: np.ndarray, R_wc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(T, 3) world accelerations at the video frames ``times`` (a second difference's triangle
    of samples over the frame before and after each) from ACCL's specific force in the camera's
    axes, turned by the camera's world rotations ``R_wc`` (T, 3, 3); and (T,) whether a frame had
    samples on both sides (the first and last frames never do)."""
    frames = len(times)
    inside = (accl.time_s >= times[0]) & (accl.time_s <= times[-1])
    sample_t, force = accl.time_s[inside], accl.values[inside]
    totals, weights = np.zeros((frames, 3)), np.zeros(frames)
    before, after = np.zeros(frames, dtype=bool), np.zeros(frames, dtype=bool)
    if len(sample_t) == 0:
        return totals, before
    rotations = Slerp(times, Rotation.from_matrix(R_wc))(sample_t).as_matrix()
    world = np.einsum("sij,sj->si", rotations, force) - [0.0, 0.0, GRAVITY_MS2]
    span = np.diff(times).mean()
    following = np.searchsorted(times, sample_t)  # each sample lies between this frame and the one before
    for frame in (following - 1, following):  # the two frames within one frame's time of each sample
        keep = (frame >= 0) & (frame < frames)
        frame, t, a = frame[keep], sample_t[keep], world[keep]
        weight = np.clip(1.0 - np.abs(t - times[frame]) / span, 0.0, None)
        np.add.at(totals, frame, weight[:, None] * a)
        np.add.at(weights, frame, weight)
        before[frame[t < times[frame]]] = True
        after[frame[t > times[frame]]] = True
    return totals / np.maximum(weights, 1e-12)[:, None], before & after


def with_accelerometer(p_wc: np.ndarray, R_wc: np.ndarray, accl: TelemetryStream | None, times: np.ndarray,
                       stabilised: bool | None = False) -> tuple[np.ndarray, dict]:
    """The camera's world positions (T, 3) with their frame-to-frame motion from ``accl``, and a
    summary for calibration.json; unchanged where the file has no ACCL in the camera's axes, or
    says the camera stabilised the picture (HyperSmooth): then the tracked rotations are the
    picture's, a few degrees off the body's that ACCL turns with, and each degree leaks 0.17 m/s²
    of gravity into the acceleration as the head sways. A file that does not say (``None``, as the
    synthetic room takes) is fused."""
    if accl is None or len(times) < 3:
        return p_wc, {"used": False, "why": "the video has no accelerometer stream (ACCL) in known axes"}
    if stabilised:
        return p_wc, {"used": False, "why": "the picture was stabilised in the camera, so it does not turn as the "
                                            "accelerometer does"}
    fps = 1.0 / float(np.diff(times).mean())
    accelerations, measured = frame_accelerations(accl, times, R_wc)
    if not measured.any():
        return p_wc, {"used": False, "why": "the accelerometer (ACCL) recorded nothing during the video"}
    correction = eased(path_corrections(p_wc, accelerations, second_difference(len(times), fps), 1,
                                        ACCELERATION_WEIGHT, measured), MAX_CORRECTION_M)
    moved = 100 * np.linalg.norm(correction, axis=-1)
    return p_wc + correction, {"used": True, "frames_measured": int(measured.sum()),
                               "moved_cm": {"median": round(float(np.median(moved)), 2), "max": round(float(moved.max()), 2)}}
