"""Electronic image stabilisation: the camera body's orientation from the stabilised image's.

A GoPro with HyperSmooth turns the picture against its body frame by frame and writes that
turn as IORI, and the body's own orientation as CORI. Structure from motion solves the
orientation of the *image*, so the fixed head-to-camera transform only holds after the
image's turn is taken back out. GoPro documents neither the composition order nor whether
IORI maps image to body or back, so the order is chosen by the data (``choose_convention``):
the one whose predicted relative rotations agree with the ones solved from the pixels.
Angles of relative rotations do not depend on the axes they are written in, so the check
needs no axis mapping between GoPro's quaternions and the OpenCV camera frame.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .. import rotations as rot

Compose = Callable[[np.ndarray, np.ndarray], np.ndarray]

#: How the image orientation could be built from CORI (body) and IORI (image against body).
CONVENTIONS: dict[str, Compose] = {
    "cori*iori": lambda c, i: rot.quat_multiply(c, i),
    "cori*iori^-1": lambda c, i: rot.quat_multiply(c, rot.quat_conjugate(i)),
    "iori*cori": lambda c, i: rot.quat_multiply(i, c),
    "iori^-1*cori": lambda c, i: rot.quat_multiply(rot.quat_conjugate(i), c),
}


def image_orientation(cori: np.ndarray, iori: np.ndarray, convention: str) -> np.ndarray:
    return CONVENTIONS[convention](cori, iori)


#: Undoing a convention is composing with the opposite one: image = C I gives C = image I^-1.
_UNDO = {"cori*iori": "cori*iori^-1", "cori*iori^-1": "cori*iori", "iori*cori": "iori^-1*cori", "iori^-1*cori": "iori*cori"}


def body_from_image(image: np.ndarray, iori: np.ndarray, convention: str) -> np.ndarray:
    """The camera body's orientation from the image's (quaternions), undoing IORI's turn."""
    return CONVENTIONS[_UNDO[convention]](image, iori)


@dataclass(frozen=True)
class ConventionCheck:
    """Median disagreement (degrees) of each convention with the solved relative rotations."""

    best: str
    median_error_deg: dict[str, float]


def _relative_angles(q: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    return rot.quat_angle(q[pairs[:, 0]], q[pairs[:, 1]])


def choose_convention(solved: np.ndarray, cori: np.ndarray, iori: np.ndarray, pairs: np.ndarray) -> ConventionCheck:
    """The composition whose relative rotations over frame ``pairs`` match ``solved``'s.

    ``solved`` are image orientations from the pixels (any world frame), ``cori``/``iori`` the
    camera's quaternions at the same frames; ``pairs`` (P, 2) are frame indices to compare,
    a second or so apart so that the turns are large against the noise.
    """
    seen = _relative_angles(solved, pairs)
    errors = {}
    for name, compose in CONVENTIONS.items():
        predicted = _relative_angles(compose(cori, iori), pairs)
        errors[name] = float(np.degrees(np.median(np.abs(predicted - seen))))
    body_only = float(np.degrees(np.median(np.abs(_relative_angles(cori, pairs) - seen))))
    return ConventionCheck(min(errors, key=errors.get), {**errors, "cori alone": body_only})


def stabilisation_warning(stabilised: bool | None, telemetry: dict) -> str | None:
    """What to tell a user whose camera turned the picture without saying by how much."""
    if stabilised and "IORI" not in telemetry:
        return ("the camera stabilised this video but recorded no IORI (the image's rotation against "
                "the camera), so head rotations will be off by several degrees; record with "
                "stabilisation (HyperSmooth) off, or use a camera that writes IORI")
    return None
