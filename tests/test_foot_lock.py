"""Planted feet held still (``estimation.foot_lock``), on a recorded walk made to slide."""

from dataclasses import replace

import numpy as np
import pytest
from conftest import BANDAI_DIR

from mee_addon import rotations as rot
from mee_addon.bvh import read_bvh
from mee_addon.estimation import dataset
from mee_addon.estimation.foot_lock import LEGS, MAX_PITCH_RAD, MAX_SHIFT_M, lock_feet, planted_runs
from mee_addon.motion import resample_motion
from mee_addon.retarget import retarget

TOES = [leg[3] for leg in LEGS]
LEG_JOINTS = {j for leg in LEGS for j in leg[1:]}


@pytest.fixture(scope="module")
def walk():
    return resample_motion(retarget(read_bvh(BANDAI_DIR / "dataset-1_walk_happy_002.bvh")), dataset.FPS)


def _sliding(motion, amplitude_m: float = 0.06, hz: float = 0.8):
    """The walk with its whole body swaying sideways and forwards, as F_est's errors move it: the
    stance feet slide up to 2 pi f A (30 cm/s) where the performer's stood still."""
    t = np.arange(motion.num_frames) / motion.fps
    sway = amplitude_m * np.stack([np.sin(2 * np.pi * hz * t), np.cos(2 * np.pi * hz * 1.3 * t), 0 * t], axis=-1)
    return replace(motion, root_translation=motion.root_translation + sway)


def _still_toes(motion) -> np.ndarray:
    """(T, 2) frames where the performer's toes stand still (under 10 cm/s across the floor)."""
    toes = motion.joint_positions()[:, TOES, :2]
    speed = np.linalg.norm(np.diff(toes, axis=0, prepend=toes[:1]), axis=-1) * motion.fps
    return speed < 0.1


def _stance_speed(positions: np.ndarray, planted: np.ndarray, fps: float) -> np.ndarray:
    """Horizontal toe speed (m/s) over frames inside planted runs, both feet."""
    speeds = []
    for side, toe in enumerate(TOES):
        v = np.linalg.norm(np.diff(positions[:, toe, :2], axis=0), axis=-1) * fps
        for a, b in planted_runs(planted[:, side], fps):
            speeds.append(v[a:b])
    return np.concatenate(speeds)


def test_a_sliding_walk_s_planted_toes_stand_still_and_nothing_above_the_hips_moves(walk):
    planted = _still_toes(walk)
    slid = _sliding(walk)
    locked = lock_feet(slid, planted.astype(float))
    before, after = slid.joint_positions(), locked.joint_positions()
    truth = np.median(_stance_speed(walk.joint_positions(), planted, walk.fps))
    assert np.median(_stance_speed(before, planted, walk.fps)) > 0.1 > 3 * truth
    assert np.median(_stance_speed(after, planted, walk.fps)) < max(truth, 0.02)
    upper = [j for j in range(before.shape[1]) if j not in LEG_JOINTS]
    assert np.allclose(after[:, upper], before[:, upper], atol=1e-9)  # the head stays where tracking put it
    toes = np.array(TOES)
    lift = np.abs(after[:, toes, 2] - before[:, toes, 2])
    # The slide is horizontal; only where the shift asks more of a straight leg than it has does a foot rise.
    assert np.median(lift) < 0.001 and lift.max() < 0.03
    assert np.abs(after[:, toes, :2] - before[:, toes, :2]).max() <= MAX_SHIFT_M + 0.01


def _knee_angles(positions: np.ndarray) -> np.ndarray:
    """(T, 2) each knee's bend, degrees: the angle between thigh and shin."""
    angles = []
    for hip, knee, ankle, _ in LEGS:
        thigh, shin = positions[:, knee] - positions[:, hip], positions[:, ankle] - positions[:, knee]
        cos = np.sum(thigh * shin, axis=-1) / np.linalg.norm(thigh, axis=-1) / np.linalg.norm(shin, axis=-1)
        angles.append(np.degrees(np.arccos(np.clip(cos, -1, 1))))
    return np.stack(angles, axis=-1)


def test_the_swinging_foot_carries_the_shift_without_a_jump_and_the_knees_bend_smoothly(walk):
    planted = dataset.contact_labels(walk.joint_positions(), walk.fps)  # as F_est learned them: heel strike to toe-off
    slid = _sliding(walk)
    before, after = slid.joint_positions(), lock_feet(slid, planted.astype(float)).joint_positions()
    assert np.abs(after[:, TOES, :2] - before[:, TOES, :2]).max() > 0.05  # the feet were moved
    step_before = np.linalg.norm(np.diff(before[:, TOES], axis=0), axis=-1)
    step_after = np.linalg.norm(np.diff(after[:, TOES], axis=0), axis=-1)
    assert step_after.max() < step_before.max() + 0.02  # no frame where a foot leaps to its new place
    accel = np.linalg.norm(np.diff(after[:, TOES], n=2, axis=0), axis=-1)
    assert accel.max() < 2 * np.linalg.norm(np.diff(walk.joint_positions()[:, TOES], n=2, axis=0), axis=-1).max()
    bend_before, bend_after = _knee_angles(before), _knee_angles(after)
    assert np.abs(np.diff(bend_after, axis=0)).max() < np.abs(np.diff(bend_before, axis=0)).max() + 5.0  # no snap
    assert np.abs(bend_after - bend_before).max() < 30.0


def test_a_frame_f_est_doubts_inside_a_stance_does_not_make_the_foot_step(walk):
    planted = _still_toes(walk).astype(float)
    doubted = planted.copy()
    for a, b in planted_runs(planted[:, 0] > 0.5, walk.fps, min_span_s=4 / walk.fps):
        doubted[(a + b) // 2, 0] = 0.3  # one frame in the middle of each left stance
    slid = _sliding(walk)
    clean, with_doubt = (lock_feet(slid, p).joint_positions() for p in (planted, doubted))
    assert np.median(_stance_speed(with_doubt, planted > 0.5, walk.fps)) < 0.02
    assert np.abs(with_doubt[:, TOES[0], :2] - clean[:, TOES[0], :2]).max() < 0.005


def test_a_foot_never_planted_and_a_motion_without_contacts_are_left_as_they_are(walk):
    assert np.allclose(lock_feet(walk, np.zeros((walk.num_frames, 2))).local_rotations, walk.local_rotations, atol=1e-12)
    one_frame = np.zeros((walk.num_frames, 2))
    one_frame[100:102, 0] = 1.0  # two frames: a foot passing the floor
    assert np.allclose(lock_feet(walk, one_frame).joint_positions(), walk.joint_positions(), atol=1e-9)


def test_a_foot_planted_far_from_where_the_leg_can_reach_keeps_a_whole_leg(walk):
    """Contacts F_est got wrong (a foot planted while the body runs off) cannot pull a leg apart."""
    runaway = replace(walk, root_translation=walk.root_translation + np.linspace(0, 1, walk.num_frames)[:, None] * [3.0, 0, 0])
    locked = lock_feet(runaway, np.ones((walk.num_frames, 2)))
    pos, before = locked.joint_positions(), runaway.joint_positions()
    assert np.isfinite(pos).all()
    ankles = [leg[2] for leg in LEGS]
    moved = np.linalg.norm(pos[:, ankles, :2] - before[:, ankles, :2], axis=-1)
    assert 0.05 < moved.max() <= MAX_SHIFT_M + 0.01  # held back, but only so far


def _toes_up(motion, degrees: float):
    """The walk with each foot turned toes-up about its ankle by ``degrees``, as F_est pitches its
    stance feet a few degrees off and their toes float."""
    pos, glob = motion.global_transforms()
    quats = motion.local_rotations.copy()
    for _, knee, ankle, toes in LEGS:
        across = np.cross(pos[:, toes] - pos[:, ankle], [0.0, 0.0, 1.0])
        across /= np.linalg.norm(across, axis=-1, keepdims=True)
        lift = rot.quat_to_matrix(rot.axis_angle_to_quat(across * np.radians(degrees)))
        quats[:, ankle] = rot.matrix_to_quat(np.swapaxes(glob[:, knee], -1, -2) @ lift @ glob[:, ankle])
    return replace(motion, local_rotations=quats)


def _foot_pitch(positions: np.ndarray) -> np.ndarray:
    """(T, 2) each foot's pitch, ankle to toes, degrees above the horizontal."""
    foot = positions[:, TOES] - positions[:, [leg[2] for leg in LEGS]]
    return np.degrees(np.arcsin(foot[..., 2] / np.linalg.norm(foot, axis=-1)))


def test_planted_toes_that_float_are_put_down_on_the_floor_by_the_foot_alone(walk):
    planted = dataset.contact_labels(walk.joint_positions(), walk.fps)
    truth = walk.joint_positions()
    toes_z = np.full(walk.num_frames, np.median(truth[:, TOES, 2][planted]))  # where they stand, the foot flat
    floating = _toes_up(walk, 8.0)
    held = lock_feet(floating, planted.astype(float)).joint_positions()
    down = lock_feet(floating, planted.astype(float), toes_z).joint_positions()
    float_cm = 100 * (held[:, TOES, 2] - truth[:, TOES, 2])[planted]
    assert np.median(float_cm) > 1.0  # the toes float: holding the feet still does not put them down
    assert np.median(np.abs(100 * (down[:, TOES, 2] - truth[:, TOES, 2])[planted])) < 0.3 * np.median(float_cm)
    others = [j for j in range(truth.shape[1]) if j not in TOES]
    assert np.allclose(down[:, others], held[:, others], atol=1e-9)  # only the feet turn, about the ankles
    assert np.abs(np.diff(down[:, TOES], axis=0)).max() < np.abs(np.diff(held[:, TOES], axis=0)).max() + 0.01


def test_a_foot_pitched_far_off_is_turned_no_further_than_the_cap_and_one_farther_still_not_at_all(walk):
    """A foot far off the floor has its ankle too high, not its pitch wrong: its toes are not pointed
    down to it; one further off still (on the step below a floor that rose) is left as it is."""
    planted = dataset.contact_labels(walk.joint_positions(), walk.fps)
    truth = walk.joint_positions()
    toes_z = np.full(walk.num_frames, np.median(truth[:, TOES, 2][planted]))
    turned = {}
    for degrees in (15.0, 45.0):
        floating = _toes_up(walk, degrees)
        held = lock_feet(floating, planted.astype(float)).joint_positions()
        down = lock_feet(floating, planted.astype(float), toes_z).joint_positions()
        turned[degrees] = np.abs(_foot_pitch(down) - _foot_pitch(held))[planted]
    cap = np.degrees(MAX_PITCH_RAD)
    assert np.median(turned[15.0]) > cap - 0.1 and turned[15.0].max() <= cap + 1e-6
    assert np.median(turned[45.0]) < 0.1 and turned[45.0].max() <= cap + 1e-6
