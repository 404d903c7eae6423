"""Which of the engine's jobs this Python can do, and what to install for the rest.

Blender ships numpy and nothing else the capture pipeline needs, so the extension can point
its background jobs at another Python (a preference). ``python -m mee_addon doctor`` answers
for any interpreter, without importing the packages (torch alone takes seconds), so the
preference's *Check* button is instant and a Python missing numpy still gets an answer.
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
import platform
import sys
from dataclasses import dataclass

from .pipeline import STAGES

#: Import name -> the distribution pip installs it from (requirements.txt pins the versions).
DISTRIBUTIONS = {
    "numpy": "numpy", "scipy": "scipy", "cv2": "opencv-contrib-python-headless", "pycolmap": "pycolmap",
    "matplotlib": "matplotlib", "torch": "torch", "safetensors": "safetensors", "roma": "roma",
}
#: What the work outside the stages imports: BVH import and export need Blender's own numpy only.
BVH_AND_EXPORT = ("numpy",)


@dataclass(frozen=True)
class OptionalPackage:
    """A package no stage requires but some inputs ask for; reported, never counted missing."""

    distribution: str
    purpose: str
    #: pip arguments, one install each, in order (versions as requirements.txt and requirements-nodeps.txt pin them).
    pip: tuple[str, ...]

    def install_line(self, python: str = sys.executable) -> str:
        return " && ".join(f"{python} -m pip install {args}" for args in self.pip)


#: Import name -> the optional package. MediaPipe declares dependencies it does not need for
#: Hands (jax, the GUI OpenCV that clashes with the headless one), so it goes in without them,
#: after the few it does need.
OPTIONAL = {
    "mediapipe": OptionalPackage(
        "mediapipe", "the hand detector of the time sync on real footage (take.json hand_detector 'mediapipe')",
        ("absl-py==2.5.1 attrs==26.1.0 flatbuffers==26.12.11 protobuf==4.25.9", "--no-deps mediapipe==0.10.14")),
}


def needs() -> dict[str, tuple[str, ...]]:
    """Import names each kind of work needs: BVH and export, then each stage as its record says."""
    return {"bvh_and_export": BVH_AND_EXPORT, **{name: ("numpy", *stage.packages) for name, stage in STAGES.items()}}


#: Alternative distributions that provide the same import (any OpenCV build gives cv2).
_ALSO = {"cv2": ("opencv-python-headless", "opencv-python", "opencv-contrib-python")}


def _version(module: str, distribution: str | None = None) -> str | None:
    if importlib.util.find_spec(module) is None:
        return None
    for name in (distribution or DISTRIBUTIONS[module], *_ALSO.get(module, ())):
        try:
            return importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            continue
    return "unknown version"


def diagnose() -> dict:
    """The interpreter, each package's version (None: missing), which work can run here, and
    the optional packages: their versions, what they are for and how to install them."""
    found = {module: _version(module) for module in DISTRIBUTIONS}
    missing = [DISTRIBUTIONS[m] for m, version in found.items() if version is None]
    optional = {}
    for module, package in OPTIONAL.items():
        version = _version(module, package.distribution)
        optional[module] = {"version": version, "for": package.purpose,
                            **({} if version else {"install": package.install_line()})}
    result = {"python": sys.executable, "python_version": platform.python_version(), "packages": found,
              "can_run": {work: all(found[m] is not None for m in modules) for work, modules in needs().items()},
              "missing": missing, "optional": optional}
    if missing:
        result["fix"] = f"{sys.executable} -m pip install {' '.join(missing)} (versions: requirements.txt)"
    return result


def missing_package_message(work: str, exc: ModuleNotFoundError, python: str = sys.executable) -> str:
    """What to tell a user whose ``work`` stopped on a package this Python lacks."""
    package = (exc.name or "").partition(".")[0]
    if package in {"torch", "roma"}:
        return (f"{work} needs PyTorch, which {python} does not have; in Blender, press 'Install PyTorch (CPU)' in "
                "Preferences > Add-ons > MEE Mocap (or set 'Engine Python' there to a Python that has it); "
                "outside Blender: pip install torch --index-url https://download.pytorch.org/whl/cpu")
    return (f"{work} needs the Python package '{package}', which {python} does not have; in Blender, set the "
            "MEE Mocap preference 'Engine Python' to a Python that has the engine's packages "
            "(python -m mee_addon doctor lists them), or install the package for this Python")
