"""A keyframe map that holds too few keyframes is made again with each pair matched along its geometry.

The fixture is the last 11 keyframes of a synthetic street take (``tests/fixtures/README.md``):
the performer stands, then walks off, so most pairs see almost no parallax. Matched plainly,
these keyframes gave no map at all on the machine that made the fixture (the whole take's 60
keyframes mapped 2); matched guided by each pair's geometry they all map.
"""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import numpy as np

from mee_addon.capture.video import VideoInfo
from mee_addon.lens_profiles import HERO9_WIDE
from mee_addon.tracking.colmap_map import MapCamera, MapOptions, build_map
from mee_addon.tracking.gyro_check import MapCheck
from mee_addon.tracking.keyframes import Keyframes
from mee_addon.tracking.lens_choice import LensChoice
from mee_addon.tracking.solve import MIN_MAP_COVERAGE, map_or_rematch

FIXTURE = Path(__file__).parent / "fixtures" / "standing-street-keyframes"
SIZE = (640, 360)
FPS = 30.0


def _keyframes(folder: Path) -> Keyframes:
    names = sorted(path.name for path in FIXTURE.glob("*.png"))
    shutil.copytree(FIXTURE, folder / "images")
    indices = np.array([int(name.split(".")[0]) for name in names])
    return Keyframes(indices, names, np.full(len(names), 500), int(indices[-1]) + 1, np.zeros(0, int))


def _info(frames: int) -> VideoInfo:
    return VideoInfo(path="", frames=frames, fps=FPS, width=SIZE[0], height=SIZE[1], duration_s=frames / FPS,
                     creation_time=None, timecode=None, timecode_s=None, stabilised=None, telemetry={},
                     image_turn_deg=None)


def test_keyframes_that_map_poorly_are_matched_again_along_their_geometry_and_all_map(tmp_path):
    keys = _keyframes(tmp_path / "first")
    choice = LensChoice(HERO9_WIDE.lens(*SIZE), "given")
    messages: list[str] = []
    models, _, options, folder = map_or_rematch(keys, tmp_path / "first", choice, _info(keys.frames), SIZE,
                                                MapOptions(threads=1), MapCheck(None, FPS), {},
                                                lambda _, message: messages.append(message), None)
    assert models and models[0].num_reg_images() == len(keys.names)
    if options.guided_matching:  # the retry made it: it says so, and its own folder holds the database it mapped
        assert folder == tmp_path / "first" / "guided" and (folder / "database.db").exists()
        assert any("matched again along each pair's geometry" in message for message in messages)


def test_guided_matching_reaches_colmap_and_maps_every_keyframe(tmp_path):
    keys = _keyframes(tmp_path)
    options = dataclasses.replace(MapOptions(threads=1), guided_matching=True)
    models, _ = build_map(tmp_path / "images", keys.names, MapCamera(HERO9_WIDE.lens(*SIZE)), tmp_path, options)
    assert models[0].num_reg_images() / len(keys.names) >= MIN_MAP_COVERAGE
    assert models[0].num_reg_images() == len(keys.names)
