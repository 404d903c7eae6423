"""The calibrate stage on a synthetic take, step by step, against the answers the take was made with."""

from __future__ import annotations

import dataclasses
import json
import shutil
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mee_addon.calibration import camera_alignment as align
from mee_addon.calibration.segment_ranges import Segment, parse_override
from mee_addon.calibration.simulated_slam import POSITION_NOISE_M, write_camera_from_ground_truth
from mee_addon.calibration.time_sync import imu_swing_tops, peak_times, refine_offset
from mee_addon.capture.imu_stream import ImuStream
from mee_addon.errors import InputError
from mee_addon.evaluation import evaluate_take
from mee_addon.keypoints.head_view import read_head_view
from mee_addon.lens import Lens
from mee_addon.protocol import BOARD, SWINGS
from mee_addon.rotations import matrix_angle
from mee_addon.similarity import Similarity
from mee_addon.stages import run_stage
from mee_addon.synth import protocol as performed
from mee_addon.synth.rig import camera_in_head_rotation

CALIBRATED_KEYS = {"time_s", "wrist_rot", "wrist_acc", "wrist_acc_measured", "head_rot", "head_pos", "performance_start"}


def copy_take(source: Path, target: Path) -> Path:
    """A take to change freely; the video is linked, not copied, as no test edits it."""
    target.mkdir(parents=True)
    for path in source.iterdir():
        if path.suffix == ".mp4":
            (target / path.name).symlink_to(path)
        else:
            shutil.copy(path, target / path.name)
    return target


def degrees(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(matrix_angle(np.asarray(a), np.asarray(b))))


@pytest.fixture(scope="module")
def take(short_take, tmp_path_factory):
    folder = copy_take(short_take["dir"], tmp_path_factory.mktemp("calibration") / "take")
    run_stage(folder, "import")
    run_stage(folder, "calibrate")
    without_camera = {
        "json": json.loads((folder / "calibration.json").read_text()),
        "keys": set(np.load(folder / "calibrated.npz").files),
        "metrics": evaluate_take(folder),
    }
    truth = write_camera_from_ground_truth(folder, seed=5)
    run_stage(folder, "calibrate")
    with np.load(folder / "calibrated.npz") as data:
        calibrated = dict(data)
    return {"dir": folder, "gt": short_take["gt"], "json": json.loads((folder / "calibration.json").read_text()),
            "npz": calibrated, "slam_truth": truth, "without_camera": without_camera}


def test_segments_are_found_where_the_protocol_put_them(take):
    found = {name: Segment(s["start_s"], s["end_s"], s["confidence"], s["source"]) for name, s in take["json"]["segments"].items()}
    assert set(found) == {"board", "tpose", "mark_1", "mark_2", "mark_3", "mark_4", "still", "swing"}
    assert all(s.source == "detected" and 0.5 < s.confidence <= 1.0 for s in found.values())
    truth = performed.SEGMENTS
    # The watches lie on the board from their first samples (up to 0.8 s in) until the strap-on.
    assert 0.0 <= found["board"].start < 1.0 and 2.8 < found["board"].end <= truth["strap_on"][0]
    assert truth["tpose"][0] - 0.1 < found["tpose"].start and found["tpose"].end < truth["tpose"][1] + 0.1
    assert found["tpose"].duration > 2.0
    for n in range(1, 5):
        start, end = truth[f"mark_{n}"]
        assert abs(found[f"mark_{n}"].start - start) < 0.15 and abs(found[f"mark_{n}"].end - end) < 0.15
    assert truth["still"][0] <= found["still"].start < truth["still"][0] + 1.0 and found["still"].end <= truth["still"][1]
    assert abs(found["swing"].start - truth["swing"][0]) < 0.05 and abs(found["swing"].end - truth["swing"][1]) < 0.05


def test_performance_start_is_detected_from_the_swings(take):
    assert take["json"]["performance_start"] == int(take["gt"]["performance_start"])
    assert int(take["npz"]["performance_start"]) == int(take["gt"]["performance_start"])


def test_reference_frames_and_mountings_are_recovered(take):
    for side in ("left", "right"):
        watch = take["json"]["watches"][side]
        assert degrees(watch["R_r_g"], take["gt"][f"{side}_R_ref_world"]) < 0.5
        assert degrees(np.array(watch["R_S_j"]).T, take["gt"][f"{side}_R_wrist_device"]) < 1.5


def test_clocks_are_synchronised_to_a_fraction_of_a_frame(take):
    for side in ("left", "right"):
        sync = take["json"]["watches"][side]["sync"]
        true_offset = float(take["gt"][f"{side}_motion_clock_at_video_zero"])
        assert abs(sync["coarse_offset_s"] - true_offset) > 0.1  # the wall clocks alone are frames off
        assert abs(sync["offset_s"] - true_offset) < 0.010
        assert sync["swings_matched"] == SWINGS and sync["residual_ms"] < 10.0
        # Both methods are reported (the synthetic camera writes GYRO), and the clock is the one named.
        assert abs(sync["swing_offset_s"] - true_offset) < 0.010 and "gyro_peak_correlation" in sync
        assert sync["offset_s"] == sync["gyro_offset_s" if sync["method"] == "gyro" else "swing_offset_s"]
    left = take["json"]["watches"]["left"]["sync"]
    assert left["method"] == "swing" and not left["gyro_carried_camera"]  # the left hand carries nothing


def test_calibrated_arrays_have_the_agreed_keys_and_shapes(take):
    npz, frames = take["npz"], len(take["gt"]["time_s"])
    assert set(npz) == CALIBRATED_KEYS
    assert npz["time_s"].shape == (frames,) and np.allclose(npz["time_s"], take["gt"]["time_s"])
    assert npz["wrist_rot"].shape == (frames, 2, 3, 3) and npz["wrist_acc"].shape == (frames, 2, 3)
    assert npz["head_rot"].shape == (frames, 3, 3) and npz["head_pos"].shape == (frames, 3)
    assert np.allclose(npz["wrist_rot"] @ np.swapaxes(npz["wrist_rot"], -1, -2), np.eye(3), atol=1e-9)


def test_world_accelerations_brake_downwards_at_the_swing_tops(take):
    tops = np.round(np.array(take["json"]["watches"]["left"]["sync"]["video_tops_s"]) * performed.FPS).astype(int)
    still = slice(int(27 * performed.FPS), int(33 * performed.FPS))
    acc = take["npz"]["wrist_acc"]
    assert np.all(acc[tops, :, 2] < -1.5)  # both wrists, every swing
    assert np.abs(acc[still]).max() < 0.3


def test_camera_alignment_recovers_the_slam_frame_and_the_head(take):
    camera, truth = take["json"]["camera"], take["slam_truth"]
    fit = camera["world_from_slam"]
    assert abs(fit["scale"] / truth.scale - 1) < 0.01
    assert degrees(fit["R"], truth.R) < 0.3
    assert np.linalg.norm(np.array(fit["t"]) - truth.t) < 0.02
    assert camera["placement_order"] == [1, 2, 3, 4] and max(camera["placement_errors_cm"]) < 2.0
    assert degrees(camera["T_head_cam"]["R"], camera_in_head_rotation()) < 0.5
    assert camera["h0_m"] == BOARD.height_m


def test_evaluation_meets_the_issue_targets(take):
    metrics = evaluate_take(take["dir"])
    assert metrics["wrist_rot_err_deg"] < 2.0
    assert metrics["sync_err_ms"] < 10.0
    assert metrics["head_rot_err_deg"] < 1.0 and metrics["head_pos_err_cm"] < 2.0


def test_without_a_camera_track_the_head_is_left_out_and_said_so(take):
    plain = take["without_camera"]
    assert plain["keys"] == CALIBRATED_KEYS - {"head_rot", "head_pos"}
    assert "camera.npz" in plain["json"]["camera"]["skipped"]
    assert "wrist_rot_err_deg" in plain["metrics"] and "head_pos_err_cm" not in plain["metrics"]


def test_plots_are_written_into_the_take(take):
    for name in take["json"]["plots"]:
        data = (take["dir"] / name).read_bytes()
        assert data.startswith(b"\x89PNG") and len(data) > 20_000


def test_no_metrics_before_the_stage_has_run(short_take):
    assert "wrist_rot_err_deg" not in evaluate_take(short_take["dir"])


def test_robust_fit_ignores_frames_where_slam_jumped():
    rng = np.random.default_rng(0)
    targets = align.mark_targets(BOARD.camera_marks_m, 0.75, 0.03)
    truth = Similarity(2.0, Rotation.from_rotvec([0.3, -1.0, 2.0]).as_matrix(), np.array([1.0, -2.0, 0.5]))
    R_slam = truth.R.T @ camera_in_head_rotation(0.0)
    places = []
    for target in targets:
        slam = (target + rng.normal(0, 0.003, (60, 3)) - truth.t) @ truth.R / truth.scale
        slam[:12] += 0.1  # a fifth of the frames 10 SLAM units away
        places.append(align.Placement(slam, np.broadcast_to(R_slam, (60, 3, 3))))
    fit, errors = align.fit_similarity(places, targets)
    start = align.closed_form(np.array([p.p_wc.mean(0) for p in places]), targets)
    assert np.abs(fit.points(places[0].p_wc[20:]) - targets[0]).mean() < 0.005 and errors.max() < 0.01
    assert np.abs(start.points(places[0].p_wc[20:]) - targets[0]).mean() > 0.01  # the closed form is pulled


def flat_topped_peaks(times: np.ndarray, tops: np.ndarray) -> np.ndarray:
    """Peaks with flat tops, as a wrist's braking over the top of a swing."""
    return sum(np.exp(-(((times - t) / 0.25) ** 4)) for t in tops)


def test_swing_peaks_are_located_between_samples_despite_a_stray_spike():
    times = np.sort(np.random.default_rng(1).uniform(0, 6, 180))
    tops = np.array([1.234, 2.834, 4.434])
    values = flat_topped_peaks(times, tops) + 4.0 * np.exp(-(((times - 5.6) / 0.1) ** 2))
    found = peak_times(times, values, 0.0, 6.0, expected=3)
    assert len(found) == 4 and np.abs(found[:3] - tops).max() < 0.004


def test_watch_tops_are_paired_with_the_video_and_give_the_offset():
    times = np.arange(0, 8, 1 / 30) + np.random.default_rng(2).normal(0, 0.003, 240)
    video_tops = np.array([1.5, 3.1, 4.7])
    clock = 5000.0 + 0.3  # the watch clock at video 0; the wall clocks said 5000.0
    accel = np.zeros((len(times), 3))
    accel[:, 2] = -3.0 * flat_topped_peaks(times, video_tops) + 12.0 * np.exp(-(((times - 5.6) / 0.1) ** 2))
    stream = ImuStream(times + clock, datetime(2026, 5, 1, tzinfo=UTC), np.tile([0.0, 0, 0, 1], (len(times), 1)), accel,
                       np.tile([0.0, 0, -1], (len(times), 1)), np.zeros((len(times), 3)))
    tops = imu_swing_tops(stream, 5000.0, video_tops)
    sync = refine_offset(5000.0, tops, video_tops)
    assert abs(sync.offset_s - clock) < 0.004 and sync.residual_s < 0.004 and len(sync.video_tops_s) == 3
    still = dataclasses.replace(stream, accel_ms2=np.zeros_like(accel))
    assert refine_offset(5000.0, imu_swing_tops(still, 5000.0, video_tops), video_tops) is None


@pytest.mark.parametrize(("text", "says"), [("elbow=1:2", "Use one of"), ("tpose=6", "NAME=START:END"), ("tpose=9:6", "START < END")])
def test_bad_segment_overrides_say_how_to_write_them(text, says):
    with pytest.raises(InputError, match=says):
        parse_override(text)


def test_only_the_slam_model_holding_the_placements_is_aligned():
    n = 100
    times = np.arange(n) / 30.0
    model = np.where(times < 2.0, 0, 1).astype(np.int16)
    model[:5] = -1
    track = align.CameraTrack(times, np.broadcast_to(np.eye(3), (n, 3, 3)), np.zeros((n, 3)),
                              np.where(model >= 0, 2, 0).astype(np.int8), np.eye(3), model)
    marks = [Segment(2.2, 2.6, 1.0), Segment(2.8, 3.2, 1.0), Segment(0.5, 0.9, 1.0)]
    assert align.placement_model(track, marks) == 1
    kept = track.only_model(1)
    assert np.array_equal(kept.tracked, model == 1)


def test_a_slam_model_that_restarted_mid_walk_joins_the_aligned_one(take, tmp_path):
    """Tracking lost for 0.2 s mid-walk and restarted in coordinates of its own: the head walks
    on where it went instead of holding its last pose."""
    folder = copy_take(take["dir"], tmp_path / "take")
    with np.load(folder / "camera.npz") as camera:
        arrays = dict(camera)
    start = float(take["npz"]["time_s"][int(take["npz"]["performance_start"])])
    t = arrays["time_s"]
    lost, restarted = (t > start + 0.9) & (t < start + 1.1), t >= start + 1.1
    turn = Rotation.from_euler("zyx", [50, 5, -3], degrees=True).as_matrix()
    arrays["status"] = np.where(lost, 0, arrays["status"]).astype(np.int8)
    arrays["segment"] = np.where(lost, -1, np.where(restarted, 1, 0)).astype(np.int16)
    arrays["p_wc"] = np.where(restarted[:, None], 1.7 * arrays["p_wc"] @ turn.T + [3.0, -1.0, 2.0], arrays["p_wc"])
    arrays["R_wc"] = np.where(restarted[:, None, None], turn @ arrays["R_wc"], arrays["R_wc"])
    arrays["lens_json"] = json.dumps(Lens.pinhole_from_fov(640, 360, 90.0).to_json())  # for the head view below
    np.savez(folder / "camera.npz", **arrays)
    run_stage(folder, "calibrate")
    calibration = json.loads((folder / "calibration.json").read_text())
    [joined] = calibration["camera"]["other_models"]
    assert joined["joined"] and joined["model"] == 1 and 0.1 < joined["gap_s"] < 0.3
    assert "camera_track_joined" in [f["code"] for f in calibration["findings"]]
    with np.load(folder / "calibrated.npz") as data:
        head_pos, head_rot = data["head_pos"], data["head_rot"]
    after = take["npz"]["time_s"] >= start + 1.1
    assert after.sum() >= 20
    unsplit_pos, unsplit_rot = take["npz"]["head_pos"][after], take["npz"]["head_rot"][after]
    walked = np.linalg.norm(unsplit_pos[-1] - unsplit_pos[0])
    assert walked > 0.3  # holding the last pose would be this far off at the end
    assert np.linalg.norm(head_pos[after] - unsplit_pos, axis=1).max() < 0.1 * walked + 0.03
    assert np.degrees(matrix_angle(head_rot[after], unsplit_rot)).max() < 1.0
    # Keypoints are seen from the joined frames too, from where the head walked.
    view = read_head_view(folder)
    assert view.seen[restarted].all() and not view.seen[lost].any()
    camera_after = np.interp(take["npz"]["time_s"][after], t, np.arange(len(t))).round().astype(int)
    head_to_camera = view.p_wc[camera_after] - head_pos[after]
    assert np.linalg.norm(head_to_camera, axis=1).max() < 0.3  # the camera rides on that head


def test_the_head_goes_on_where_tracking_ended_before_the_video(take, tmp_path):
    folder = copy_take(take["dir"], tmp_path / "take")
    with np.load(folder / "camera.npz") as camera:
        arrays = dict(camera)
    end = float(take["npz"]["time_s"][int(take["npz"]["performance_start"])]) + 1.2
    arrays["status"] = np.where(arrays["time_s"] > end, 0, arrays["status"]).astype(np.int8)
    np.savez(folder / "camera.npz", **arrays)
    run_stage(folder, "calibrate")
    calibration = json.loads((folder / "calibration.json").read_text())
    carried = calibration["camera"]["lost_end_carried"]
    assert carried["from_s"] > end and "camera_track_ended" in [f["code"] for f in calibration["findings"]]
    with np.load(folder / "calibrated.npz") as data:
        head_pos = data["head_pos"]
    lost = take["npz"]["time_s"] > end
    truth = take["npz"]["head_pos"][lost]
    held = np.linalg.norm(truth - take["npz"]["head_pos"][~lost][-1], axis=1).max()
    assert held > 0.5 and np.linalg.norm(head_pos[lost] - truth, axis=1).max() < 0.3 * held


def test_the_camera_s_accelerometer_takes_tracking_s_frame_to_frame_noise_out_of_the_head(take):
    """Tracking here errs by white noise in every frame; the GoPro's ACCL knows the motion from
    frame to frame, so the head calibration gives moves much as the true head does."""
    assert take["json"]["camera"]["accelerometer"]["used"]
    gt, head = take["gt"], take["npz"]["head_pos"]
    velocity_error = np.linalg.norm(np.diff(head - gt["head_pos"], axis=0), axis=-1).mean() * float(gt["fps"])
    noise = np.sqrt(2.0) * POSITION_NOISE_M * float(gt["fps"])  # what the noise alone gives a frame's velocity, roughly
    assert velocity_error < 0.3 * noise, (velocity_error, noise)


def _watch_rows(path: Path) -> tuple[str, list[str], list[list[str]]]:
    lines = path.read_text().splitlines()
    separator = ";" if lines[0].count(";") > lines[0].count(",") else ","
    return separator, lines[0].split(separator), [line.split(separator) for line in lines[1:]]


def test_a_watch_s_bluetooth_dropouts_are_marked_unmeasured_and_nothing_else(take, tmp_path):
    """The left watch loses 0.4 s of samples mid-walk; the right one's app repeats its last sample
    over 0.4 s. Their frames must not be fitted as measured (the wrists' paths would follow an
    acceleration no watch saw); every other frame of the performance still is."""
    # Untouched, only the frames past the end of a recording and those whose filter reaches there are unmeasured.
    before = take["npz"]["wrist_acc_measured"]
    for k, side in enumerate(("left", "right")):
        assert take["json"]["watches"][side]["held_frames"] <= (~before[:, k]).sum() <= take["json"]["watches"][side]["held_frames"] + 4
    folder = copy_take(take["dir"], tmp_path / "take")
    times = take["npz"]["time_s"]
    start = float(times[int(take["npz"]["performance_start"])]) + 0.6
    lost = (start, start + 0.4)
    for side in ("left", "right"):
        separator, header, rows = _watch_rows(folder / f"watch_{side}.csv")
        clock = header.index("motionTimestamp_sinceReboot(s)")
        offset = take["json"]["watches"][side]["sync"]["offset_s"]
        inside = [k for k, row in enumerate(rows) if lost[0] < float(row[clock]) - offset < lost[1]]
        assert len(inside) >= 10
        if side == "left":
            rows = [row for k, row in enumerate(rows) if k not in inside]
        else:
            values = [k for k, name in enumerate(header) if name.startswith("motion") and k != clock]
            for k in inside:
                rows[k] = [rows[inside[0] - 1][c] if c in values else cell for c, cell in enumerate(rows[k])]
        (folder / f"watch_{side}.csv").write_text("\n".join(separator.join(row) for row in [header, *rows]) + "\n")
    run_stage(folder, "import")
    run_stage(folder, "calibrate")
    with np.load(folder / "calibrated.npz") as data:
        measured = data["wrist_acc_measured"]
    performance = times >= times[int(take["npz"]["performance_start"])]
    dropped = (times > lost[0] + 0.05) & (times < lost[1] - 0.05)
    near = (times > lost[0] - 0.3) & (times < lost[1] + 0.3)
    assert not measured[dropped].any()
    assert np.array_equal(measured[performance & ~near], before[performance & ~near])
    calibration = json.loads((folder / "calibration.json").read_text())
    assert all(10 <= calibration["watches"][side]["unmeasured_frames"] - (~before[:, k]).sum() <= 30
               for k, side in enumerate(("left", "right")))
    # The animator is told where, once per watch; the untouched take's recording ends are no finding.
    missing = [f["message"] for f in calibration["findings"] if f["code"] == "watch_samples_missing"]
    assert len(missing) == 2 and all(f"{lost[0]:.1f}" in m or f"{lost[0] - 0.1:.1f}" in m for m in missing), missing
    assert "watch_samples_missing" not in [f["code"] for f in take["json"]["findings"]]
