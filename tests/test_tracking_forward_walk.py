"""Walking straight ahead through a GoPro-like fisheye: every frame tracked, the lens used as a model.

The clip (``tracking.walk_clip``) walks 8 m down a textured street at 1.4 m/s with a walker's
head bob and glances, seen through the HERO9 Black's Wide lens at 640 x 360. COLMAP's
default initialisation refuses every pair of such views (their motion is along the viewing
direction); with that lifted, the map and the trajectory hold every frame, with the lens
known and with it self-calibrated (from the fisheye prior, whose map reprojects better).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from mee_addon.lens import Lens
from mee_addon.lens_profiles import HERO9_WIDE
from mee_addon.tracking.accuracy import orientation_errors, slam_metrics
from mee_addon.tracking.colmap_map import MapCamera, MapOptions, build_map, lens_of
from mee_addon.tracking.keyframes import select_keyframes
from mee_addon.tracking.solve import SolveOptions, solve_video
from mee_addon.tracking.walk_clip import render_walk_clip

LENS = HERO9_WIDE.lens(640, 360)
FPS = 15.0
SECONDS = 6.0


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    folder = tmp_path_factory.mktemp("walk")
    return folder, render_walk_clip(folder / "walk.mp4", LENS, SECONDS, FPS)


def _solve(folder, name, intrinsics=None):
    summary = solve_video(folder / "walk.mp4", folder / name, intrinsics, SolveOptions(threads=2))
    with np.load(folder / name / "camera.npz") as data:
        return summary, dict(data)


def test_colmaps_default_initialisation_finds_no_pair_in_a_forward_walk(walk, tmp_path):
    folder, _ = walk
    (tmp_path / "images").mkdir()
    keys = select_keyframes(folder / "walk.mp4", (640, 360), tmp_path / "images", int(SECONDS * FPS), FPS)
    default, _ = build_map(tmp_path / "images", keys.names, MapCamera(LENS), tmp_path, MapOptions(threads=2, max_forward_motion=0.95))
    ours, _ = build_map(tmp_path / "images", keys.names, MapCamera(LENS), tmp_path, MapOptions(threads=2))
    assert default == [] or default[0].num_reg_images() < len(keys.names) / 2
    assert ours and ours[0].num_reg_images() == len(keys.names)


def test_a_known_fisheye_tracks_every_frame(walk):
    folder, truth = walk
    summary, camera = _solve(folder, "given", LENS.intrinsics())
    assert summary["camera"]["model"] == "OPENCV_FISHEYE" and summary["lens"]["source"] == "given"
    assert Lens.from_json(json.loads(str(camera["lens_json"]))) == LENS and np.allclose(camera["K"], LENS.K)
    metrics = slam_metrics(camera, truth.R_wc, truth.p_wc, performance_start=0)
    assert metrics["slam_registered_fraction"] == 1.0 and metrics["slam_segments"] == 1
    assert np.median(orientation_errors(camera["R_wc"], truth.R_wc, camera["status"] > 0)) < 0.3
    assert metrics["slam_pos_err_cm"] < 3.0  # of 8.4 m walked


def test_a_self_calibrated_lens_still_tracks_every_frame(walk):
    folder, truth = walk
    summary, camera = _solve(folder, "self")
    lens = summary["lens"]
    assert lens["source"] == "self-calibration" and lens["model"] == "fisheye"  # the fisheye prior's map wins
    assert lens["hfov_deg"] == pytest.approx(LENS.hfov_deg(), abs=3.0)
    assert summary["registered_fraction"] >= 0.95
    metrics = slam_metrics(camera, truth.R_wc, truth.p_wc, performance_start=0)
    assert metrics["slam_perf_orient_err_deg"] < 0.5


def test_a_table_lens_mapped_with_its_focal_refined_finds_the_cameras_own(tmp_path):
    """The GoPro table holds a model's calibration, and one camera is a percent or two off it:
    tracking maps the keyframes again with the focal length refined (``solve._unit_refined``). On a walk filmed by a unit 2 % longer in focal length,
    the refined focal lengths land within 1.5 % of the unit's, the distortion stays the table's."""
    unit = LENS.with_focal_scale(1.02)
    render_walk_clip(tmp_path / "walk.mp4", unit, SECONDS, FPS)
    (tmp_path / "images").mkdir()
    keys = select_keyframes(tmp_path / "walk.mp4", (640, 360), tmp_path / "images", int(SECONDS * FPS), FPS)
    models, _ = build_map(tmp_path / "images", keys.names, MapCamera(LENS, refine_focal=True), tmp_path, MapOptions(threads=2))
    found = lens_of(next(iter(models[0].cameras.values())))
    assert models[0].num_reg_images() == len(keys.names)
    # COLMAP refines the fisheye's two focal lengths apart: 0.4 % and 1.2 % off the unit's measured.
    assert abs(found.fx / unit.fx - 1.0) < 0.015 and abs(found.fy / unit.fy - 1.0) < 0.015, (found.fx, found.fy, unit.fx)
    assert abs(found.fx / LENS.fx - 1.0) > 0.01  # it did move off the table, towards the unit
    assert found.model == "fisheye" and found.dist == LENS.dist and (found.cx, found.cy) == (LENS.cx, LENS.cy)
