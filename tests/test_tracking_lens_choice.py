"""Where tracking's lens comes from: given, board, GoPro table, self-calibration held to range."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from mee_addon.capture.video import probe_video
from mee_addon.cli import main
from mee_addon.errors import InputError
from mee_addon.lens import Lens
from mee_addon.lens_profiles import HERO6_WIDE
from mee_addon.synth.demo_clip import render_demo_clip
from mee_addon.tracking import lens_choice
from mee_addon.tracking.lens_choice import BoardScan, choose_lens, held_to_range, read_lens_file
from mee_addon.tracking.solve import MAX_UNIT_FOCAL, SolveOptions, keeps_refined, solve_video

KARMA = "tests/fixtures/gopro-karma.mp4"


def test_precedence_given_then_board_then_profile():
    info = probe_video(KARMA)
    given = {"model": "pinhole", "fx": 400.0, "fy": 400.0, "cx": 427.0, "cy": 240.0, "dist": []}
    assert choose_lens(KARMA, info, given, None).source == "given"
    profile = choose_lens(KARMA, info, None, BoardScan(info))  # a scan that saw no board
    assert profile.source == "profile" and profile.lens == HERO6_WIDE.lens(854, 480)
    assert profile.to_json(profile.lens)["board"] == {"views": 0, "seconds": 0.0}


def test_self_calibration_is_held_to_a_plausible_range():
    narrow = Lens.pinhole_from_fov(640, 360, 30.0)
    held, bounds = held_to_range(narrow)
    assert held.hfov_deg() == pytest.approx(60.0) and bounds == ["horizontal field of view 30 degrees held at 60"]
    folding = Lens("opencv", 640, 360, 300.0, 300.0, 320.0, 180.0, (-2.0, 0.0, 0.0, 0.0, 0.0))
    held, bounds = held_to_range(folding)
    assert held.dist[0] == -0.5 and math.isfinite(held.hfov_deg()) and len(bounds) >= 1
    plausible = Lens("opencv", 640, 360, 300.0, 300.0, 320.0, 180.0, (-0.1, 0.0, 0.0, 0.0, 0.0))
    assert held_to_range(plausible) == (plausible, [])


def test_a_table_lens_refined_replaces_the_fixed_map_only_within_its_bound_and_when_it_explains_more():
    """The GoPro table lens is mapped fixed and with its focal length refined; the refined map
    wins on more keyframes, or as many reprojected better, and never past MAX_UNIT_FOCAL
    (a real HERO5 walk refined the focal length by +600 %)."""
    fixed = (60, 0.758)
    assert keeps_refined(-0.0014, fixed, (60, 0.666))  # the bent street walk: same keyframes, better fit
    assert keeps_refined(0.0246, (45, 0.741), (60, 0.722))  # the broken one: more keyframes
    assert not keeps_refined(0.018, (60, 0.705), (60, 0.725))  # as many keyframes, a worse fit
    assert not keeps_refined(0.0, fixed, (59, 0.5))  # a keyframe fewer outweighs a better fit
    assert not keeps_refined(MAX_UNIT_FOCAL * 1.01, fixed, (65, 0.3)) and not keeps_refined(5.96, fixed, (65, 0.3))
    assert not keeps_refined(None, fixed, (0, float("inf")))


def test_where_the_two_maps_disagree_the_one_that_explains_its_keyframes_better_is_kept():
    """Two maps of the same keyframes that no similarity carries onto each other: one is bent,
    and the street walk whose refined map held 22 keyframes more had bent round them. A
    fragment is not kept for reprojecting well, and maps too little shared to compare are
    judged as agreeing."""
    assert not keeps_refined(-0.0423, (78, 0.887), (100, 0.955), maps_agree=False)  # the bent refined map
    assert keeps_refined(-0.0423, (78, 0.887), (100, 0.955), maps_agree=True)  # agreeing: more keyframes win
    assert keeps_refined(-0.0423, (78, 0.887), (100, 0.955), maps_agree=None)
    assert keeps_refined(0.01, (93, 0.893), (80, 0.745), maps_agree=False)
    assert not keeps_refined(0.01, (93, 0.893), (40, 0.745), maps_agree=False)  # a fragment of a map
    assert keeps_refined(0.01, (30, 0.6), (93, 0.893), maps_agree=False)  # the fixed map is the fragment
    assert not keeps_refined(MAX_UNIT_FOCAL * 1.01, (93, 0.893), (80, 0.745), maps_agree=False)  # the bound still holds


def test_a_self_calibration_that_ends_at_a_bound_is_mapped_again_there_and_warns(tmp_path, monkeypatch):
    render_demo_clip(tmp_path / "clip.mp4", 2.5, seed=7, skip_s=1.0)  # a 92 degree pinhole
    monkeypatch.setattr(lens_choice, "HFOV_RANGE_DEG", (100.0, 170.0))
    summary = solve_video(tmp_path / "clip.mp4", tmp_path / "out", options=SolveOptions(threads=2))
    assert len(summary["warnings"]) == 1 and "held at 100" in summary["warnings"][0]
    assert "camera_intrinsics" in summary["warnings"][0]
    lens = summary["lens"]
    assert lens["source"] == "self-calibration" and lens["held_at"] and lens["hfov_deg"] == pytest.approx(100.0, abs=0.01)
    assert summary["camera"]["model"] == "OPENCV" and summary["registered_fraction"] > 0.9


def test_a_lens_file_and_its_size(tmp_path, capsys):
    lens = HERO6_WIDE.lens(1920, 1080)
    (tmp_path / "lens.json").write_text(json.dumps(lens.to_json()))
    entry = read_lens_file(tmp_path / "lens.json")
    assert Lens.from_intrinsics(entry, 854, 480) == lens.scaled(854, 480)
    (tmp_path / "bad.json").write_text('{"model": "fisheye", "fx": 300, "fy": 300, "cx": 320, "cy": 180, "dist": [1]}')
    with pytest.raises(InputError, match="bad.json is not a lens"):
        read_lens_file(tmp_path / "bad.json")
    (tmp_path / "broken.json").write_text("{")
    with pytest.raises(InputError, match="is not a readable JSON lens"):
        read_lens_file(tmp_path / "broken.json")
    status = main(["slam", "--video", KARMA, "--out", str(tmp_path / "out"), "--intrinsics", "300,300,427,240",
                   "--lens", str(tmp_path / "lens.json")])
    assert status == 2 and "--intrinsics and --lens both give the lens" in capsys.readouterr().err
    assert not np.any([p.name == "camera.npz" for p in tmp_path.rglob("*")])
