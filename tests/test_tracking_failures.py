"""What the ``slam`` stage says when it cannot track, and that it leaves earlier results alone."""

from __future__ import annotations

import dataclasses
import signal
import time

import numpy as np
import pycolmap
import pytest

from mee_addon.errors import InputError
from mee_addon.stages import run_stage
from mee_addon.stages import slam as slam_stage
from mee_addon.synth.demo_clip import render_demo_clip
from mee_addon.take import write_take
from mee_addon.tracking.colmap_map import Cancelled, run_cancellable
from mee_addon.tracking.lens_choice import parse_intrinsics


@pytest.fixture
def one_thread(monkeypatch):
    monkeypatch.setattr(slam_stage, "OPTIONS", dataclasses.replace(slam_stage.OPTIONS, threads=1))


def _take(folder, **extra):
    write_take(folder, {"video": "head.mp4", **extra})
    return folder


def test_flat_room_fails_naming_texture_and_keeps_the_old_result(tmp_path, one_thread):
    render_demo_clip(tmp_path / "head.mp4", 2.0, seed=3, textured=False)
    _take(tmp_path)
    (tmp_path / "camera.npz").write_bytes(b"previous result")
    with pytest.raises(InputError, match="too little texture") as caught:
        run_stage(tmp_path, "slam")
    assert "head.mp4" in str(caught.value) and "visible detail" in str(caught.value)
    assert (tmp_path / "camera.npz").read_bytes() == b"previous result"
    assert not (tmp_path / "points.ply").exists() and not (tmp_path / "stage_slam.json").exists()


def test_too_few_frames(tmp_path, one_thread):
    render_demo_clip(tmp_path / "head.mp4", 0.3, seed=3)
    _take(tmp_path)
    with pytest.raises(InputError, match=r"has 9 frames; camera tracking needs at least 15.*Record at least a second"):
        run_stage(tmp_path, "slam")


def test_unreadable_video(tmp_path, one_thread):
    (tmp_path / "head.mp4").write_bytes(b"\x00\x01 this is no video " * 100)
    _take(tmp_path)
    with pytest.raises(InputError, match="head.mp4: this is not an MP4/MOV video"):
        run_stage(tmp_path, "slam")


def test_bad_intrinsics_in_take_and_on_the_command_line(tmp_path, one_thread):
    (tmp_path / "head.mp4").write_bytes(b"")
    (tmp_path / "take.json").write_text('{"version": 1, "video": "head.mp4", "camera_intrinsics": {"fx": 300, "fy": "wide"}}')
    with pytest.raises(InputError, match=r"take.json: 'camera_intrinsics.fy' is \"wide\"; expected a number"):
        run_stage(tmp_path, "slam")
    assert parse_intrinsics("300,301,320,180") == {"model": "pinhole", "fx": 300.0, "fy": 301.0, "cx": 320.0, "cy": 180.0,
                                                   "dist": []}
    assert parse_intrinsics("fisheye:290,290,320,180,0.05,0.07,-0.11,0.05")["dist"] == [0.05, 0.07, -0.11, 0.05]
    with pytest.raises(InputError, match="has 3 numbers; the pinhole model takes 4"):
        parse_intrinsics("300,320,180")
    with pytest.raises(InputError, match="has 8 numbers; the opencv model takes 9.*fx,fy,cx,cy,k1,k2,p1,p2,k3"):
        parse_intrinsics("opencv:290,290,320,180,0.1,0,0,0")
    with pytest.raises(InputError, match="names the lens model 'wide'"):
        parse_intrinsics("wide:290,290,320,180")
    with pytest.raises(InputError, match="is not a lens"):
        parse_intrinsics("-290,290,320,180")


def test_a_signal_cancels_pycolmap_work_through_its_token():
    token = pycolmap.CancellationToken()

    def work(cancellation_token):
        while not cancellation_token.is_cancelled:
            time.sleep(0.01)
        return "stopped"

    def stop(signum, frame):
        raise SystemExit(128 + signum)

    previous = signal.signal(signal.SIGALRM, stop)
    try:
        signal.setitimer(signal.ITIMER_REAL, 0.2)
        with pytest.raises(SystemExit):
            run_cancellable(work, token)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    assert token.is_cancelled


def test_a_cancelled_token_stops_feature_extraction(tmp_path):
    import cv2

    (tmp_path / "images").mkdir()
    cv2.imwrite(str(tmp_path / "images" / "a.png"), np.random.default_rng(0).integers(0, 255, (90, 160), np.uint8))
    token = pycolmap.CancellationToken()
    token.cancel()
    with pytest.raises(Cancelled):
        run_cancellable(pycolmap.extract_features, token, tmp_path / "db.db", tmp_path / "images")


def test_command_line_reports_an_unreadable_video_as_one_line(tmp_path, capsys):
    from mee_addon.cli import main

    (tmp_path / "clip.mp4").write_text("not a video")
    status = main(["slam", "--video", str(tmp_path / "clip.mp4"), "--out", str(tmp_path / "out"), "--json",
                   "--threads", "1"])
    captured = capsys.readouterr()
    assert status == 2
    assert captured.err.strip().splitlines() == [f"error: {tmp_path / 'clip.mp4'}: this is not an MP4/MOV video. "
                                                 "Use the MP4 or MOV file as the camera wrote it, or convert the video to MP4"]
    assert '"error"' in captured.out.splitlines()[-1]
    assert not (tmp_path / "out" / "camera.npz").exists()
