"""The camera's gyro judges a keyframe map: a map that turns otherwise between two keyframes is bent."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mee_addon.capture.video import TelemetryStream, probe_video
from mee_addon.lens import Lens
from mee_addon.tracking.colmap_map import MapCamera, MapOptions, build_map
from mee_addon.tracking.gyro_check import MAX_MISFIT_DEG, MapCheck, bent, gyro_misfit_deg
from mee_addon.tracking.lens_choice import LensChoice
from mee_addon.tracking.merge import camera_poses
from mee_addon.tracking.solve import keeps_refined, map_or_rematch

FPS = 30.0
RATE_HZ = 200.0


@pytest.fixture(scope="module")
def mapped(tmp_path_factory, demo_keyframes):
    work = tmp_path_factory.mktemp("gyro_check")
    keys = demo_keyframes(work, 3.0, seed=2)
    lens = Lens.pinhole_from_fov(640, 360, 90.0)
    models, _ = build_map(work / "images", keys.names, MapCamera(lens), work, MapOptions(threads=1))
    assert models and models[0].num_reg_images() == len(keys.names)
    return work, keys, lens, models


def _gyro_of(models, keys, extra_turn_deg: float = 0.0, from_keyframe: int = 3, bias_deg_s: float = 0.0,
             share: float = 1.0) -> TelemetryStream:
    """A gyro that turns as the map does between its keyframes (camera axes, rad/s), with
    ``extra_turn_deg`` more about the camera's x axis between keyframes ``from_keyframe`` and the
    next, a bias on every axis, and ``share`` of the map's turns (0: a gyro that sees none of them)."""
    poses = camera_poses(models[0])
    frame_of = dict(zip(keys.names, keys.indices.tolist(), strict=True))
    names = sorted(poses, key=frame_of.__getitem__)
    times = np.array([frame_of[n] / FPS for n in names])
    R_wc = np.array([poses[n][0] for n in names])
    rates = Rotation.from_matrix(np.swapaxes(R_wc[:-1], 1, 2) @ R_wc[1:]).as_rotvec() / np.diff(times)[:, None]
    rates[from_keyframe, 0] += np.radians(extra_turn_deg) / (times[from_keyframe + 1] - times[from_keyframe])
    rates = share * rates + np.radians(bias_deg_s)
    samples = np.arange(0.0, times[-1] + 0.1, 1 / RATE_HZ)
    # Each sample carries the rate of the keyframe interval it lies in; the trapezoid across each
    # interval's end blends two rates over one 5 ms step, far inside the test's 1° bound.
    interval = np.clip(np.searchsorted(times, samples, side="right") - 1, 0, len(rates) - 1)
    return TelemetryStream("GYRO", samples, rates[interval], "rad/s", None, None, "camera")


def test_a_map_that_turns_as_its_gyro_is_not_bent_and_one_turned_ten_degrees_more_is(mapped):
    _, keys, _, models = mapped
    frame_of = dict(zip(keys.names, keys.indices.tolist(), strict=True))
    sound = gyro_misfit_deg(models[0], frame_of, FPS, _gyro_of(models, keys))
    turned = gyro_misfit_deg(models[0], frame_of, FPS, _gyro_of(models, keys, extra_turn_deg=10.0))
    assert sound is not None and sound < 1.0 and not bent(sound)
    assert turned is not None and 9.0 < turned < 11.0 and bent(turned)
    assert MapCheck(_gyro_of(models, keys, 10.0), FPS).misfit_deg(models, keys) == pytest.approx(turned)


def test_a_gyro_s_bias_is_taken_out_before_it_judges(mapped):
    _, keys, _, models = mapped
    check = MapCheck(_gyro_of(models, keys, extra_turn_deg=10.0, bias_deg_s=0.7), FPS)
    assert 9.0 < check.misfit_deg(models, keys) < 11.0
    assert MapCheck(_gyro_of(models, keys, bias_deg_s=0.7), FPS).misfit_deg(models, keys) < 1.0


def test_a_gyro_that_does_not_turn_with_the_picture_judges_nothing(mapped):
    _, keys, _, models = mapped
    assert MapCheck(_gyro_of(models, keys, share=0.0), FPS).misfit_deg(models, keys) is None
    assert MapCheck(_gyro_of(models, keys, share=0.5), FPS).misfit_deg(models, keys) is None


def test_without_a_gyro_nothing_is_judged(mapped):
    _, keys, _, models = mapped
    assert MapCheck(None, FPS).misfit_deg(models, keys) is None and not bent(None)
    assert MapCheck(_gyro_of(models, keys), FPS).misfit_deg([], keys) is None


def test_of_two_disagreeing_maps_the_one_the_gyro_calls_bent_is_dropped():
    fixed, refined = (60, 0.6843), (60, 0.6846)  # the street walk's two maps: the fixed one was bent
    assert not keeps_refined(-0.02, fixed, refined, maps_agree=False)
    assert keeps_refined(-0.02, fixed, refined, maps_agree=False, bent_maps=(True, False))
    assert not keeps_refined(-0.02, (60, 0.70), (60, 0.60), maps_agree=False, bent_maps=(False, True))
    assert keeps_refined(-0.02, (60, 0.70), (60, 0.60), maps_agree=False, bent_maps=(True, True))  # no say: as before
    assert not keeps_refined(0.2, fixed, refined, maps_agree=False, bent_maps=(True, False))  # the focal bound holds


def test_a_map_the_gyro_calls_bent_is_matched_again(mapped, tmp_path):
    work, keys, lens, models = mapped
    shutil.copytree(work / "images", tmp_path / "images")
    messages: list[str] = []
    check = MapCheck(_gyro_of(models, keys, extra_turn_deg=4 * MAX_MISFIT_DEG), FPS)
    found, _, options, folder = map_or_rematch(keys, tmp_path, LensChoice(lens, "given"), probe_video(work / "clip.mp4"), (640, 360),
                                               MapOptions(threads=1), check, {},
                                               lambda _, message: messages.append(message), None)
    assert any("away from the camera's gyro" in message for message in messages)
    assert (tmp_path / "guided" / "database.db").exists()  # the second map was made
    assert found and found[0].num_reg_images() == len(keys.names)
    assert folder == (tmp_path / "guided" if options.guided_matching else tmp_path)
