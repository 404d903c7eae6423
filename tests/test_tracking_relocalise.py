"""A keyframe the map left out is placed in it by its features, or not at all."""

from __future__ import annotations

import cv2
import numpy as np
import pycolmap
import pytest

from mee_addon.lens import Lens
from mee_addon.tracking.colmap_map import MapCamera, MapOptions, build_map
from mee_addon.tracking.relocalise import relocalise

MIRRORED = "999999.png"  # sorts after every keyframe of the clip


@pytest.fixture(scope="module")
def mapped(tmp_path_factory, demo_keyframes):
    """The demo clip's keyframes and, last, one of them mirrored left to right: the same walls
    and texture, but no place in the room shows them so."""
    work = tmp_path_factory.mktemp("relocalise")
    keys = demo_keyframes(work, 4.0, seed=3)
    middle = keys.names[len(keys.names) // 2]
    cv2.imwrite(str(work / "images" / MIRRORED), cv2.flip(cv2.imread(str(work / "images" / middle)), 1))
    names = [*keys.names, MIRRORED]
    models, _ = build_map(work / "images", names, MapCamera(Lens.pinhole_from_fov(640, 360, 90.0)), work,
                          MapOptions(overlap=2, long_pairs=(), threads=1))
    return work, names, models[0], (middle, int(keys.indices[len(keys.names) // 2]))


def _centre(pose) -> np.ndarray:
    return -pose.rotation.matrix().T @ pose.translation


def test_a_keyframe_taken_out_of_the_map_is_put_back_where_it_was(mapped):
    work, names, mapped_model, (middle, frame) = mapped
    model = pycolmap.Reconstruction(mapped_model)  # the fixture's own stays whole for the other test
    image = next(i for i in model.images.values() if i.name == middle)
    truth = image.cam_from_world()
    extent = np.ptp([_centre(i.cam_from_world()) for i in model.images.values() if i.has_pose], axis=0).max()
    model.deregister_frame(image.frame_id)
    placed = relocalise(work / "database.db", {middle: frame}, model, limit=150)
    assert middle in placed
    found = placed[middle]
    turn = np.degrees(np.arccos(np.clip((np.trace(found.pose.rotation.matrix().T @ truth.rotation.matrix()) - 1) / 2, -1, 1)))
    assert turn < 0.5
    assert np.linalg.norm(_centre(found.pose) - _centre(truth)) < 0.02 * extent
    assert len(found.xy) == 150 and found.xy.shape == (len(found.xyz), 2)
    assert len({tuple(p) for p in found.xyz}) == len(found.xyz)  # no map point counted twice


def test_a_mirrored_view_of_the_same_room_is_left_out(mapped):
    work, names, model, _ = mapped
    assert MIRRORED not in {i.name for i in model.images.values() if i.has_pose}
    assert relocalise(work / "database.db", {MIRRORED: 0}, model, limit=150) == {}
