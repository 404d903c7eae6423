"""The stages' settings kept in take.json: what changed is written, nothing else, and a bad
value leaves the file as it was."""

import json

import pytest

from mee_addon.errors import InputError
from mee_addon.protocol import ABOVE_MARK_M, BOARD
from mee_addon.take import read_take_spec, write_take
from mee_addon.take_settings import current_settings, save_settings


@pytest.fixture()
def take(tmp_path):
    write_take(tmp_path, {"video": "head.mp4", "watch_left": "l.csv", "watch_right": "r.csv", "made_by": "a newer tool"})
    return tmp_path


def test_the_defaults_are_the_protocols_until_a_setting_is_saved(take):
    assert current_settings(take).board_height_m == BOARD.height_m
    assert current_settings(take).camera_above_mark_m == ABOVE_MARK_M
    assert save_settings(take, board_height_m=BOARD.height_m, hand_detector="mediapipe") == []  # nothing to write
    assert "board" not in json.loads((take / "take.json").read_text())


def test_only_the_changed_settings_are_written_and_the_rest_of_take_json_stays(take):
    lens = {"model": "opencv", "fx": 500.0, "fy": 500.0, "cx": 320.0, "cy": 240.0, "dist": [0.1, -0.05, 0.0, 0.0, 0.0]}
    assert save_settings(take, board_height_m=0.8, camera_above_mark_m=0.03, lens=lens) == ["board_height_m", "lens"]
    spec = read_take_spec(take)
    assert spec.board.height_m == 0.8 and (spec.board.camera_marks_m == BOARD.camera_marks_m).all()
    assert spec.camera_intrinsics["fx"] == 500.0 and spec.extra["made_by"] == "a newer tool"
    assert save_settings(take, lens=None) == ["lens"] and read_take_spec(take).camera_intrinsics is None


def test_planted_feet_are_held_unless_the_take_says_not(take):
    assert current_settings(take).hold_planted_feet is True
    assert save_settings(take, hold_planted_feet=False) == ["hold_planted_feet"]
    assert json.loads((take / "take.json").read_text())["hold_planted_feet"] is False
    assert read_take_spec(take).hold_planted_feet is False and read_take_spec(take).extra["made_by"] == "a newer tool"
    entries = json.loads((take / "take.json").read_text())
    (take / "take.json").write_text(json.dumps({**entries, "hold_planted_feet": "no"}))
    with pytest.raises(InputError, match="hold_planted_feet.*expected true or false"):
        read_take_spec(take)


def test_a_known_rolling_shutter_readout_is_kept_and_given_to_camera_tracking(take):
    """Without one, tracking reads the readout off the map; a user who knows the camera's (or
    that it has a global shutter, 0) sets it, and the slam stage tracks with it."""
    from mee_addon.stages.slam import options_for

    assert current_settings(take).readout_ms is None and options_for(read_take_spec(take)).readout_s is None
    assert save_settings(take, readout_ms=18.5) == ["readout_ms"]
    assert json.loads((take / "take.json").read_text())["camera_readout_ms"] == 18.5
    assert options_for(read_take_spec(take)).readout_s == pytest.approx(0.0185)
    assert save_settings(take, readout_ms=0.0) == ["readout_ms"] and options_for(read_take_spec(take)).readout_s == 0.0
    assert save_settings(take, readout_ms=None) == ["readout_ms"]
    assert "camera_readout_ms" not in json.loads((take / "take.json").read_text())
    before = (take / "take.json").read_text()
    with pytest.raises(InputError, match=r"'camera_readout_ms' is 250.*from 0.0 to 40.0"):
        save_settings(take, readout_ms=250.0)  # seconds' worth of milliseconds: no camera reads a frame that slowly
    assert (take / "take.json").read_text() == before


def test_a_bad_value_names_its_key_and_leaves_take_json_as_it_was(take):
    before = (take / "take.json").read_text()
    with pytest.raises(InputError, match="board.height_m"):
        save_settings(take, board_height_m=-1.0)
    with pytest.raises(InputError, match="camera_intrinsics.dist"):
        save_settings(take, lens={"model": "fisheye", "fx": 1.0, "fy": 1.0, "cx": 0.0, "cy": 0.0, "dist": [0.1]})
    assert (take / "take.json").read_text() == before
