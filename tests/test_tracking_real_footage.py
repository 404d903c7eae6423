"""Camera tracking on real footage (``tests/fixtures/README.md``): a GoPro HERO5 on a drone, whose
lens comes from the GoPro table, and head-worn fisheye footage walking forward outdoors.

Tracking is deterministic (``test_tracking_repeat.py``), so one run of each stands for every run.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from mee_addon.cli import main
from mee_addon.lens import Lens
from mee_addon.lens_profiles import HERO6_WIDE
from mee_addon.tracking.solve import MAX_UNIT_FOCAL, SolveOptions, solve_video
from mee_addon.tracking.trajectory import LOST

FIXTURES = "tests/fixtures"


def _track(video: str, out):
    summary = solve_video(f"{FIXTURES}/{video}", out, options=SolveOptions(threads=2))
    with np.load(out / "camera.npz") as data:
        return summary, dict(data)


def test_a_readout_given_for_a_video_without_a_gyro_is_named_as_unused(tmp_path, capsys):
    """The fisheye glasses record no telemetry: a readout the user gives cannot be undone
    without the camera's turn during it, and the warning says so instead of dropping it."""
    assert main(["slam", "--video", f"{FIXTURES}/aria-fisheye-walk.mp4", "--out", str(tmp_path), "--readout-ms", "15",
                 "--json", "--progress", "none"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["rolling_shutter"] == {"readout_ms": None, "source": None, "reason": "no camera gyro in known axes"}
    assert ("a rolling-shutter readout of 15 ms was given, but no camera gyro in known axes to undo it with: the frames "
            "were tracked as filmed") in summary["warnings"]


@pytest.fixture(scope="module")
def karma(tmp_path_factory):
    return _track("gopro-karma.mp4", tmp_path_factory.mktemp("karma"))


@pytest.fixture(scope="module")
def aria(tmp_path_factory):
    return _track("aria-fisheye-walk.mp4", tmp_path_factory.mktemp("aria"))


def test_the_gopro_clip_is_tracked_through_its_table_lens_in_every_frame(karma):
    summary, camera = karma
    assert summary["registered_fraction"] == 1.0 and summary["lost_spans"] == [] and len(summary["segments"]) == 1
    lens = summary["lens"]
    assert lens["source"] == "profile" and lens["fixed"] is True and lens["profile"]["camera"] == "HERO5 Black"
    assert lens["device"] == {"name": "Camera", "firmware": "HD5.02.02.00.00"} and lens["board"]["views"] == 0
    # Mapped again with the focal length refined, the flight bends it far past a unit's spread: the table stays.
    refined = lens["focal_refined"]
    assert refined["kept"] is False and abs(refined["focal_moved"]) > MAX_UNIT_FOCAL, refined
    assert summary["camera"]["model"] == "OPENCV_FISHEYE" and summary["warnings"] == []
    # Its gyro does not turn with the picture (the drone yaws under the gimbal): it judges no map.
    assert summary["map_gyro_misfit_deg"] is None and summary["guided_matching"] is False
    # Nor does it read the rolling shutter off the map: the frames are tracked as filmed.
    assert summary["rolling_shutter"] == {"readout_ms": None, "source": None,
                                          "reason": "the camera's gyro does not turn with the picture"}
    used = Lens.from_json(json.loads(str(camera["lens_json"])))
    table = HERO6_WIDE.lens(854, 480)
    assert used.model == table.model and np.allclose(used.K, table.K) and np.allclose(used.dist, table.dist)
    assert np.allclose(camera["K"], used.K)


def test_forward_walking_through_a_real_fisheye_keeps_the_track(aria):
    summary, camera = aria
    assert summary["frames"] == 24
    assert np.mean(camera["status"] != LOST) >= 0.95 and len(summary["segments"]) == 1
    lens = summary["lens"]
    assert lens["source"] == "self-calibration"  # no telemetry, no board: estimated
    # Of the two priors, the fisheye's map reprojects better and is kept.
    assert [t["model"] for t in lens["tried"]] == ["pinhole", "fisheye"] and lens["model"] == "fisheye"
    assert lens["tried"][1]["error_px"] < lens["tried"][0]["error_px"] and lens["hfov_deg"] > 110
    # The walk goes forward: the camera centres advance along its viewing direction (through a
    # SIMPLE_RADIAL lens instead, the same frames came out walking sideways).
    posed = camera["status"] != LOST
    travel = camera["p_wc"][posed][-1] - camera["p_wc"][posed][0]
    forward = camera["R_wc"][posed][0][:, 2]
    assert travel @ forward > 0.8 * np.linalg.norm(travel)
