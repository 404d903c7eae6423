"""Partial models that share keyframes end up in one set of coordinates; disjoint ones do not."""

from __future__ import annotations

import numpy as np
import pycolmap
import pytest

from mee_addon.lens import Lens
from mee_addon.tracking.colmap_map import MapCamera, MapOptions, build_map
from mee_addon.tracking.merge import agree, camera_poses, merge_overlapping


@pytest.fixture(scope="module")
def model(tmp_path_factory, demo_keyframes):
    work = tmp_path_factory.mktemp("merge")
    keys = demo_keyframes(work, 3.0, seed=2)
    models, _ = build_map(work / "images", keys.names, MapCamera(Lens.pinhole_from_fov(640, 360, 90.0), refine=True), work,
                          MapOptions(threads=1))
    assert models and models[0].num_reg_images() >= 6
    return models[0]


def _keep(model: pycolmap.Reconstruction, names: set[str]) -> pycolmap.Reconstruction:
    part = pycolmap.Reconstruction(model)
    for image in list(part.images.values()):
        if image.name not in names:
            part.deregister_frame(image.frame_id)
    return part


def _centres(model: pycolmap.Reconstruction) -> dict[str, np.ndarray]:
    return {i.name: np.asarray(i.projection_center()).ravel() for i in model.images.values() if i.has_pose}


def test_overlapping_parts_are_merged_exactly(model):
    names = sorted(i.name for i in model.images.values() if i.has_pose)
    cut = len(names) // 2
    first, second = _keep(model, set(names[:cut + 2])), _keep(model, set(names[cut - 2:]))
    moved = pycolmap.Sim3d(2.5, pycolmap.Rotation3d(np.array([0.3, -0.2, 1.0])), np.array([1.0, -4.0, 0.5]))
    second.transform(moved)
    assert agree(camera_poses(second), camera_poses(first)) is True  # JSON's true, not numpy's
    assert merge_overlapping([first, second]) == [0, 0]
    truth = _centres(model)
    for name, centre in _centres(second).items():
        assert np.allclose(centre, truth[name], atol=1e-6)


def test_parts_without_shared_keyframes_stay_segments(model):
    names = sorted(i.name for i in model.images.values() if i.has_pose)
    cut = len(names) // 2
    first, second = _keep(model, set(names[:cut])), _keep(model, set(names[cut:]))
    before = _centres(second)
    assert agree(camera_poses(second), camera_poses(first)) is None  # nothing shared to compare
    assert merge_overlapping([first, second]) == [0, 1]
    assert all(np.allclose(before[n], c) for n, c in _centres(second).items())


@pytest.mark.parametrize("turn", [0.0, 0.2], ids=["scale alone", "scale and turn"])
def test_parts_whose_shared_keyframes_disagree_stay_segments(model, turn):
    """A bent part (its scale jumping threefold within the shared keyframes, as a map built from
    few views does) is not forced onto the other: no similarity carries its cameras there. With
    the scale alone the centres give it away; turned too, the orientations as well."""
    names = sorted(i.name for i in model.images.values() if i.has_pose)
    cut = len(names) // 2
    first, second = _keep(model, set(names[:cut + 3])), _keep(model, set(names[cut - 3:]))
    bent = pycolmap.Reconstruction(second)
    bent.transform(pycolmap.Sim3d(3.0, pycolmap.Rotation3d(np.array([0.0, 0.0, turn])), np.array([0.5, 0.0, 0.0])))
    for name in names[cut - 3:cut]:
        image = next(i for i in second.images.values() if i.name == name)
        second.frame(image.frame_id).rig_from_world = bent.frame(image.frame_id).rig_from_world
    before = _centres(second)
    assert agree(camera_poses(second), camera_poses(first)) is False
    assert merge_overlapping([first, second]) == [0, 1]
    assert all(np.allclose(before[n], c) for n, c in _centres(second).items())
