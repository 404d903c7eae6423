"""Intrinsics the user knows (take.json's camera_intrinsics) are used as given, not re-estimated,
and recorded as the lens's source; the lens travels on in camera.npz."""

from __future__ import annotations

import dataclasses
import json

import numpy as np

from mee_addon.lens import Lens
from mee_addon.stages import run_stage
from mee_addon.stages import slam as slam_stage
from mee_addon.synth.demo_clip import render_demo_clip
from mee_addon.take import write_take
from mee_addon.tracking.accuracy import slam_metrics


def test_known_intrinsics_are_kept(tmp_path, monkeypatch):
    truth = render_demo_clip(tmp_path / "head.mp4", 2.5, seed=7, skip_s=1.0)
    K = truth.K
    write_take(tmp_path, {"video": "head.mp4",
                          "camera_intrinsics": {"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2]}})
    monkeypatch.setattr(slam_stage, "OPTIONS", dataclasses.replace(slam_stage.OPTIONS, threads=1))
    summary = run_stage(tmp_path, "slam")
    assert summary["camera"]["model"] == "PINHOLE" and summary["camera"]["estimated"] is False
    assert summary["lens"]["source"] == "given" and summary["lens"]["fixed"] is True
    assert summary["lens"]["fx"] == round(K[0, 0], 3) and summary["lens"]["dist"] == []
    with np.load(tmp_path / "camera.npz") as data:
        camera = dict(data)
    assert np.allclose(camera["K"], K)
    assert Lens.from_json(json.loads(str(camera["lens_json"]))) == Lens("pinhole", 640, 360, K[0, 0], K[1, 1], K[0, 2], K[1, 2])
    metrics = slam_metrics(camera, truth.R_wc, truth.p_wc, performance_start=0)
    assert metrics["slam_registered_fraction"] == 1.0
    assert metrics["slam_rot_err_deg"] < 1.0 and metrics["slam_pos_err_cm"] < 1.5  # 0.83 degrees measured
