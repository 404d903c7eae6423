"""Hand keypoints: the file animators correct, how detections become hands, the simulated
detector's stated failure rates, and optical flow across a detector's gaps."""

import json

import cv2
import numpy as np
import pytest

from mee_addon.errors import InputError
from mee_addon.keypoints import simulated
from mee_addon.keypoints.consistency import drop_flickers
from mee_addon.keypoints.detections import Detection
from mee_addon.keypoints.flow import MAX_GAP, _step, bridgeable_gaps
from mee_addon.keypoints.handedness import assign
from mee_addon.keypoints.schema import SOURCES, HandKeypoints, Keypoints, read_keypoints
from mee_addon.lens import Lens
from mee_addon.synth.lenses import WIDE


def _keypoints(frames=12):
    hands = {side: HandKeypoints.empty(frames) for side in ("left", "right")}
    hands["left"].set(2, np.array([100.5, 200.25]), np.array([110.0, 190.0]), 0.9, "detected")
    hands["left"].set(3, np.array([102.0, 201.0]), np.array([111.0, 191.0]), 0.7, "tracked")
    hands["right"].set(7, np.array([400.0, 300.0]), np.array([405.0, 290.0]), 1.0, "user")
    return Keypoints(frames, 30.0, (640, 360), "test", hands, {"note": 1})


def test_keypoints_json_round_trips_with_every_source(tmp_path):
    path = tmp_path / "keypoints.json"
    _keypoints().write(path)
    back = read_keypoints(path)
    assert back.frames == 12 and back.image_size == (640, 360)
    left, right = back.hands["left"], back.hands["right"]
    assert np.flatnonzero(left.present).tolist() == [2, 3] and np.flatnonzero(right.present).tolist() == [7]
    assert left.wrist[2].tolist() == [100.5, 200.25] and SOURCES[left.source[3]] == "tracked"
    assert SOURCES[right.source[7]] == "user" and right.confidence[7] == 1.0
    data = json.loads(path.read_text())
    assert data["hands"]["left"]["wrist"][0] is None and data["hands"]["left"]["source"][2] == "detected"


@pytest.mark.parametrize("edit, words", [
    (lambda d: d["hands"]["right"]["source"].__setitem__(7, "guessed"), "hands.right, frame 7: source 'guessed'"),
    (lambda d: d["hands"]["left"]["wrist"].__setitem__(2, [1e6, 3]), "hands.left, frame 2: wrist"),
    (lambda d: d["hands"]["left"]["confidence"].__setitem__(3, 1.5), "hands.left, frame 3: needs"),
    (lambda d: d["hands"]["left"]["wrist"].pop(), "hands.left.wrist is not a list of 12 entries"),
    (lambda d: d["hands"].pop("right"), "needs hands.left and hands.right"),
])
def test_a_broken_keypoints_file_is_refused_naming_the_hand_and_frame(tmp_path, edit, words):
    path = tmp_path / "keypoints.json"
    _keypoints().write(path)
    data = json.loads(path.read_text())
    edit(data)
    path.write_text(json.dumps(data))
    with pytest.raises(InputError) as err:
        read_keypoints(path)
    assert words in str(err.value) and "keypoints.json" in str(err.value)


def _det(u, v, label):
    return Detection(np.array([u, v], float), np.array([u, v], float), 0.9, label)


def test_detections_go_to_the_hand_whose_estimated_wrist_is_nearest_whatever_their_label():
    predicted = {"left": np.array([450.0, 300.0]), "right": np.array([150.0, 300.0])}
    # Both labels wrong (as MediaPipe's often are on a hand seen from behind): positions win.
    chosen = assign([_det(160, 310, "left"), _det(440, 290, "right")], predicted, 640)
    assert chosen["right"].wrist.tolist() == [160, 310] and chosen["left"].wrist.tolist() == [440, 290]


def test_where_the_estimate_is_far_or_behind_the_camera_the_label_decides():
    far = {"left": np.array([600.0, 40.0]), "right": np.array([610.0, 30.0])}
    assert list(assign([_det(100, 300, "right")], far, 640)) == ["right"]
    behind = {"left": np.array([np.inf, np.inf]), "right": np.array([np.nan, np.nan])}
    chosen = assign([_det(450, 300, "left"), _det(200, 300, "left")], behind, 640)
    assert set(chosen) == {"left", "right"}  # both used: one of them is mislabelled


def test_a_detection_that_flickers_is_dropped_and_a_steady_track_kept():
    hand = HandKeypoints.empty(30)
    for k in range(5, 15):
        hand.set(k, np.array([100.0 + k, 200.0]), np.array([100.0 + k, 190.0]), 0.9, "detected")
    hand.set(10, np.array([400.0, 50.0]), np.array([400.0, 40.0]), 0.9, "detected")  # jumped out and back
    hand.set(25, np.array([300.0, 300.0]), np.array([300.0, 290.0]), 0.9, "detected")  # alone
    assert drop_flickers(hand, 640) == 2
    assert np.flatnonzero(hand.present).tolist() == [5, 6, 7, 8, 9, 11, 12, 13, 14]


def test_only_gaps_between_two_keypoints_and_short_enough_are_bridged():
    present = np.zeros(60, dtype=bool)
    present[[3, 6, 7, 7 + MAX_GAP + 1, 40 + MAX_GAP + 2, 40]] = True
    assert bridgeable_gaps(present) == [(4, 5), (8, 7 + MAX_GAP)]


def test_lucas_kanade_carries_a_point_with_the_picture():
    rng = np.random.default_rng(0)
    texture = cv2.GaussianBlur((rng.random((240, 320)) * 255).astype(np.uint8), (5, 5), 1.5)
    moved = np.roll(texture, (2, 3), axis=(0, 1))
    points = np.array([[160.0, 120.0], [100.0, 80.0]])
    out = _step(texture, moved, points)
    assert out is not None and np.allclose(out - points, [3.0, 2.0], atol=0.1)
    assert _step(texture, np.zeros_like(texture), points) is None


def _gt_in_view(tmp_path, frames=3000):
    """A camera at the origin looking along +y (OpenCV axes: x right, y down, z forward) at wrists
    that sway in front of it, through the Wide lens."""
    t = np.arange(frames) / 30.0
    joints = np.zeros((frames, 24, 3))
    joints[:, simulated.WRISTS["left"]] = np.stack([0.15 + 0.05 * np.sin(t), 0.5 + 0 * t, -0.3 + 0.05 * np.cos(t)], 1)
    joints[:, simulated.WRISTS["right"]] = np.stack([-0.15 + 0.05 * np.sin(t), 0.5 + 0 * t, -0.3 + 0 * t], 1)
    joints[:, simulated.HANDS["left"]] = joints[:, simulated.WRISTS["left"]] + [0.0, 0.08, 0.0]
    joints[:, simulated.HANDS["right"]] = joints[:, simulated.WRISTS["right"]] + [0.0, 0.08, 0.0]
    R = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])  # camera x = world x, z = world y, y = world -z
    path = tmp_path / "gt.npz"
    np.savez(path, joint_positions=joints, image_R_wc=np.repeat(R[None], frames, 0), camera_p_wc=np.zeros((frames, 3)),
             lens_json=np.array(json.dumps(WIDE.to_json())))
    return path


def test_the_simulated_detector_fails_at_the_rates_it_states(tmp_path):
    path = _gt_in_view(tmp_path)
    found, record = simulated.simulated_detections(path, seed=5)
    with np.load(path) as gt:
        wrists, _, lens = simulated.true_keypoints(dict(gt))
    counts = record["counts"]
    assert counts["visible"] == 6000 and record["rates"]["dropout_rate"] == simulated.DROPOUT_RATE
    assert abs(counts["dropped"] / counts["visible"] - simulated.DROPOUT_RATE) < 0.04
    assert abs(counts["swapped"] / (counts["visible"] - counts["dropped"]) - simulated.SWAP_RATE) < 0.01
    assert abs(counts["false_positives"] / 3000 - simulated.FALSE_POSITIVE_RATE) < 0.01
    errors = []
    for k, frame in enumerate(found):
        for det in frame:
            nearest = min(np.linalg.norm(det.wrist - wrists[s][k]) for s in wrists)
            errors.append(nearest)
    errors = np.array(errors)
    assert 2.5 < np.median(errors) < 5.0  # 3 px a side: a median distance of 3.5 px
    again, _ = simulated.simulated_detections(path, seed=5)
    assert all(len(a) == len(b) and all(np.array_equal(x.wrist, y.wrist) for x, y in zip(a, b, strict=True)) for a, b in zip(found, again, strict=True))
    assert isinstance(lens, Lens)


def test_markers_the_animator_moved_added_or_disabled_become_user_keypoints_or_go():
    from mee_addon.keypoints.corrections import apply_corrections

    keypoints = _keypoints()
    marks = {(side, point): np.full((12, 2), np.nan) for side in ("left", "right") for point in ("wrist", "centre")}
    marks[("left", "wrist")][2] = [100.5, 200.25]  # as detected: unchanged
    marks[("left", "centre")][2] = [110.0, 190.0]
    marks[("left", "wrist")][3] = [142.0, 201.0]  # dragged 40 px right; its centre marker left alone
    marks[("left", "centre")][3] = [111.0, 191.0]
    marks[("right", "wrist")][9] = [300.0, 100.0]  # added where the detector saw nothing
    # right frame 7 (a user keypoint): the animator disabled its marker, so it goes
    corrected, counts = apply_corrections(keypoints, marks)
    assert counts == {"moved": 1, "added": 1, "removed": 1}
    left, right = corrected.hands["left"], corrected.hands["right"]
    assert SOURCES[left.source[2]] == "detected" and SOURCES[left.source[3]] == "user"
    assert left.wrist[3].tolist() == [142.0, 201.0] and left.centre[3].tolist() == [151.0, 191.0]
    assert not right.present[7] and SOURCES[right.source[9]] == "user" and right.confidence[9] == 1.0
    assert keypoints.hands["left"].wrist[3].tolist() == [102.0, 201.0]  # the original is untouched


def test_the_overlay_puts_each_keypoint_on_its_pixel_and_each_wrist_where_the_motion_has_it():
    from mee_addon.keypoints.head_view import HeadView
    from mee_addon.keypoints.overlay import COLOURS, overlay_points

    frames = 12
    R = np.repeat(np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])[None], frames, 0)
    view = HeadView(R, np.tile([0.0, 0.0, 1.6], (frames, 1)), np.ones(frames, dtype=bool), WIDE)
    wrists = np.tile([[0.2, 0.4, 1.2], [-0.2, 0.4, 1.2]], (frames, 1, 1))
    points = overlay_points(view, _keypoints(frames), wrists, 3)
    kinds = {(p.kind, p.label) for p in points}
    assert kinds == {("motion", "left wrist"), ("motion", "right wrist"), ("tracked", "left wrist keypoint")}
    keypoint = next(p for p in points if p.kind == "tracked")
    assert view.project(np.tile(keypoint.position, (frames, 1, 1)))[3, 0] == pytest.approx([102.0, 201.0], abs=1e-6)
    assert next(p for p in points if p.label == "right wrist").position.tolist() == [-0.2, 0.4, 1.2]
    assert set(COLOURS) >= {p.kind for p in points} and overlay_points(view, _keypoints(frames), wrists, 99) == []
