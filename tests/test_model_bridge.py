"""The head where camera tracking broke off: SLAM models that share nothing with the aligned one,
joined across their gap by the camera's gyro and the walk's speed (``calibration.model_bridge``),
and the frames lost at the track's end carried on by the gyro (``calibration.lost_ends``)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mee_addon.calibration.camera_alignment import CameraTrack, track_at
from mee_addon.calibration.lost_ends import MAX_CARRY_S, carry_lost_end
from mee_addon.calibration.model_bridge import MAX_GAP_S, join_models
from mee_addon.camera_gyro import gyro_rotation
from mee_addon.capture.video import TelemetryStream
from mee_addon.rotations import matrix_angle

FPS = 30.0
UP = np.array([0.0, 0.0, 1.0])
GYRO_HZ = 200.0


def walk_orientation(t: np.ndarray) -> np.ndarray:
    """A head turning left at 17°/s while nodding with the steps, camera axes (OpenCV)."""
    level = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])  # camera looking along +y, upright
    yaw = Rotation.from_euler("z", 0.3 * t[:, None]).as_matrix()
    nod = Rotation.from_euler("x", np.radians(4.0) * np.sin(2 * np.pi * 1.8 * t)[:, None]).as_matrix()
    return yaw @ level @ nod


def walk_position(t: np.ndarray, speed: float = 1.3) -> np.ndarray:
    """Along a gentle left curve at ``speed``, the head bobbing 2 cm with the steps."""
    heading = 0.1 * t
    path = np.stack([np.cumsum(np.cos(heading)), np.cumsum(np.sin(heading))], axis=1) * speed * (t[1] - t[0])
    return np.column_stack([path, 1.6 + 0.02 * np.sin(2 * np.pi * 1.8 * t)])


def camera_gyro(duration_s: float) -> TelemetryStream:
    """What the camera's gyro reads along ``walk_orientation`` (rad/s, camera axes)."""
    t = np.arange(0.0, duration_s + 0.5, 1 / GYRO_HZ)
    R = walk_orientation(t)
    rates = Rotation.from_matrix(np.einsum("tji,tjk->tik", R[:-1], R[1:])).as_rotvec() * GYRO_HZ
    return TelemetryStream("GYRO", 0.5 * (t[1:] + t[:-1]), rates, "rad/s", None, "ZXY", "camera")


def split_track(frames: int, lost: slice, models: np.ndarray, scale: float, turn_deg: float,
                shift: np.ndarray) -> tuple[CameraTrack, np.ndarray, np.ndarray]:
    """A walk's track with the frames of model 1 in coordinates of their own:
    ``p_model1 = (R^T (p - shift)) / scale``, and the true poses."""
    t = np.arange(frames) / FPS
    R_true, p_true = walk_orientation(t), walk_position(t)
    R_off = Rotation.from_euler("zyx", [turn_deg, 3.0, -2.0], degrees=True).as_matrix()
    R_wc, p_wc = R_true.copy(), p_true.copy()
    other = models == 1
    R_wc[other] = R_off.T @ R_true[other]
    p_wc[other] = (p_true[other] - shift) @ R_off / scale
    status = np.full(frames, 2)
    status[lost] = 0
    segment = np.where(status > 0, models, -1)
    return CameraTrack(t, R_wc, p_wc, status, np.eye(3), segment), R_true, p_true


def test_the_gyro_carries_the_camera_across_a_gap():
    gyro = camera_gyro(5.0)
    R = walk_orientation(np.array([1.2, 2.7]))
    assert matrix_angle(R[0] @ gyro_rotation(gyro, 1.2, 2.7), R[1]) < 0.05
    assert matrix_angle(R[1] @ gyro_rotation(gyro, 2.7, 1.2), R[0]) < 0.05


def test_a_model_after_the_gap_joins_the_aligned_one_where_the_walk_went():
    models = np.r_[np.zeros(120, int), np.ones(120, int)]
    track, R_true, p_true = split_track(240, slice(120, 135), models, scale=0.37, turn_deg=70.0,
                                        shift=np.array([4.0, -2.0, 0.5]))
    joined, bridges = join_models(track, 0, camera_gyro(8.0), metres_per_unit=1.0)
    assert [b.to_json()["joined"] for b in bridges] == [True]
    assert bridges[0].gap_s == pytest.approx(16 / FPS) and bridges[0].speed_ms == pytest.approx(1.3, rel=0.05)
    after = np.arange(135, 240)
    assert (joined.segment[after] == 0).all() and (joined.status[:120] == 2).all()
    assert np.degrees(matrix_angle(joined.R_wc[after], R_true[after])).max() < 0.2
    # The speed across the gap is what fixes the scale: a walk at constant speed lands within centimetres.
    error = np.linalg.norm(joined.p_wc[after] - p_true[after], axis=1)
    assert error[:30].max() < 0.02 and error.max() < 0.03
    np.testing.assert_array_equal(joined.p_wc[:120], track.p_wc[:120])  # the aligned model is untouched


def test_a_model_before_the_aligned_one_joins_backwards():
    models = np.r_[np.ones(120, int), np.zeros(120, int)]
    track, R_true, p_true = split_track(240, slice(110, 125), models, scale=2.0, turn_deg=-40.0,
                                        shift=np.array([1.0, 1.0, 0.0]))
    joined, [bridge] = join_models(track, 0, camera_gyro(8.0), metres_per_unit=1.0)
    assert bridge.reason is None and bridge.main_from_model.scale == pytest.approx(2.0, rel=0.03)
    before = np.arange(0, 110)
    assert np.linalg.norm(joined.p_wc[before] - p_true[before], axis=1).max() < 0.05
    assert np.degrees(matrix_angle(joined.R_wc[before], R_true[before])).max() < 0.2


def test_a_chain_of_restarts_joins_link_by_link():
    """The third model meets only the second: it joins once the second has."""
    t = np.arange(330) / FPS
    R_true, p_true = walk_orientation(t), walk_position(t)
    models = np.r_[np.zeros(110, int), np.ones(110, int), np.full(110, 2)]
    status = np.full(330, 2)
    status[[105, 106, 107, 108, 109, 215, 216, 217, 218, 219]] = 0
    R_wc, p_wc = R_true.copy(), p_true.copy()
    for model, (scale, turn, shift) in {1: (0.5, 30.0, [2.0, 0.0, 0.0]), 2: (3.0, -80.0, [0.0, -5.0, 1.0])}.items():
        R_off, mine = Rotation.from_euler("z", turn, degrees=True).as_matrix(), models == model
        R_wc[mine], p_wc[mine] = R_off.T @ R_true[mine], (p_true[mine] - shift) @ R_off / scale
    track = CameraTrack(t, R_wc, p_wc, status, np.eye(3), np.where(status > 0, models, -1))
    joined, bridges = join_models(track, 0, camera_gyro(12.0), metres_per_unit=1.0)
    assert [(b.model, b.reason) for b in bridges] == [(1, None), (2, None)]
    assert (joined.segment[status > 0] == 0).all()
    assert np.linalg.norm(joined.p_wc[220:] - p_true[220:], axis=1).max() < 0.08


def test_what_cannot_be_crossed_stays_apart_with_the_reason():
    models = np.r_[np.zeros(120, int), np.ones(200, int)]
    lost_long = slice(120, 120 + int(FPS * (MAX_GAP_S + 0.5)))
    track, _, _ = split_track(320, lost_long, models, 1.0, 10.0, np.zeros(3))
    joined, bridges = join_models(track, 0, camera_gyro(12.0), metres_per_unit=1.0)
    assert bridges[0].reason == f"the gap is longer than {MAX_GAP_S:g} s" and (joined.segment[200:] == 1).all()
    track, _, _ = split_track(240, slice(120, 130), np.r_[np.zeros(120, int), np.ones(120, int)], 1.0, 10.0, np.zeros(3))
    _, bridges = join_models(track, 0, None, metres_per_unit=1.0)
    assert bridges[0].to_json() == {"model": 1, "first_s": round(130 / FPS, 3), "last_s": round(239 / FPS, 3),
                                    "gap_s": None, "joined": False, "reason": "the video has no camera gyro"}
    still = CameraTrack(track.time_s, track.R_wc, np.zeros_like(track.p_wc), track.status, track.K, track.segment)
    _, bridges = join_models(still, 0, camera_gyro(8.0), metres_per_unit=1.0)
    assert "slower than 0.3 m/s" in bridges[0].reason
    ended = camera_gyro(8.0)
    ended = TelemetryStream("GYRO", ended.time_s[:700], ended.values[:700], "rad/s", None, "ZXY", "camera")  # to 3.5 s
    _, bridges = join_models(track, 0, ended, metres_per_unit=1.0)
    assert bridges[0].reason == "the camera gyro has no readings (or unreadable ones) across the gap"
    broken = camera_gyro(8.0)
    broken.values[850] = np.nan
    _, bridges = join_models(track, 0, broken, metres_per_unit=1.0)
    assert bridges[0].reason == "the camera gyro has no readings (or unreadable ones) across the gap"


def test_a_model_in_a_gap_of_the_aligned_one_is_left_to_interpolation():
    models = np.r_[np.zeros(100, int), np.ones(40, int), np.zeros(100, int)]
    track, _, _ = split_track(240, slice(95, 100), models, 1.0, 10.0, np.zeros(3))
    joined, [bridge] = join_models(track, 0, camera_gyro(8.0), metres_per_unit=1.0)
    assert bridge.reason == "the aligned model resumes after it, so its gap is interpolated across"
    assert joined is track


def stopped_after_the_gap(slowdown: float, frames: int) -> CameraTrack:
    """The split walk whose head, for ``frames`` frames after the gap, moves ``slowdown``
    times as fast with SLAM's noise added, then walks on from there."""
    models = np.r_[np.zeros(120, int), np.ones(120, int)]
    track, _, _ = split_track(240, slice(120, 130), models, 1.0, 10.0, np.zeros(3))
    p_wc, pause = track.p_wc.copy(), slice(130, 130 + frames)
    p_wc[pause] = track.p_wc[130] + slowdown * (track.p_wc[pause] - track.p_wc[130])
    p_wc[pause] += np.random.default_rng(0).normal(0, 1e-3, (frames, 3))
    p_wc[130 + frames:] += p_wc[129 + frames] - track.p_wc[129 + frames]
    return CameraTrack(track.time_s, track.R_wc, p_wc, track.status, track.K, track.segment)


def test_a_walk_that_stops_in_the_gap_is_not_scaled_up_to_the_walks_speed():
    """Speed continuity would scale a standing head's SLAM jitter up to a walk, and a crawl
    after the gap up to a sprint once the walk goes on."""
    _, [bridge] = join_models(stopped_after_the_gap(0.0, 110), 0, camera_gyro(8.0), metres_per_unit=1.0)
    assert bridge.reason == "the head did not move steadily one way after the gap"
    _, [bridge] = join_models(stopped_after_the_gap(0.05, 20), 0, camera_gyro(8.0), metres_per_unit=1.0)
    assert bridge.reason is not None and bridge.reason.startswith("joined, the head would move at")


def test_the_gyros_bias_is_measured_against_the_aligned_track_before_it_carries_the_camera():
    models = np.r_[np.zeros(120, int), np.ones(120, int)]
    track, R_true, _ = split_track(240, slice(120, 174), models, 1.0, 30.0, np.zeros(3))  # a 1.8 s gap
    gyro = camera_gyro(8.0)
    biased = TelemetryStream(gyro.name, gyro.time_s, gyro.values + [0.01, -0.01, 0.01], gyro.units, None, "ZXY", "camera")
    joined, bridges = join_models(track, 0, biased, metres_per_unit=1.0)
    assert bridges[0].reason is None
    # Uncorrected, 0.017 rad/s over 1.8 s is 1.8 degrees.
    assert np.degrees(matrix_angle(joined.R_wc[174:], R_true[174:])).max() < 0.3


def test_frames_lost_at_the_end_go_on_at_the_last_steps_velocity_then_hold():
    t = np.arange(240) / FPS
    R_true, p_true = walk_orientation(t), walk_position(t)
    status = np.where(t < 5.0, 2, 0)
    track = CameraTrack(t, R_true, p_true, status, np.eye(3), np.where(status > 0, 0, -1))
    held_R, held_p = track_at(track, t)
    R, p, carried = carry_lost_end(track, t, held_R, held_p, camera_gyro(8.0), UP, 1.0)
    end = t[status > 0][-1]
    assert carried == {"from_s": 5.0, "to_s": round(end + MAX_CARRY_S, 3), "walking": True}
    lost = (t > end) & (t <= end + MAX_CARRY_S + 1e-9)
    assert np.degrees(matrix_angle(R[lost], R_true[lost])).max() < 0.1
    # Held, the head would be 1.9 m behind after 1.5 s; carried, the curve's bend is what is left.
    assert np.linalg.norm(held_p[lost] - p_true[lost], axis=1).max() > 1.8
    assert np.linalg.norm(p[lost] - p_true[lost], axis=1).max() < 0.25
    beyond = t > end + MAX_CARRY_S + 1e-9
    np.testing.assert_array_equal(p[beyond], np.broadcast_to(p[lost][-1], p[beyond].shape))
    np.testing.assert_array_equal(p[t <= end], held_p[t <= end])
    assert carry_lost_end(track, t, held_R, held_p, None, UP, 1.0)[2] is None
    # Its height stays where it was: only the walk across the floor goes on.
    assert np.allclose(p[lost, 2], p[t <= end][-1, 2])


def test_a_head_that_was_not_walking_only_turns_where_tracking_ended():
    """A bow's dip carried on at its speed would take the head through the floor."""
    t = np.arange(240) / FPS
    R_true = walk_orientation(t)
    dip = np.column_stack([0.1 * np.sin(t), np.zeros_like(t), 1.6 - 0.3 * np.clip(t - 4.0, 0, None)])
    status = np.where(t < 5.0, 2, 0)
    track = CameraTrack(t, R_true, dip, status, np.eye(3), np.where(status > 0, 0, -1))
    held_R, held_p = track_at(track, t)
    R, p, carried = carry_lost_end(track, t, held_R, held_p, camera_gyro(8.0), UP, 1.0)
    assert carried["walking"] is False
    np.testing.assert_array_equal(p, held_p)
    lost = t > 5.0 + 1e-9
    assert np.degrees(matrix_angle(R[lost][:40], R_true[lost][:40])).max() < 0.1
