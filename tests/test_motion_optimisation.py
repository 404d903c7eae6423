"""F_opt on a known motion: a wrong arm pulled back to where the camera saw the wrist, the
rest of the take left exactly as estimated, an animator's marker trusted above detections,
and a window that cannot be fitted kept at the estimate."""

from pathlib import Path

import numpy as np
import pytest

from mee_addon.bvh import read_bvh
from mee_addon.estimation.dataset import contact_labels
from mee_addon.motion import Motion
from mee_addon.optimisation.benchmark import bent_elbow, stick_camera_cues
from mee_addon.optimisation.cues import USER_WEIGHT
from mee_addon.optimisation.manifold_checkpoint import load_manifold
from mee_addon.optimisation.model_clock import refine_at_any_rate
from mee_addon.optimisation.refine import RefineSettings, refine_motion
from mee_addon.retarget import retarget
from mee_addon.skeleton import SMPL_JOINTS

CLIP = Path(__file__).parent / "data" / "bandai" / "dataset-2_walk-turn-left_active_005.bvh"
WRIST = SMPL_JOINTS.index("right_wrist")
FOCAL = 290.0


@pytest.fixture(scope="module")
def manifold():
    return load_manifold()[0]


@pytest.fixture(scope="module")
def truth() -> Motion:
    return retarget(read_bvh(CLIP))


def _wrist_error(motion: Motion, truth: Motion, frames) -> float:
    return float(np.linalg.norm(motion.joint_positions()[frames, WRIST] - truth.joint_positions()[frames, WRIST], axis=-1).mean())


def test_the_wrist_moves_to_its_keypoints_and_the_frames_without_any_keep_the_estimate(manifold, truth):
    estimate = bent_elbow(truth)
    seen = np.arange(20, 60)
    cues = stick_camera_cues(truth, seen, points=(1, 3))
    contact = contact_labels(truth.joint_positions(), truth.fps).astype(float)
    result = refine_motion(manifold, estimate, contact, cues)
    refined = result.applied(estimate)
    before, after = _wrist_error(estimate, truth, seen), _wrist_error(refined, truth, seen)
    assert before > 0.08 and after < 0.5 * before, f"wrist error {100 * before:.1f} -> {100 * after:.1f} cm"
    assert result.summary["reprojection_px_end"] < 0.3 * result.summary["reprojection_px_start"]
    assert not result.summary["diverged_windows"]
    # Windows that hold no keypoint are the estimate exactly, whatever the manifold would make of them.
    far = np.arange(130, truth.num_frames)
    assert np.array_equal(refined.root_translation[far], estimate.root_translation[far])
    assert np.array_equal(refined.local_rotations[far], estimate.local_rotations[far])
    # No seam where the optimised stretch fades out: frame-to-frame motion stays that of the estimate.
    step = np.linalg.norm(np.diff(refined.joint_positions()[:, WRIST], axis=0), axis=-1)
    assert step.max() < np.linalg.norm(np.diff(estimate.joint_positions()[:, WRIST], axis=0), axis=-1).max() + 0.02


def test_the_refined_body_moves_as_smoothly_as_the_performer_did(manifold, truth):
    """The decoder's output, moved far, jitters from frame to frame; the change it makes is smoothed."""
    estimate = bent_elbow(truth)
    seen = np.arange(20, 60)
    contact = contact_labels(truth.joint_positions(), truth.fps).astype(float)

    def acceleration(motion: Motion) -> float:  # mean over the body's joints and the seen frames, m/s^2
        return float(np.linalg.norm(np.diff(motion.joint_positions(), 2, axis=0), axis=-1)[seen].mean() * motion.fps**2)

    cues = stick_camera_cues(truth, seen, points=(1, 3))
    refined = refine_motion(manifold, estimate, contact, cues).applied(estimate)
    raw = refine_motion(manifold, estimate, contact, cues, RefineSettings(change_smooth_frames=0)).applied(estimate)
    assert acceleration(refined) < 1.1 * acceleration(truth) < acceleration(raw), (
        f"{acceleration(refined):.1f} m/s^2 smoothed, {acceleration(raw):.1f} not, the performer's {acceleration(truth):.1f}")
    assert _wrist_error(refined, truth, seen) <= _wrist_error(raw, truth, seen) + 0.005


def test_a_marker_the_animator_set_outweighs_the_detections_around_it(manifold, truth):
    seen = np.arange(20, 60)
    cues = stick_camera_cues(truth, seen, points=(1, 3))
    # The animator drags frame 40's hand (its wrist and centre markers) 40 pixels to the right;
    # detections elsewhere stay.
    frame = 40
    for point in (1, 3):
        moved = cues.rays[frame, point] + np.array([40.0 / FOCAL, 0.0, 0.0])
        cues.rays[frame, point] = moved / np.linalg.norm(moved)
        cues.weight[frame, point] = USER_WEIGHT
    contact = contact_labels(truth.joint_positions(), truth.fps).astype(float)
    refined = refine_motion(manifold, truth, contact, cues).applied(truth)
    d = np.einsum("ji,j->i", cues.R_wc[frame], refined.joint_positions()[frame, WRIST] - cues.p_wc[frame])
    start = np.einsum("ji,j->i", cues.R_wc[frame], truth.joint_positions()[frame, WRIST] - cues.p_wc[frame])
    shift_px = FOCAL * (d[0] / d[2] - start[0] / start[2])
    assert shift_px > 20.0, f"the wrist's projection moved {shift_px:.1f} px of 40"


def test_a_window_that_cannot_be_fitted_keeps_the_estimate_and_is_reported(manifold, truth):
    estimate = bent_elbow(truth)
    cues = stick_camera_cues(truth, np.arange(20, 60), points=(1, 3))
    contact = contact_labels(truth.joint_positions(), truth.fps).astype(float)
    result = refine_motion(manifold, estimate, contact, cues, RefineSettings(max_change_m=0.001))
    assert result.summary["diverged_windows"]
    assert not result.root.any() and not result.rotation.any()


def test_a_60_fps_take_is_optimised_on_the_manifolds_30_fps_clock(manifold, truth):
    at60 = Motion(truth.skeleton, 60.0, np.repeat(truth.root_translation, 2, 0), np.repeat(truth.local_rotations, 2, 0))
    estimate = bent_elbow(at60)
    seen = np.arange(40, 120)
    cues = stick_camera_cues(at60, seen, points=(1, 3))
    contact = contact_labels(at60.joint_positions(), 60.0).astype(float)
    result = refine_at_any_rate(manifold, estimate, contact, cues)
    assert result.summary["optimised_at_fps"] == 30.0 and result.root.shape == (at60.num_frames, 3)
    assert _wrist_error(result.applied(estimate), at60, seen) < 0.5 * _wrist_error(estimate, at60, seen)


def test_another_cameras_3d_joints_on_its_own_clock_and_axes_pull_the_arm_back(manifold, truth, tmp_path):
    from mee_addon.optimisation.cues import POINTS, WristCues
    from mee_addon.optimisation.third_person import read_third_person
    from mee_addon.rotations import axis_angle_to_quat, quat_to_matrix

    estimate = bent_elbow(truth)
    pos = truth.joint_positions()[:, :22]
    # A pose estimator 3 m away: its own axes (turned 70 degrees and tilted), its own origin,
    # 2 cm of noise, a clock 0.4 s ahead of the head video's, frames 30-90 of the take only.
    R = quat_to_matrix(axis_angle_to_quat(np.array([0.3, 0.1, 1.2])))
    rng = np.random.default_rng(4)
    frames = np.arange(30, 90)
    seen = (pos[frames] - [0.0, 3.0, 0.0]) @ R + rng.normal(0, 0.02, (len(frames), 22, 3))
    np.savez(tmp_path / "third_person.npz", joint_names=np.array(SMPL_JOINTS[:22]), positions=seen,
             time_s=frames / truth.fps + 0.4, offset_s=np.array(0.4))
    third = read_third_person(tmp_path / "third_person.npz", truth.num_frames, truth.fps, estimate.joint_positions())
    assert third.frames_with_cue.sum() == len(frames) and third.frames_with_cue[frames].all()
    assert np.abs(third.camera_R - R).max() < 0.05  # the camera's axes found from the estimate alone
    no_keypoints = WristCues(np.zeros((truth.num_frames, len(POINTS), 3)), np.zeros((truth.num_frames, len(POINTS))),
                             np.broadcast_to(np.eye(3), (truth.num_frames, 3, 3)), np.zeros((truth.num_frames, 3)), FOCAL)
    contact = contact_labels(truth.joint_positions(), truth.fps).astype(float)
    result = refine_motion(manifold, estimate, contact, no_keypoints, third=third)
    before, after = _wrist_error(estimate, truth, frames), _wrist_error(result.applied(estimate), truth, frames)
    assert after < 0.5 * before, f"wrist error {100 * before:.1f} -> {100 * after:.1f} cm"


def test_a_third_person_file_with_the_wrong_arrays_is_refused_naming_it(tmp_path, truth):
    from mee_addon.errors import InputError
    from mee_addon.optimisation.third_person import read_third_person

    np.savez(tmp_path / "third_person.npz", joint_names=np.array(["pelvis", "nose"]), positions=np.zeros((3, 2, 3)),
             time_s=np.arange(3.0), offset_s=np.array(0.0))
    with pytest.raises(InputError) as err:
        read_third_person(tmp_path / "third_person.npz", truth.num_frames, truth.fps, truth.joint_positions())
    assert "third_person.npz" in str(err.value) and "'nose'" in str(err.value)
