"""A hand over the lens: the lost frames are reported and the trajectory goes on after them."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from mee_addon.stages import run_stage
from mee_addon.stages import slam as slam_stage
from mee_addon.synth.demo_clip import render_demo_clip
from mee_addon.take import write_take
from mee_addon.tracking.accuracy import slam_metrics
from mee_addon.tracking.trajectory import LOST, SOLVED

COVERED = range(45, 69)  # 0.8 s of black frames


def _cover(src, dst) -> None:
    capture = cv2.VideoCapture(str(src))
    writer = cv2.VideoWriter(str(dst), cv2.VideoWriter_fourcc(*"mp4v"), 30.0, (640, 360))
    index = 0
    while True:
        ok, image = capture.read()
        if not ok:
            break
        writer.write(np.zeros_like(image) + 12 if index in COVERED else image)
        index += 1
    writer.release()
    capture.release()


def test_covered_lens_is_a_lost_span_and_tracking_resumes(tmp_path, monkeypatch):
    truth = render_demo_clip(tmp_path / "clean.mp4", 4.0, seed=5)
    _cover(tmp_path / "clean.mp4", tmp_path / "head.mp4")
    write_take(tmp_path, {"video": "head.mp4"})
    monkeypatch.setattr(slam_stage, "OPTIONS", dataclasses.replace(slam_stage.OPTIONS, threads=1))
    summary = run_stage(tmp_path, "slam")
    with np.load(tmp_path / "camera.npz") as data:
        camera = dict(data)
    assert summary["blank_frames"] >= 10
    assert len(summary["segments"]) == 1  # the map continues across the gap: one set of coordinates
    (first, last), = summary["lost_spans"]
    assert COVERED.start - 2 <= first <= COVERED.start + 2 and COVERED.stop - 3 <= last <= COVERED.stop + 2
    after = np.arange(len(camera["status"])) > COVERED.stop + 3
    assert np.all(camera["status"][after] == SOLVED)
    assert np.all(camera["status"][list(COVERED)[3:-3]] == LOST)
    metrics = slam_metrics(camera, truth.R_wc, truth.p_wc, performance_start=COVERED.stop + 3)
    assert metrics["slam_perf_rot_err_deg"] < 1.0 and metrics["slam_perf_pos_err_cm"] < 2.0
