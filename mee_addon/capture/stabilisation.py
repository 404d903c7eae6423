"""Electronic image stabilisation: the camera body's orientation from the stabilised image's.

A GoPro with HyperSmooth turns the picture against its body frame by frame and writes that
turn as IORI, and the body's own orientation since the first frame as CORI. Structure from
motion solves the orientation of the *image*, so the fixed head-to-camera transform only
holds after the image's turn is taken back out.

GoPro documents neither whether its quaternions map camera to world or back, nor whether
IORI turns the body into the image or back, nor the axes they are written in. So all three
are read off the data (``check_convention``): each candidate predicts the image's rotation
between two frames a second apart from CORI and IORI alone, and the candidate whose
predictions match the rotations solved from the pixels wins. The angle of a relative
rotation does not depend on the axes it is written in, so the composition is chosen first
from angles alone; the axes are then the signed permutation under which the whole relative
rotations agree.

Conventions are named by how the image's camera-to-world orientation is built from the
stored quaternions C (CORI) and I (IORI): ``cori*iori`` is GoPro's documented reading
(IORI relative to the body); the ``cori^-1`` forms are quaternions stored world-to-camera.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from .. import rotations as rot
from .gpmf import OPENCV_FROM_GOPRO, turn_angles_deg

#: (invert the stored quaternions, power of IORI) for each reading.
CONVENTIONS: dict[str, tuple[bool, int]] = {
    "cori*iori": (False, 1),
    "cori*iori^-1": (False, -1),
    "cori^-1*iori^-1": (True, 1),
    "cori^-1*iori": (True, -1),
}
DEFAULT_CONVENTION = "cori*iori"
#: A winner must beat the runner-up by this factor to count as read off the data.
DECISIVE_RATIO = 2.0
#: Frames compared for the check are this far apart (seconds): turns large against noise.
PAIR_SPACING_S = 1.0


def signed_permutations(proper: bool = True) -> list[np.ndarray]:
    """Every matrix that reorders and flips three axes; ``proper``: rotations only (24 of 48)."""
    out = []
    for order in itertools.permutations(range(3)):
        for signs in itertools.product((1.0, -1.0), repeat=3):
            m = np.zeros((3, 3))
            m[range(3), order] = signs
            if not proper or np.linalg.det(m) > 0:
                out.append(m)
    return out


#: The candidate axes: OpenCV camera axes from the quaternions' axes (rows: x, y, z).
AXES_CANDIDATES = signed_permutations()


def _body_and_image(cori: np.ndarray, iori: np.ndarray, convention: str) -> tuple[np.ndarray, np.ndarray]:
    """Camera-to-world body and image orientations (quaternions, the quaternions' axes)."""
    invert, power = CONVENTIONS[convention]
    body, turn = (rot.quat_conjugate(cori), rot.quat_conjugate(iori)) if invert else (cori, iori)
    return body, rot.quat_multiply(body, turn if power > 0 else rot.quat_conjugate(turn))


def image_orientation(cori: np.ndarray, iori: np.ndarray, convention: str) -> np.ndarray:
    """The image's camera-to-world orientation that ``convention`` reads from CORI and IORI."""
    return _body_and_image(cori, iori, convention)[1]


def image_from_body(cori: np.ndarray, iori: np.ndarray, convention: str, axes: np.ndarray) -> np.ndarray:
    """Per frame, the image's turn against the body as rotation matrices in OpenCV camera
    axes: R_image = R_body @ this, so R_body = R_image @ this.T."""
    body, image = _body_and_image(cori, iori, convention)
    turn = rot.quat_to_matrix(rot.quat_multiply(rot.quat_conjugate(body), image))
    return axes @ turn @ axes.T


@dataclass(frozen=True)
class ConventionCheck:
    """What the data said, as median disagreements (degrees) with the solved rotations."""

    best: str
    axes: np.ndarray  # (3, 3) OpenCV camera axes from the quaternions' axes
    error_deg: float  # whole relative rotations, best reading and axes
    axes_runner_up_deg: float  # the best with other axes (any reading)
    reading_runner_up_deg: float  # the best other reading with these axes
    angle_error_deg: dict[str, float]  # rotation angles only, by reading, and for CORI alone

    @property
    def axes_decisive(self) -> bool:
        return self.axes_runner_up_deg > DECISIVE_RATIO * self.error_deg

    @property
    def decisive(self) -> bool:
        """Axes and reading both stand out. (With IORI at identity two readings tie, and
        rightly: they undo the same nothing.)"""
        return self.axes_decisive and self.reading_runner_up_deg > DECISIVE_RATIO * self.error_deg

    def to_json(self) -> dict:
        return {"convention": self.best, "axes_opencv_from_quaternion": self.axes.astype(int).tolist(),
                "error_deg": round(self.error_deg, 3), "axes_runner_up_deg": round(self.axes_runner_up_deg, 3),
                "reading_runner_up_deg": round(self.reading_runner_up_deg, 3), "axes_decisive": self.axes_decisive,
                "decisive": self.decisive, "angle_error_deg": {k: round(v, 3) for k, v in self.angle_error_deg.items()}}


def _relative(q: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """Rotation from the first to the second frame of each pair, in the camera's own axes."""
    return rot.quat_multiply(rot.quat_conjugate(q[pairs[:, 0]]), q[pairs[:, 1]])


def _median_angle_gap(predicted: np.ndarray, seen: np.ndarray) -> float:
    return float(np.median(np.abs(turn_angles_deg(predicted) - turn_angles_deg(seen))))


def check_convention(solved: np.ndarray, cori: np.ndarray, iori: np.ndarray, pairs: np.ndarray) -> ConventionCheck:
    """The reading and axes under which CORI and IORI predict the rotations in ``solved``.

    ``solved`` are camera-to-world image orientations from the pixels (quaternions, OpenCV
    camera axes, any world frame), ``cori``/``iori`` the camera's quaternions at the same
    frames; ``pairs`` (P, 2) are the frame indices to compare. Every reading is tried with
    every axis candidate on whole relative rotations; the angle-only gaps, which need no
    axes, are kept as evidence a reader can check by hand.
    """
    seen = _relative(solved, pairs)
    seen_m = rot.quat_to_matrix(seen)
    angle_errors, scored = {}, []
    for name in CONVENTIONS:
        predicted = _relative(image_orientation(cori, iori, name), pairs)
        angle_errors[name] = _median_angle_gap(predicted, seen)
        predicted_m = rot.quat_to_matrix(predicted)
        for number, m in enumerate(AXES_CANDIDATES):
            error = float(np.degrees(np.median(rot.matrix_angle(m @ predicted_m @ m.T, seen_m))))
            scored.append((error, name, number))
    angle_errors["cori alone"] = _median_angle_gap(_relative(cori, pairs), seen)
    scored.sort()
    error, best, number = scored[0]
    axes_runner_up = next(e for e, _, n in scored if n != number)
    reading_runner_up = next(e for e, name, n in scored if n == number and name != best)
    return ConventionCheck(best, AXES_CANDIDATES[number], error, axes_runner_up, reading_runner_up, angle_errors)


def comparison_pairs(usable: np.ndarray, segment: np.ndarray, fps: float) -> np.ndarray:
    """Frame pairs PAIR_SPACING_S apart, both solved in the same set of coordinates."""
    gap = max(int(round(PAIR_SPACING_S * fps)), 1)
    first = np.arange(len(usable) - gap)
    keep = usable[first] & usable[first + gap] & (segment[first] == segment[first + gap])
    return np.stack([first[keep], first[keep] + gap], axis=1)


def stabilisation_warning(stabilised: bool | None, telemetry: dict) -> str | None:
    """What to tell a user whose camera turned the picture without saying by how much."""
    if stabilised and "IORI" not in telemetry:
        return ("the camera stabilised this video but recorded no IORI (the image's rotation against "
                "the camera), so head rotations will be off by several degrees; record with "
                "stabilisation (HyperSmooth) off, or use a camera that writes IORI")
    return None


def default_axes() -> np.ndarray:
    """Where the data cannot tell: GoPro's camera axes as its ACCL and GYRO use them."""
    return OPENCV_FROM_GOPRO.copy()
