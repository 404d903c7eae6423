"""Frames past the end (or before the start) of the map, followed on by visual odometry.

A map that stops short of the video's end, because COLMAP could not place its last keyframes
(a wall close up, tiles), left those frames lost: on five of the eight synthetic takes of
docs/camera-tracking.md that was the end of the performance. Here the walk down the street
(``walk_clip``) is mapped, and then its first or last keyframes are withheld, as COLMAP
withholds them: the frames they would have held are lost, ``extend_past_map`` follows them
from the nearest keyframe left, and they land where the camera really was, judged by the
truth after the Sim(3) fitted on the frames the map holds.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pycolmap
import pytest
from scipy.spatial.transform import Rotation, Slerp

from mee_addon.capture.video import TelemetryStream
from mee_addon.lens_profiles import HERO9_WIDE
from mee_addon.tracking.accuracy import trajectory_errors
from mee_addon.tracking.colmap_map import MapCamera, MapOptions, build_map
from mee_addon.tracking.extend import GYRO_REACH_DEG, MAX_SECONDS, NO_GYRO, STABILISED, extend_past_map, gyro_to_follow
from mee_addon.tracking.follow_join import join_by_following
from mee_addon.tracking.keyframes import select_keyframes
from mee_addon.tracking.register import register_frames
from mee_addon.tracking.solve import followed_warning, key_views
from mee_addon.tracking.trajectory import LOST, build_trajectory
from mee_addon.tracking.walk_clip import render_walk_clip

LENS = HERO9_WIDE.lens(640, 360)
FPS = 15.0
SECONDS = 8.0
WITHHELD_S = 2.0
ONE_SEGMENT = np.array([0])  # the one model is segment 0


@pytest.fixture(scope="module")
def mapped(tmp_path_factory):
    folder = tmp_path_factory.mktemp("extend")
    truth = render_walk_clip(folder / "walk.mp4", LENS, SECONDS, FPS)
    (folder / "images").mkdir()
    keys = select_keyframes(folder / "walk.mp4", (640, 360), folder / "images", int(SECONDS * FPS), FPS)
    models, _ = build_map(folder / "images", keys.names, MapCamera(LENS), folder, MapOptions(threads=2))
    assert models and models[0].num_reg_images() == len(keys.names)
    views = key_views(models[:1], {}, dict(zip(keys.names, keys.indices.tolist(), strict=True)), 150, None)
    cameras = [next(iter(models[0].cameras.values()))]
    return folder / "walk.mp4", truth, keys, views, cameras


def _withheld(views: dict, frames: int, where: str) -> dict:
    """The views without the keyframes of the first or last WITHHELD_S, or of the 2 s from 3 s on."""
    cut = int(WITHHELD_S * FPS)
    held = {"end": lambda i: i < frames - cut, "start": lambda i: i >= cut,
            "middle": lambda i: not 3 * FPS <= i < 3 * FPS + cut}[where]
    return {i: v for i, v in views.items() if held(i)}


@pytest.mark.parametrize(("where", "stride"), [("end", 1), ("start", 1), ("middle", 1), ("end", 2)])
def test_frames_the_map_left_out_are_followed_to_where_the_camera_was(mapped, where, stride):
    """Stride 2 is how a 60 fps take is registered: the frames between strides are no loss."""
    video, truth, keys, views, cameras = mapped
    short = _withheld(views, keys.frames, where)
    reg = register_frames(video, (640, 360), keys, short, cameras, threads=2, stride=stride)
    lost_before = build_trajectory(reg, FPS).status == LOST
    assert lost_before.sum() >= WITHHELD_S * FPS * 0.5  # the withheld keyframes' frames are lost
    held = ~lost_before & reg.solved
    extended, _ = extend_past_map(video, (640, 360), reg, short, cameras, ONE_SEGMENT, FPS)
    traj = build_trajectory(reg, FPS)
    assert not (traj.status == LOST).any() and set(traj.segment.tolist()) == {0}
    assert sum(last - first + 1 for first, last in extended) == lost_before.sum()  # only lost frames are posed
    assert len(extended) <= 2  # the span in one run, or two where both sides' following meet
    ang, pos = trajectory_errors(traj.R_wc, traj.p_wc, truth.R_wc, truth.p_wc, held)
    # 2 s of walking (2.8 m) followed from the keyframe beside: centimetres off, not the metres a held pose is.
    assert np.median(pos[lost_before]) < 3.0 and pos[lost_before].max() < 6.0
    assert ang[lost_before].max() < 0.6


def test_following_is_the_same_every_run(mapped):
    """Issue 13 asks the same video to give the same trajectory: KLT, PnP and the gyro's
    position solve (seeded) here, the last with a gyro that pulls the rotations its way."""
    video, truth, keys, views, cameras = mapped
    short = _withheld(views, keys.frames, "end")
    for gyro in (None, _gyro(truth.R_wc, turning_from_s=(keys.frames - int(WITHHELD_S * FPS)) / FPS)):
        runs = []
        for _ in range(2):
            reg = register_frames(video, (640, 360), keys, short, cameras, threads=2)
            runs.append((*extend_past_map(video, (640, 360), reg, short, cameras, ONE_SEGMENT, FPS, gyro), reg))
        (spans_a, notes_a, a), (spans_b, notes_b, b) = runs
        assert spans_a == spans_b and spans_a and notes_a == notes_b
        assert np.array_equal(a.R_cw, b.R_cw) and np.array_equal(a.t_cw, b.t_cw) and np.array_equal(a.inliers, b.inliers)


def _gyro(R_wc: np.ndarray, swap_axes: bool = False, turning_from_s: float | None = None) -> TelemetryStream:
    """What the camera's gyro reads along the walk (200 Hz, camera axes, a GoPro's bias of about
    0.5°/s and its noise); with ``swap_axes``, read with x and y exchanged, as a stream of
    another camera's axes would be; with ``turning_from_s``, a turn of 1°/s more than the
    camera's from then on."""
    rng = np.random.default_rng(5)
    times = np.arange(0.0, SECONDS, 1 / 200)
    turning = Slerp(np.arange(len(R_wc)) / FPS, Rotation.from_matrix(R_wc))(np.clip(times, 0, (len(R_wc) - 1) / FPS))
    rates = (turning[:-1].inv() * turning[1:]).as_rotvec() * 200 + np.radians([0.4, -0.5, 0.3])
    rates += rng.normal(0.0, 0.01, rates.shape)
    if swap_axes:
        rates = rates[:, [1, 0, 2]]
    if turning_from_s is not None:
        rates[times[1:] > turning_from_s, 1] += np.radians(1.0)
    return TelemetryStream("GYRO", 0.5 * (times[1:] + times[:-1]), rates, "rad/s", None, "ZXY", "camera")


def test_the_camera_gyro_turns_the_followed_frames(mapped):
    """The gyro, its lag and bias fitted against the mapped frames, says where each followed frame's
    rotation should be; on this clean walk PnP stays within reach of the true gyro, so nothing
    moves, and a gyro that turns away pulls the rotations after it (``test_gyro_pose`` has the
    frames PnP cannot place)."""
    video, truth, keys, views, cameras = mapped
    short = _withheld(views, keys.frames, "end")
    results = {}
    span_s = (keys.frames - int(WITHHELD_S * FPS)) / FPS
    gyros = {"none": None, "gyro": _gyro(truth.R_wc), "swapped": _gyro(truth.R_wc, swap_axes=True),
             "turning": _gyro(truth.R_wc, turning_from_s=span_s)}
    for label, gyro in gyros.items():
        reg = register_frames(video, (640, 360), keys, short, cameras, threads=2)
        lost_before = build_trajectory(reg, FPS).status == LOST
        extended, notes = extend_past_map(video, (640, 360), reg, short, cameras, ONE_SEGMENT, FPS, gyro)
        traj = build_trajectory(reg, FPS)
        ang, pos = trajectory_errors(traj.R_wc, traj.p_wc, truth.R_wc, truth.p_wc, ~lost_before & reg.solved)
        results[label] = (notes, ang[lost_before], pos[lost_before], extended)
    notes, ang, pos, extended = results["gyro"]
    assert [n["gyro"] for n in notes] == [True] and notes[0]["gyro_disagreement_deg"] < 0.3
    assert ang.max() < 0.3 and np.median(pos) < 3.0 and pos.max() < 6.0
    assert sum(last - first + 1 for first, last in extended) == len(ang)  # every lost frame is posed
    assert np.array_equal(pos, results["none"][2])
    # A gyro whose axes are not the picture's is refused, and PnP follows the frames as without one.
    notes, ang, pos, extended = results["swapped"]
    assert [n["gyro"] for n in notes] == [False] and "apart in half a second" in notes[0]["reason"]
    assert np.array_equal(ang, results["none"][1]) and np.array_equal(pos, results["none"][2])
    assert results["none"][0][0]["reason"] == NO_GYRO
    # A gyro that turns on 1°/s beyond the camera inside the span (1.5° by its end) pulls the
    # followed rotations with it, to within reach: PnP's own stay within 0.2° of the truth.
    notes, ang, pos, extended = results["turning"]
    assert [n["gyro"] for n in notes] == [True] and results["none"][1].max() < 0.2
    assert 1.0 - GYRO_REACH_DEG - 0.2 < ang.max() < 1.5 - GYRO_REACH_DEG + 0.3
    assert sum(last - first + 1 for first, last in extended) == len(ang)


def test_a_picture_stabilised_in_the_camera_is_not_followed_by_its_gyro():
    """HyperSmooth turns the picture against the camera, whose turn the gyro measures."""
    gyro = _gyro(np.tile(np.eye(3), (int(SECONDS * FPS), 1, 1)))
    other = TelemetryStream("GYRO", gyro.time_s, gyro.values, "rad/s", None, None, "stored")
    assert gyro_to_follow({"GYRO": gyro}, stabilised=False) == (gyro, None)
    assert gyro_to_follow({"GYRO": gyro}, stabilised=None) == (gyro, None)  # the check beside each span decides
    assert gyro_to_follow({"GYRO": gyro}, stabilised=True) == (None, STABILISED)
    assert gyro_to_follow({"GYRO": other}, stabilised=False) == (None, NO_GYRO)  # axes not known to be the camera's
    assert gyro_to_follow({}, stabilised=False) == (None, NO_GYRO)


def test_a_span_is_followed_no_further_than_max_seconds(mapped):
    """Drift grows with every chained frame: past MAX_SECONDS a lost frame stays lost."""
    video, _, keys, views, cameras = mapped
    first_only = {i: v for i, v in views.items() if i < 5}
    reg = register_frames(video, (640, 360), keys, first_only, cameras, threads=2)
    lost_before = int((build_trajectory(reg, FPS).status == LOST).sum())
    extend_past_map(video, (640, 360), reg, first_only, cameras, ONE_SEGMENT, FPS)
    lost_after = int((build_trajectory(reg, FPS).status == LOST).sum())
    assert lost_before > MAX_SECONDS * FPS + 10
    assert 0.8 * MAX_SECONDS * FPS <= lost_before - lost_after <= MAX_SECONDS * FPS



def test_a_second_or_more_followed_is_a_warning_naming_the_frames():
    assert followed_warning([(1306, 1306), (1308, 1358)], 30.0) == (
        "frames 1308-1358 were followed past where the map ends, frame to frame, which drifts (centimetres a "
        "second, more towards a blank wall): check the head's path there in the viewport")
    assert followed_warning([(271, 275), (325, 330)], 30.0) is None


def _model_of_its_own(views: dict, from_frame: int, sim) -> dict:
    """The views with those from ``from_frame`` on moved into coordinates of their own by
    ``sim``, as a second COLMAP model holds them: model 1, sharing no keyframe with model 0."""
    out = {}
    for i, view in views.items():
        if i < from_frame:
            out[i] = view
            continue
        R = sim.rotation.matrix()
        R_cw = view.pose.rotation.matrix() @ R.T
        centre = sim.scale * R @ (-view.pose.rotation.matrix().T @ np.asarray(view.pose.translation)) + sim.translation
        pose = pycolmap.Rigid3d(pycolmap.Rotation3d(R_cw), -R_cw @ centre)
        out[i] = dataclasses.replace(view, model=1, pose=pose, xyz=sim.scale * view.xyz @ R.T + sim.translation)
    return out


def test_a_walk_that_goes_on_in_a_model_of_its_own_is_joined_to_the_first_by_following_it(mapped, tmp_path):
    """COLMAP starting a new model half-way down the street: its frames come out in coordinates of
    their own, which calibration could only join by the walk's speed. Following the first model
    on into the second's frames poses them in both, and the second lands where the camera was."""
    video, truth, keys, views, cameras = mapped
    elsewhere = pycolmap.Sim3d(0.37, pycolmap.Rotation3d(Rotation.from_euler("zyx", [40, -15, 5], degrees=True).as_matrix()),
                               np.array([3.0, -1.0, 0.5]))
    split = _model_of_its_own(views, int(4 * FPS), elsewhere)
    two = [cameras[0], cameras[0]]
    reg = register_frames(video, (640, 360), keys, split, two, threads=2)
    extend_past_map(video, (640, 360), reg, split, two, np.array([0, 1]), FPS)
    assert set(build_trajectory(reg, FPS).segment.tolist()) == {0, 1}
    models = [pycolmap.Reconstruction(), pycolmap.Reconstruction()]
    segment_of = np.array([0, 1])
    records = join_by_following(video, (640, 360), reg, split, models, two, segment_of, FPS)
    assert [r.get("reason") for r in records] == [None] and records[0]["segment"] == 1 and records[0]["into"] == 0
    assert records[0]["scale"] == pytest.approx(1 / elsewhere.scale, rel=0.03)
    assert segment_of.tolist() == [0, 0]
    traj = build_trajectory(reg, FPS)
    assert set(traj.segment.tolist()) == {0} and not (traj.status == LOST).any()
    ang, pos = trajectory_errors(traj.R_wc, traj.p_wc, truth.R_wc, truth.p_wc, traj.status != LOST)
    second = np.arange(len(pos)) >= 4 * FPS
    # 4 s of walking (5.6 m) in a model of its own, put back within centimetres of where it was filmed.
    assert np.median(pos[second]) < 3.0 and pos[second].max() < 8.0 and ang.max() < 1.0
