"""Stabilised synthetic takes end to end: the telemetry GoPro would write, read back, and undone.

The twins share the short take's clip and seed (room, watches, clocks) and both carry the
IORI, CORI and GRAV a GoPro writes, besides the ACCL and GYRO every synthetic take has: one
filmed with HyperSmooth off, one from its smoothed virtual camera.
"""

import json
import shutil
import subprocess
import sys
from fractions import Fraction

import cv2
import numpy as np
import pytest
from conftest import ROOT

from mee_addon import rotations as rot
from mee_addon.artefacts import read_calibration, read_stage_record
from mee_addon.atomic import write_npz
from mee_addon.calibration import checks
from mee_addon.calibration.camera_alignment import level_with_gravity
from mee_addon.capture.frame_telemetry import telemetry_at_frames
from mee_addon.capture.gpmf import OPENCV_FROM_GOPRO, parse_klv, walk
from mee_addon.capture.video import inspect_video, iter_frames, probe_video, read_telemetry
from mee_addon.evaluation import evaluate_take
from mee_addon.similarity import Similarity
from mee_addon.stages import run_stage
from mee_addon.synth import gpmf_writer, stabilise
from mee_addon.synth.demo_clip import render_demo_clip
from mee_addon.synth.mp4_telemetry import add_telemetry
from mee_addon.synth.render import render_video
from mee_addon.synth.room import Room
from mee_addon.synth.session import synthesise


def _true_turn(R_wc: np.ndarray, R_wc_image: np.ndarray) -> np.ndarray:
    return np.swapaxes(R_wc, 1, 2) @ R_wc_image


@pytest.fixture(scope="module")
def stabilised_clip(tmp_path_factory):
    path = tmp_path_factory.mktemp("stab") / "clip.mp4"
    return path, render_demo_clip(path, 2.0, seed=4, stabilisation="hypersmooth")


def test_klv_items_read_back_as_written():
    q = rot.axis_angle_to_quat(np.array([[0.1, -0.2, 0.3], [0.0, 0.0, 0.0]]))
    stream = gpmf_writer.StreamData("IORI", "ImageOrientation", q)
    (payload,) = gpmf_writer.payloads([stream], [[2]])
    items = {item.key: item for item in walk(parse_klv(payload))}
    assert items["DVNM"].text() == "Camera" and items["STNM"].text() == "ImageOrientation"
    stored = items["IORI"].numbers() / gpmf_writer.UNIT_SCALE  # GoPro's order: w, x, y, z
    np.testing.assert_allclose(stored[:, [1, 2, 3, 0]], q, atol=1 / gpmf_writer.UNIT_SCALE)
    assert len(payload) % 4 == 0


def test_a_stabilised_clip_carries_the_telemetry_a_gopro_writes(stabilised_clip):
    path, clip = stabilised_clip
    info = probe_video(path)
    assert info.frames == 60 and info.stabilised is True
    assert {k: v["samples"] for k, v in info.telemetry.items()} == {"ACCL": 400, "GYRO": 400, "CORI": 60, "IORI": 60, "GRAV": 60}
    assert sum(1 for _ in iter_frames(path)) == 60  # the decoder still reads every frame
    report = inspect_video(path)
    assert report["stabilised"] is True and set(report["telemetry"]) == {"ACCL", "GYRO", "CORI", "IORI", "GRAV"}
    assert report["warnings"] == []  # IORI says how the picture turned
    assert report["stabilisation"]["image_turn_max_deg"] > 1.0
    frame = telemetry_at_frames(path, info.frames, info.fps)
    iori_cv = OPENCV_FROM_GOPRO @ rot.quat_to_matrix(frame.iori) @ OPENCV_FROM_GOPRO.T
    turn = _true_turn(clip.R_wc, clip.R_wc_image)
    assert np.degrees(rot.matrix_angle(iori_cv, turn)).max() < 0.02  # int16 storage
    down = np.einsum("tji,j->ti", clip.R_wc, [0.0, 0.0, -1.0])
    assert np.degrees(np.arccos(np.clip(np.sum(frame.grav @ OPENCV_FROM_GOPRO.T * down, axis=1), -1, 1))).max() < 0.02


def test_telemetry_on_gopro_timing_is_interpolated_onto_the_frames(tmp_path):
    """29.97 fps video, payloads lasting 1001 ms of 25 samples each: IORI turning at a steady rate."""
    fps = Fraction(30000, 1001)
    frames = 90
    video = tmp_path / "gopro.mp4"
    R = np.broadcast_to(np.eye(3), (frames, 3, 3))
    K = np.array([[60.0, 0, 32], [0, 60.0, 24], [0, 0, 1]])
    render_video(Room.generate(0, textured=False), K, R, np.zeros((frames, 3)) + [0, 0, 1.5], (64, 48), video, fps=float(fps))
    rate = np.radians(10.0)  # rad/s about one axis
    sample_times = np.arange(75) * 1.001 / 25  # where the reader puts 3 payloads of 25 samples
    iori = rot.axis_angle_to_quat(np.outer(rate * sample_times, [0.0, 0.0, 1.0]))
    chunks = gpmf_writer.payloads([gpmf_writer.StreamData("IORI", "ImageOrientation", iori)], [[25, 25, 25]])
    add_telemetry(video, chunks, [1001] * len(chunks))
    np.testing.assert_allclose(read_telemetry(video)["IORI"].time_s, sample_times, atol=1e-9)
    at = telemetry_at_frames(video, frames, float(fps))
    angle = np.linalg.norm(rot.quat_to_axis_angle(at.iori), axis=1)
    expected = rate * np.minimum(np.arange(frames) / float(fps), sample_times[-1])  # held after the last sample
    assert np.degrees(np.abs(angle - expected)).max() < 0.01
    assert at.cori is None and at.grav is None


@pytest.fixture(scope="module")
def twins(short_take, tmp_path_factory):
    """A take with HyperSmooth off and its stabilised twin, each through import, SLAM and calibration."""
    folder = tmp_path_factory.mktemp("twins")
    plain, stabilised = folder / "plain", folder / "stabilised"
    synthesise(short_take["dir"].parent / "short.bvh", plain, seed=3, stabilisation="hypersmooth-off")
    synthesise(short_take["dir"].parent / "short.bvh", stabilised, seed=3, stabilisation="hypersmooth")
    for take in (plain, stabilised):
        for stage in ("import", "slam", "calibrate"):
            run_stage(take, stage)
    uncorrected = folder / "uncorrected"  # the same solve, the image's orientation taken for the body's
    shutil.copytree(stabilised, uncorrected)
    with np.load(uncorrected / "camera.npz") as camera:
        arrays = dict(camera)
    write_npz(uncorrected / "camera.npz", **{**arrays, "R_wc": arrays["R_wc_image"]})
    run_stage(uncorrected, "calibrate")
    return {name: evaluate_take(folder / name) for name in ("plain", "stabilised", "uncorrected")} | {"dir": folder}


def _camera_rotation_errors_deg(take, key: str) -> np.ndarray:
    """The tracked camera's rotations ``key`` of camera.npz against the body's true ones, after the
    one rotation that best aligns them (the world alignment's share)."""
    from scipy.spatial.transform import Rotation

    with np.load(take / "camera.npz") as camera, np.load(take / "gt.npz") as truth:
        tracked = camera["status"] > 0
        R, R_true = camera[key][tracked], truth["camera_R_wc"][: len(camera["status"])][tracked]
    offset = Rotation.from_matrix(R_true @ np.swapaxes(R, 1, 2)).mean().as_matrix()
    return np.degrees(rot.matrix_angle(offset @ R, R_true))


def test_the_head_rotation_with_the_correction_matches_an_unstabilised_take(twins):
    plain, corrected, uncorrected = (twins[k]["head_rot_err_deg"] for k in ("plain", "stabilised", "uncorrected"))
    assert corrected < 1.0
    assert corrected < plain + 0.3  # as good as filmed unstabilised (0.36 against 0.98 measured)
    # What the correction is worth on this clip, in the tracked camera: the picture turned unlike the body.
    stabilised = twins["dir"] / "stabilised"
    body, picture = (np.percentile(_camera_rotation_errors_deg(stabilised, key), 90) for key in ("R_wc", "R_wc_image"))
    assert picture > body + 1.0  # the smoothed picture lags the turns: 2.25° against 0.34° measured
    # Calibration then turns the camera by its gyro (``camera_turns``), which puts the quick turns the
    # stabilisation took out back: the picture's rotations taken for the body's still give the head
    # within a degree, and as well as the corrected ones.
    assert uncorrected < 1.0 and uncorrected < corrected + 0.3
    record = json.loads((twins["dir"] / "uncorrected" / "calibration.json").read_text())["camera"]["gyro_turns"]
    assert record["used"] is True and record["moved_deg"]["max"] > 5.0  # 9.7° in the quickest turn


def test_the_slam_stage_records_how_the_convention_was_checked(twins):
    record = read_stage_record(twins["dir"] / "stabilised", "slam").summary["stabilisation"]
    assert record["stabilised"] is True and record["corrected"] is True
    check = record["checked_against_pixels"]
    assert record["convention"] == check["convention"] == stabilise.CONVENTION
    assert check["decisive"] and check["axes_opencv_from_quaternion"] == OPENCV_FROM_GOPRO.astype(int).tolist()
    assert check["angle_error_deg"]["cori alone"] > check["angle_error_deg"][check["convention"]]
    assert "warning" not in record
    plain = read_stage_record(twins["dir"] / "plain", "slam").summary["stabilisation"]
    assert plain["stabilised"] is False and plain["corrected"] is False and plain["iori_max_deg"] < 0.01
    assert plain["reason"] == "IORI stays at identity: the picture was not turned"
    # Nothing to undo, but the axes are still read off the pixels (from CORI) for GRAV.
    assert plain["checked_against_pixels"]["axes_opencv_from_quaternion"] == OPENCV_FROM_GOPRO.astype(int).tolist()
    assert plain["checked_against_pixels"]["axes_decisive"]


def test_grav_levels_and_confirms_the_aligned_vertical(twins):
    calibration = json.loads((twins["dir"] / "stabilised" / "calibration.json").read_text())
    vertical = calibration["camera"]["vertical_vs_grav"]
    # Levelled, so GRAV agrees to within the frames' own orientation noise (0.46 degrees measured).
    assert vertical["median_deg"] < 1.0 and vertical["grav_points"] == "down"
    levelled = vertical["levelled_by_grav"]
    # What the four marks alone left: 4.1 degrees in the room textured like a real one.
    assert levelled["applied"] and 0.0 < levelled["tilt_deg"] < 6.0
    assert not [f for f in calibration["findings"] if f["code"] == "vertical_disagrees_with_grav"]
    axes = calibration["grav_axes"]  # read off the camera's ACCL at rest, not assumed
    assert axes["axis_resolved"]["y"] and axes["axis_resolved"]["z"]  # the head hardly rolls: x may stay unresolved
    truth = (-OPENCV_FROM_GOPRO).astype(int).tolist()
    for row, axis in enumerate("xyz"):  # each OpenCV axis the data resolves is GRAV's true one
        assert axes["opencv_up_from_grav"][row] == truth[row] or not axes["axis_resolved"][axis], axis
    assert axes["error_deg"] < 1.0  # 0.65 measured: the hand holding the camera still is not quite at rest
    assert vertical["grav_axes_from"] == "ACCL at rest"
    assert json.loads((twins["dir"] / "plain" / "calibration.json").read_text())["camera"]["vertical_vs_grav"]["median_deg"] < 1.0


def test_a_take_without_orientation_telemetry_is_not_levelled(short_take, tmp_path):
    """The short take films as a HERO5 does: ACCL and GYRO, no CORI, IORI or GRAV."""
    take = tmp_path / "take"
    shutil.copytree(short_take["dir"], take)
    assert set(probe_video(take / "head.mp4").telemetry) == {"ACCL", "GYRO"}
    for stage in ("import", "slam", "calibrate"):
        run_stage(take, stage)
    calibration = json.loads((take / "calibration.json").read_text())
    assert "vertical_vs_grav" not in calibration["camera"] and calibration["grav_axes"] is None
    record = read_stage_record(take, "slam").summary["stabilisation"]
    assert record == {"stabilised": None, "corrected": False, "reason": "the video has no IORI"}


def test_levelling_turns_only_the_tilt_about_the_marks():
    rng = np.random.default_rng(3)
    R_slam = rot.quat_to_matrix(rot.axis_angle_to_quat(rng.normal(scale=0.3, size=(40, 3))))
    truth = Similarity(2.0, rot.axis_rotation_matrix("Z", 0.8), np.array([0.1, 0.2, 0.7]))
    grav = np.einsum("tji,j->ti", truth.rotations(R_slam), [0.0, 0.0, -1.0])  # what the camera's sensor reads
    tilted = Similarity(truth.scale, rot.axis_rotation_matrix("X", np.radians(1.5)) @ truth.R, truth.t)
    pivot = np.array([0.0, 0.0, 0.75])
    levelled, tilt = level_with_gravity(tilted, R_slam, grav, pivot)
    assert tilt == pytest.approx(1.5, abs=1e-6)
    down = np.einsum("tij,tj->ti", levelled.rotations(R_slam), grav)
    assert np.degrees(np.arccos(np.clip(-down[:, 2], -1, 1))).max() < 1e-4
    heading = rot.matrix_to_euler(levelled.R, "ZYX")[0]
    assert heading == pytest.approx(0.8, abs=0.02)  # gravity leaves the heading alone
    far_off, tilt = level_with_gravity(Similarity(1.0, rot.axis_rotation_matrix("X", np.radians(15.0)), np.zeros(3)),
                                       R_slam, grav, pivot)
    assert tilt > 10.0 and np.allclose(far_off.R, rot.axis_rotation_matrix("X", np.radians(15.0)))


def test_a_tilted_alignment_is_reported_in_degrees():
    rng = np.random.default_rng(2)
    R_wc = rot.quat_to_matrix(rot.axis_angle_to_quat(rng.normal(scale=0.3, size=(50, 3))))
    tilt = rot.axis_rotation_matrix("X", np.radians(4.0))
    grav = np.einsum("tji,j->ti", tilt @ R_wc, [0.0, 0.0, -1.0])
    summary, findings = checks.vertical_against_gravity(R_wc, grav, np.ones(50, bool))
    assert summary["median_deg"] == pytest.approx(4.0, abs=0.01)
    assert [f.code for f in findings] == ["vertical_disagrees_with_grav"] and "4.0 degrees" in findings[0].message


def _known_icons(bpy) -> set[str]:
    return {item.identifier for item in bpy.types.UILayout.bl_rna.functions["label"].parameters["icon"].enum_items}


def test_the_panel_says_what_was_undone_and_what_gravity_found(twins, extension):
    import bpy

    panel = extension.panels.take_panel
    stabilised, plain = twins["dir"] / "stabilised", twins["dir"] / "plain"
    lines = panel.stabilisation_lines(stabilised) + panel.calibration_lines(read_calibration(stabilised))
    texts = [text for text, _ in lines]
    assert any(t.startswith("Stabilisation undone with the camera's IORI (up to ") for t in texts)
    assert any(t.startswith("Camera gravity sensor: levelled by it (") for t in texts)
    assert {icon for _, icon in lines} <= _known_icons(bpy)
    assert panel.stabilisation_lines(plain) == []  # nothing undone, nothing to warn about


def _unrecorded_clip(path) -> None:
    """Two seconds from a camera that stabilised the picture and wrote no IORI."""
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 30.0, (64, 48))
    for n in range(60):
        writer.write(np.full((48, 64, 3), 60 + n, np.uint8))
    writer.release()
    still = np.broadcast_to(np.eye(3), (60, 3, 3)).copy()
    stabilise.write_telemetry(path, "unrecorded", still, still.copy(), 30.0)


def test_a_stabilised_video_without_iori_warns_in_inspect_the_import_and_the_panel(short_take, tmp_path, extension):
    take = tmp_path / "take"
    shutil.copytree(short_take["dir"], take)
    video = take / "head.mp4"
    video.unlink()
    _unrecorded_clip(video)
    info = probe_video(video)
    assert info.stabilised is True and "IORI" not in info.telemetry
    inspected = subprocess.run([sys.executable, "-m", "mee_addon", "inspect", str(video), "--json"],
                               cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert inspected.returncode == 0, inspected.stderr
    (warning,) = json.loads(inspected.stdout.strip().splitlines()[-1])["warnings"]
    assert warning.startswith("the camera stabilised this video but recorded no IORI")
    assert "stabilisation (HyperSmooth) off" in warning
    done = subprocess.run([sys.executable, "-m", "mee_addon", "run", str(take), "--stage", "import", "--progress", "none"],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert f"warning (import): {warning}" in done.stderr
    imported = json.loads((take / "import.json").read_text())
    assert imported["video"]["stabilised"] is True and imported["video"]["warnings"] == [warning]
    import bpy

    shown = extension.panels.take_panel.summary_lines(take)
    assert shown[0][0].startswith("Video: ") and shown[1] == (warning, "ERROR")
    assert {icon for _, icon in shown} <= _known_icons(bpy)
