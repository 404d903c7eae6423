"""A synthetic capture session: protocol, watch CSVs, head video and ground truth agree."""

import json

import cv2
import numpy as np
import pytest
from conftest import CLIP_SECONDS, DEMO_BVH

from mee_addon import rotations as rot
from mee_addon.capture.video import probe_video
from mee_addon.capture.watch_csv import read_watch_csv
from mee_addon.errors import InputError
from mee_addon.lens import Lens
from mee_addon.motion import Motion
from mee_addon.protocol import SWINGS
from mee_addon.skeleton import Skeleton
from mee_addon.synth import performer
from mee_addon.synth import protocol as proto
from mee_addon.synth.render import render_frame
from mee_addon.synth.room import Room
from mee_addon.synth.session import scene_from_ground_truth, synthesise


@pytest.fixture(scope="module")
def take(short_take):
    return short_take


def _truth_motion(gt) -> Motion:
    skel = Skeleton(tuple(str(n) for n in gt["names"]), tuple(int(p) for p in gt["parents"]), gt["offsets"])
    return Motion(skel, float(gt["fps"]), gt["root_translation"], gt["local_rotations"])


def test_take_folder_names_its_files(take):
    meta = json.loads((take["dir"] / "take.json").read_text())
    assert {meta["watch_left"], meta["watch_right"], meta["video"], meta["ground_truth"]} <= {p.name for p in take["dir"].iterdir()}
    assert meta["frames"] == take["summary"]["frames"]
    assert take["summary"]["duration_s"] == pytest.approx(proto.PERFORMANCE_START_S + CLIP_SECONDS, abs=0.1)


def test_lens_is_ground_truth_only(take):
    """A user's take does not say its lens, so a synthetic one names it only as ground truth."""
    meta = json.loads((take["dir"] / "take.json").read_text())
    gt = take["gt"]
    assert "camera_intrinsics" not in meta and meta["scene"] == "room"
    lens = Lens.from_json(json.loads(str(gt["lens_json"])))
    assert meta["ground_truth_lens"] == {"preset": "pinhole", **lens.to_json()}
    assert (lens.width, lens.height) == tuple(gt["image_size"]) and np.allclose(lens.K, gt["K"])


@pytest.mark.parametrize("option", [{"scene": "moon"}, {"lens": "fish"}])
def test_unknown_scene_or_lens_is_refused(tmp_path, option):
    with pytest.raises(InputError, match="is not one of"):
        synthesise(DEMO_BVH, tmp_path / "take", **option)
    assert list(tmp_path.iterdir()) == []


def test_right_wrist_carries_the_camera_to_the_marks(take):
    """The hand that wears the right watch takes the camera off the head, lays it on each mark
    and brings it back: wrist and camera keep their distance all the while."""
    gt = take["gt"]
    wrist = gt["joint_positions"][:, list(gt["names"]).index("right_wrist")]
    gap = np.linalg.norm(wrist - gt["camera_p_wc"], axis=1)
    held = (gt["time_s"] >= proto.SEGMENTS["camera_to_board"][0]) & (gt["time_s"] < proto.SEGMENTS["camera_to_head"][1])
    assert np.ptp(gap[held]) < 1e-6
    assert np.ptp(gap[~held]) > 0.3  # on the head, the camera goes its own way
    for k, name in enumerate(("mark_1", "mark_2", "mark_3", "mark_4")):
        on_mark = (gt["time_s"] >= proto.SEGMENTS[name][0]) & (gt["time_s"] < proto.SEGMENTS[name][1])
        assert np.abs(gt["camera_p_wc"][on_mark] - gt["mark_p_wc"][k]).max() < 1e-9


@pytest.mark.parametrize("side", ["left", "right"])
def test_watch_csv_parses_and_gives_back_the_true_wrist_rotation(take, side):
    gt = take["gt"]
    stream = read_watch_csv(take["dir"] / f"watch_{side}.csv", min_duration_s=25.0)
    assert 29.0 < stream.rate_hz < 31.0
    assert any("repeating" in w for w in stream.warnings)  # the duplicated rows real files have
    video_t = stream.time_s - float(gt[f"{side}_motion_clock_at_video_zero"])
    worn = video_t > proto.SEGMENTS["strap_on"][1]
    # Undo the generator's known frames: reference yaw and mounting.
    est = gt[f"{side}_R_ref_world"].T @ rot.quat_to_matrix(stream.quat_xyzw[worn]) @ gt[f"{side}_R_wrist_device"].T
    _, world = _truth_motion(gt).global_transforms()
    wrist = world[:, list(gt["names"]).index(f"{side}_wrist")]
    q = rot.matrix_to_quat(wrist)
    src = video_t[worn] * float(gt["fps"])
    lo = np.floor(src).astype(int)
    true = rot.quat_to_matrix(rot.quat_slerp(q[lo], q[lo + 1], src - lo))
    err = np.degrees(rot.matrix_angle(est, true))
    assert np.median(err) < 0.3 and np.percentile(err, 95) < 0.5


def test_watch_lies_still_on_the_board_then_is_worn(take):
    stream = read_watch_csv(take["dir"] / "watch_left.csv")
    video_t = stream.time_s - float(take["gt"]["left_motion_clock_at_video_zero"])
    s0, s1 = proto.SEGMENTS["board"]
    # The watch reports its true acceleration, averaged over its sample: only the last moment on
    # the board feels the watch being picked up (0.15 s is kept clear of it).
    on_board = (video_t > s0) & (video_t < s1 - 0.15)
    assert np.abs(stream.accel_ms2[on_board]).max() < 0.5
    assert np.linalg.norm(stream.gyro_rads[on_board], axis=1).max() < 0.1
    # Device axes lie along the board's, so the attitude is the reference yaw alone.
    board = rot.quat_to_matrix(stream.quat_xyzw[on_board]).mean(axis=0)
    assert np.degrees(rot.matrix_angle(board, take["gt"]["left_R_ref_world"])) < 1.0
    swinging = (video_t > proto.SEGMENTS["swing"][0]) & (video_t < proto.SEGMENTS["swing"][1])
    assert np.linalg.norm(stream.accel_ms2[swinging], axis=1).max() > 5.0


def test_clocks_differ_by_the_drawn_offsets(take):
    gt = take["gt"]
    meta = json.loads((take["dir"] / "take.json").read_text())
    from datetime import datetime

    camera_start = datetime.fromisoformat(meta["camera_start_wall_time"])
    for side in ("left", "right"):
        stream = read_watch_csv(take["dir"] / f"watch_{side}.csv")
        video_t0 = stream.time_s[0] - float(gt[f"{side}_motion_clock_at_video_zero"])
        wall_offset = (stream.start_wall_time - camera_start).total_seconds() - video_t0
        assert wall_offset == pytest.approx(float(gt[f"{side}_wall_clock_error_s"]), abs=0.002)
        assert 0.1 < abs(wall_offset) < 0.5


def _smooth(image):
    return cv2.GaussianBlur(image, (0, 0), 1.5)


def test_video_has_every_frame_and_matches_a_rerender_from_ground_truth(take):
    gt = take["gt"]
    info = probe_video(take["dir"] / "head.mp4")
    assert info.frames == len(gt["time_s"]) and info.fps == pytest.approx(30.0)
    assert (info.width, info.height) == tuple(gt["image_size"])
    scene = scene_from_ground_truth(gt)
    capsules = performer.capsules(gt["joint_positions"], tuple(str(n) for n in gt["names"]))
    swing_top = int((proto.SEGMENTS["swing"][0] + 0.8) * 30)
    wanted = {30, 400, swing_top, info.frames - 1}
    capture = cv2.VideoCapture(str(take["dir"] / "head.mp4"))
    index, checked = 0, 0
    while True:
        ok, frame = capture.read()
        if not ok:
            break
        if index in wanted:
            args = (scene, gt["K"], gt["camera_R_wc"][index])
            exact = render_frame(*args, gt["camera_p_wc"][index], tuple(gt["image_size"]), capsules[index])
            moved = render_frame(*args, gt["camera_p_wc"][index] + [0.01, 0, 0], tuple(gt["image_size"]), capsules[index])
            # MPEG-4 blurs the room's fine texture (about 23 dB raw); compare above that grain.
            psnr = cv2.PSNR(_smooth(exact), _smooth(frame))
            assert psnr > 33.0, (index, psnr)
            assert psnr > cv2.PSNR(_smooth(moved), _smooth(frame)) + 4.0  # a 1 cm error in the pose shows
            checked += 1
        index += 1
    assert index == info.frames and checked == len(wanted)


def test_hands_come_closest_to_the_camera_at_the_top_of_each_swing(take):
    gt = take["gt"]
    names = list(gt["names"])
    wrists = gt["joint_positions"][:, [names.index("left_wrist"), names.index("right_wrist")]]
    dist = np.linalg.norm(wrists - gt["camera_p_wc"][:, None], axis=-1).mean(axis=1)
    s0, s1 = proto.SEGMENTS["swing"]
    period = (s1 - s0) / SWINGS
    for k in range(SWINGS):
        window = slice(int((s0 + k * period) * 30), int((s0 + (k + 1) * period) * 30))
        closest = window.start + int(np.argmin(dist[window]))
        assert abs(closest / 30 - (s0 + (k + 0.5) * period)) < 0.1
        assert dist[closest] < 0.35


def test_tpose_segment_holds_the_tpose(take):
    gt = take["gt"]
    t0, t1 = proto.SEGMENTS["tpose"]
    frames = slice(int(t0 * 30), int(t1 * 30))
    local = gt["local_rotations"][frames, 1:]  # all but the swaying root
    angles = np.degrees(rot.quat_angle(local, np.array([0.0, 0.0, 0.0, 1.0])))
    assert angles.max() < 0.5


def test_not_a_take_folder_is_left_alone(tmp_path):
    (tmp_path / "keep.txt").write_text("my notes")
    with pytest.raises(InputError, match="not a take folder"):
        synthesise(DEMO_BVH, tmp_path)
    assert (tmp_path / "keep.txt").read_text() == "my notes"


def test_a_long_walk_gets_a_turned_room_not_a_turned_performer():
    """Turning the performer to fit the room would make them spin on the spot (or jump)."""
    from mee_addon.bench import looped_demo_motion
    from mee_addon.synth.session import CLEARANCE_M, fit_in_room

    motion = proto.place_clip(looped_demo_motion(40.0))
    room = fit_in_room(proto.Session(motion, 0), 0, "walk")
    assert room.yaw != 0.0  # this walk does not fit the room's own axes
    inside = room.in_room_axes(motion.root_translation[:, :2])
    assert np.all(np.abs(inside) < room.size[:2] / 2 - CLEARANCE_M)
    turned_back = room.turned(0.0)
    np.testing.assert_allclose(turned_back.corners, Room.generate(0, size=tuple(room.size)).corners, atol=1e-9)


def test_the_performance_is_the_clip_as_recorded(take, demo_clip):
    from mee_addon.retarget import retarget

    gt = take["gt"]
    start = int(gt["performance_start"])
    clip = proto.place_clip(retarget(demo_clip).slice(0, int(CLIP_SECONDS * 30)), float(gt["performance_heading"]),
                            gt["performance_start_xy"])
    np.testing.assert_allclose(gt["root_translation"][start:], clip.root_translation, atol=1e-9)


def test_the_performance_walks_past_the_table(take):
    """Walking ahead from the T-pose would go through the table the board lies on: the walk
    steps aside first, straight on rather than turning on the spot."""
    from mee_addon.synth.props import TABLE_FOOTPRINT

    gt = take["gt"]
    assert float(gt["performance_heading"]) == 0.0 and not np.allclose(gt["performance_start_xy"], proto.STAND)
    path = gt["root_translation"][int(gt["performance_start"]) :, :2]
    outside = np.maximum(np.maximum(TABLE_FOOTPRINT[0] - path, path - TABLE_FOOTPRINT[1]), 0.0)
    assert np.linalg.norm(outside, axis=1).min() > 0.15
