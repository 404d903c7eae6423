"""Electronic stabilisation for synthetic takes, as a HyperSmooth GoPro records it.

The picture comes from a virtual camera that follows the body's orientation smoothly: the
body's orientation averaged over a Gaussian window, held within the crop margin of the
sensor. The image's turn against the body (IORI), the body's orientation since the first
frame (CORI) and gravity in the body frame (GRAV) are written as GPMF in GoPro's camera
axes, composed as GoPro documents them (``CONVENTION``: image orientation = CORI ⊗ IORI, both
camera to world). That composition and the axes are what ``capture.stabilisation`` must
find in the data again. GRAV's axis signs differ between cameras (``GRAV_CONVENTIONS``), which
``calibration.grav_axes`` must read off the data against ACCL.

Every mode writes the camera's IMU (ACCL and GYRO, ``camera_imu``), as every GoPro does.
Modes: ``off`` (no stabilisation, no settings, no orientation streams: a HERO5 or older),
``hypersmooth-off`` (a GoPro with HyperSmooth off: IORI at identity, CORI and GRAV),
``hypersmooth`` (stabilised, with IORI, CORI and GRAV), ``unrecorded`` (stabilised, settings
say so, but no IORI: a re-encoded file or a camera that does not write it).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from .. import rotations as rot
from ..capture.gpmf import OPENCV_FROM_GOPRO
from ..errors import InputError
from .camera_imu import PayloadSpans, imu_streams
from .gpmf_writer import StreamData, even_counts, payloads, settings_payload
from .mp4_telemetry import add_telemetry

MODES = ("off", "hypersmooth-off", "hypersmooth", "unrecorded")
_STABILISING = ("hypersmooth", "unrecorded")
_WITH_ORIENTATION = ("hypersmooth-off", "hypersmooth")
#: How the written quaternions compose, in ``capture.stabilisation.CONVENTIONS``' names.
CONVENTION = "cori*iori"
#: Gaussian window of the virtual camera (seconds): HyperSmooth removes the steps' shake and
#: quick glances but follows deliberate turns.
SMOOTHING_S = 0.35
#: The most the image may turn against the body before the crop runs out (degrees).
MAX_TURN_DEG = 20.0
#: The settings a GoPro writes in moov/udta/GPMF, stabilising or not.
#: What a camera that does not say its model calls itself (a HERO5 writes just this).
DEVICE = "Camera"
SETTINGS = {"EISA": "HS High"}
SETTINGS_OFF = {"EISA": "N"}
#: Signs by which GRAV's stored axes (GoPro's X, Y, Z) differ from the gravity vector (down):
#: ``down`` reads gravity as it is; ``hero11`` as a HERO11's raw GPMF does, its vertical axis
#: along gravity and the other two against it (at rest GRAV ≈ (+0.04, +1.00, +0.08) in its
#: columns while ACCL's up is (+0.04, -1.00, +0.07)).
GRAV_CONVENTIONS = {"down": np.array([1.0, 1.0, 1.0]), "hero11": np.array([-1.0, -1.0, 1.0])}


@dataclass(frozen=True)
class Stabilised:
    R_wc_image: np.ndarray  # (T, 3, 3) the virtual camera the picture is rendered from
    image_from_body: np.ndarray  # (T, 3, 3) its turn against the body, OpenCV camera axes


def check_mode(mode: str) -> None:
    if mode not in MODES:
        raise InputError(None, f"stabilisation {mode!r} is not one of {', '.join(MODES)}", "Pick one of those modes")


def stabilised_camera(R_wc_body: np.ndarray, fps: float, mode: str) -> Stabilised:
    """The camera the picture is rendered from in ``mode``: the body's own when off."""
    check_mode(mode)
    if mode not in _STABILISING:
        return Stabilised(R_wc_body, np.broadcast_to(np.eye(3), R_wc_body.shape).copy())
    return smoothed_camera(R_wc_body, fps)


def smoothed_camera(R_wc_body: np.ndarray, fps: float) -> Stabilised:
    """The virtual camera of a stabilised recording of a body moving as ``R_wc_body``."""
    q = rot.quat_continuous(rot.matrix_to_quat(R_wc_body))
    sigma = SMOOTHING_S * fps
    offsets = np.arange(-int(3 * sigma), int(3 * sigma) + 1)
    weights = np.exp(-0.5 * (offsets / sigma) ** 2)
    padded = np.pad(q, ((len(offsets) // 2,) * 2, (0, 0)), mode="edge")
    smooth = np.stack([np.convolve(padded[:, k], weights / weights.sum(), mode="valid") for k in range(4)], axis=1)
    turn = rot.quat_to_axis_angle(rot.quat_multiply(rot.quat_conjugate(q), rot.quat_normalize(smooth)))
    angle = np.linalg.norm(turn, axis=1, keepdims=True)
    turn *= np.minimum(1.0, np.radians(MAX_TURN_DEG) / np.maximum(angle, 1e-12))
    image_from_body = rot.quat_to_matrix(rot.axis_angle_to_quat(turn))
    return Stabilised(R_wc_body @ image_from_body, image_from_body)


def _in_gopro_axes(R_cv: np.ndarray) -> np.ndarray:
    """A rotation written in OpenCV camera axes, rewritten in GoPro's camera axes."""
    return OPENCV_FROM_GOPRO.T @ R_cv @ OPENCV_FROM_GOPRO


def telemetry(R_wc_body: np.ndarray, image_from_body: np.ndarray, grav_convention: str = "down") -> list[StreamData]:
    """CORI, IORI and GRAV per frame, as a stabilising GoPro writes them (world z up)."""
    cori = _in_gopro_axes(R_wc_body[:1].transpose(0, 2, 1) @ R_wc_body)
    iori = _in_gopro_axes(image_from_body)
    gravity_cv = np.einsum("tji,j->ti", R_wc_body, [0.0, 0.0, -1.0])
    return [
        StreamData("CORI", "CameraOrientation", rot.matrix_to_quat(cori)),
        StreamData("IORI", "ImageOrientation", rot.matrix_to_quat(iori)),
        StreamData("GRAV", "Gravity Vector", gravity_cv @ OPENCV_FROM_GOPRO * GRAV_CONVENTIONS[grav_convention]),
    ]


def write_telemetry(video: str | os.PathLike, mode: str, R_wc_body: np.ndarray, image_from_body: np.ndarray,
                    fps: float, *, p_wc: np.ndarray | None = None, grav_convention: str = "down", seed: int = 0,
                    device: str = DEVICE) -> None:
    """What a GoPro adds to its file in ``mode``: ACCL and GYRO always (``p_wc``, the camera
    centres, gives ACCL the camera's acceleration besides gravity; ``seed`` the sensors'
    bias and noise), settings, and IORI/CORI/GRAV (in ``grav_convention``) where it records them.
    ``device`` is the name it gives itself; in ``off`` mode, which films as a HERO5 does, it
    is always a HERO5's ``Camera``."""
    check_mode(mode)
    frames = len(R_wc_body)
    frame_counts = even_counts(frames, max(int(round(fps)), 1))  # GoPro writes a payload about every second
    durations_ms = [int(round(1000 * n / fps)) for n in frame_counts]
    imu = imu_streams(R_wc_body, p_wc, fps, PayloadSpans.of(durations_ms, frames / fps), np.random.default_rng(seed))
    streams, counts = [stream for stream, _ in imu], [list(c) for _, c in imu]
    if mode in _WITH_ORIENTATION:
        orientation = telemetry(R_wc_body, image_from_body, grav_convention)
        streams, counts = streams + orientation, counts + [frame_counts] * len(orientation)
    name = DEVICE if mode == "off" else device
    settings = None if mode == "off" else settings_payload(SETTINGS if mode in _STABILISING else SETTINGS_OFF, name)
    add_telemetry(video, payloads(streams, counts, name), durations_ms, settings)
