"""The synthetic head camera's lenses: GoPro's Wide and Linear digital lenses, and a pinhole.

Real GoPro footage broke camera tracking that had only ever seen pinhole pictures, so the
synthetic takes film through the lenses a GoPro films through, at the synthetic video's size:

- ``wide``: the camera's default lens, a fisheye about 118 degrees across at 16:9: the HERO9
  Black Wide calibration that ``mee_addon.lens_profiles`` uses for real footage, as one unit
  of the model differs from another (``unit_lens``). A take filmed through it names itself a
  HERO10 Black (``GOPRO_MODEL``), as a real one would, so tracking takes the lens from the
  table as it does for real footage, and meets the same gap: the table's figures are a HERO9's
  calibration, not this camera's.
- ``linear``: GoPro's distortion-corrected lens, about 87 degrees across (GoPro states 85 to
  92 degrees for Linear at 16:9 across its models); the correction leaves a mild barrel,
  modelled as a small ``k1``. ``lens_profiles`` treats real Linear footage as a pinhole, which
  this lens lets tracking be tested against.
- ``pinhole``: the distortion-free 92 degree camera every synthetic take had before.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..lens import Lens
from ..lens_profiles import HERO9_WIDE
from .rig import HFOV_DEG, IMAGE_SIZE

LINEAR_HFOV_DEG = 87.0
#: Barrel left after GoPro's Linear correction: 2.4 % at the 16:9 corner.
LINEAR_K1 = -0.02

WIDE = HERO9_WIDE.lens(*IMAGE_SIZE)
_EDGE = math.tan(math.radians(LINEAR_HFOV_DEG) / 2)  # the centre row's ends, ideal normalised x
_LINEAR_F = IMAGE_SIZE[0] / 2 / (_EDGE * (1 + LINEAR_K1 * _EDGE**2))
LINEAR = Lens("opencv", *IMAGE_SIZE, _LINEAR_F, _LINEAR_F, IMAGE_SIZE[0] / 2, IMAGE_SIZE[1] / 2,
              (LINEAR_K1, 0.0, 0.0, 0.0, 0.0))
PINHOLE = Lens.pinhole_from_fov(*IMAGE_SIZE, HFOV_DEG)

LENSES = {"wide": WIDE, "linear": LINEAR, "pinhole": PINHOLE}
#: The GoPro a take filmed through the Wide lens names in its GPMF (``DVNM``), where it writes
#: the settings a HERO8 and later do: one the lens table serves with the HERO9's calibration.
GOPRO_MODEL = "HERO10 Black"
#: How far one camera's lens is from its model's published calibration. The table's HERO6 and
#: HERO9 calibrations, two models of one lens family, differ by 0.8 % in focal length and
#: 8-20 % in each distortion coefficient while agreeing on the field of view within a degree;
#: a unit is drawn with a 1 % focal and a 5 % per-coefficient spread, which moves its field
#: of view by a degree or two.
UNIT_FOCAL_SD = 0.01
UNIT_DIST_SD = 0.05


def unit_lens(name: str, seed: int) -> Lens:
    """The lens ``name`` as the camera of take ``seed`` has it: the Wide lens varied as units
    of a model vary, the others exact (no table serves them)."""
    lens = LENSES[name]
    if name != "wide":
        return lens
    rng = np.random.default_rng([seed, 7])
    scale = 1.0 + float(np.clip(rng.normal(0.0, UNIT_FOCAL_SD), -2 * UNIT_FOCAL_SD, 2 * UNIT_FOCAL_SD))
    dist = tuple(float(k * (1.0 + np.clip(rng.normal(0.0, UNIT_DIST_SD), -2 * UNIT_DIST_SD, 2 * UNIT_DIST_SD))) for k in lens.dist)
    return dataclasses.replace(lens.with_focal_scale(scale), dist=dist)
