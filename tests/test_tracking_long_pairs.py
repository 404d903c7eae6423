"""Keyframes further apart than the sequential overlap are matched too, under a stricter bound."""

from __future__ import annotations

import pycolmap
import pytest

from mee_addon.lens import Lens
from mee_addon.tracking.colmap_map import MapCamera, MapOptions, build_map
from mee_addon.tracking.solve import SolveOptions


@pytest.fixture(scope="module")
def keyframes(tmp_path_factory, demo_keyframes):
    work = tmp_path_factory.mktemp("long_pairs")
    keys = demo_keyframes(work, 4.0, seed=3)
    assert len(keys.names) >= 8
    return work, keys.names


def _verified_steps(work, names: list[str], options: MapOptions) -> dict[int, list[int]]:
    """Inliers of every verified keyframe pair, by how many keyframes apart the pair is."""
    build_map(work / "images", names, MapCamera(Lens.pinhole_from_fov(640, 360, 90.0)), work, options)
    db = pycolmap.Database.open(work / "database.db")
    try:
        index = {image.image_id: names.index(image.name) for image in db.read_all_images()}
        pair_ids, geometries = db.read_two_view_geometries()
        steps: dict[int, list[int]] = {}
        for pair_id, geometry in zip(pair_ids, geometries, strict=True):
            first, second = pycolmap.pair_id_to_image_pair(pair_id)
            if len(geometry.inlier_matches):
                steps.setdefault(abs(index[first] - index[second]), []).append(len(geometry.inlier_matches))
        return steps
    finally:
        db.close()


def test_keyframes_a_long_step_apart_are_matched_with_the_stricter_bound_or_not_at_all(keyframes):
    """Tracking's own pairs are 8 and 16 keyframes apart past an overlap of 4 (5-7 apart are never
    matched); this clip is shorter, so 2 and 4 past 1, and the bound set so high that some of the
    long pairs miss it."""
    work, names = keyframes
    assert SolveOptions().overlap == 4
    assert MapOptions().long_pairs == (8, 16)
    assert MapOptions().long_pair_inliers == 100
    loose = _verified_steps(work, names, MapOptions(overlap=1, long_pairs=(2, 4), long_pair_inliers=15, threads=1))
    bound = sorted(loose[4])[len(loose[4]) // 2] + 1
    strict = _verified_steps(work, names, MapOptions(overlap=1, long_pairs=(2, 4), long_pair_inliers=bound, threads=1))
    assert set(loose) == {1, 2, 4}  # nothing but the overlap and the long steps is matched
    assert strict.get(4) and min(strict[4]) >= bound and len(strict[4]) < len(loose[4])
    assert strict[1] == loose[1]  # the overlap keeps COLMAP's own bound


def test_without_long_pairs_only_the_overlap_is_matched(keyframes):
    work, names = keyframes
    steps = _verified_steps(work, names, MapOptions(overlap=1, long_pairs=(), threads=1))
    assert set(steps) == {1}


def test_a_long_step_within_the_overlap_is_refused():
    with pytest.raises(ValueError, match="beyond the sequential overlap"):
        MapOptions(overlap=6, long_pairs=(4, 8))
