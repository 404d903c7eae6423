"""The calibration protocol as F_est's training clips: the swing's raised hands are there, the
session leads into the clip it was built on, and no split rule takes a session for an archive clip."""

import numpy as np
from conftest import BANDAI_DIR

from mee_addon import rotations as rot
from mee_addon.bvh import read_bvh
from mee_addon.estimation import dataset
from mee_addon.estimation.protocol_clips import LEAD_OUT_S, clip_motion, protocol_sessions, rig_turns, turned
from mee_addon.motion import Motion, resample_motion
from mee_addon.protocol import SWINGS
from mee_addon.retarget import retarget
from mee_addon.skeleton import SMPL_JOINTS, WRISTS
from mee_addon.synth.timeline import PERFORMANCE_START_S, SEGMENTS

J = SMPL_JOINTS.index


def _positions(sessions: dataset.MotionSet, clip: int) -> np.ndarray:
    return clip_motion(sessions, clip).joint_positions()


def test_each_session_raises_both_hands_above_the_shoulders_in_every_swing_and_not_while_standing_still(demo_motion_set):
    data, _ = demo_motion_set
    sessions = protocol_sessions(data, 2, seed=1)
    assert sessions.names == ["protocol-000", "protocol-001"]
    assert [dataset.validation_set(n) for n in sessions.names] == [None, None]
    assert dataset.clip_styles(sessions.names) == []
    s0, s1 = SEGMENTS["swing"]
    peaks = np.round((s0 + (s1 - s0) * (np.arange(SWINGS) + 0.5) / SWINGS) * dataset.FPS).astype(int)
    still = np.arange(round((SEGMENTS["still"][0] + 2.0) * dataset.FPS), round(SEGMENTS["still"][1] * dataset.FPS))
    for clip in range(2):
        pos = _positions(sessions, clip)
        for side in ("left", "right"):
            above = pos[:, J(f"{side}_wrist"), 2] - pos[:, J(f"{side}_shoulder"), 2]
            assert (above[peaks] > 0.0).all(), (side, above[peaks])
            assert (np.linalg.norm(pos[peaks, J(f"{side}_wrist")] - pos[peaks, J("head")], axis=-1) < 0.4).all()
            assert (above[still] < -0.3).all()
    # Two sessions of one clip sway differently.
    assert not np.allclose(sessions.root[: sessions.starts[1]], sessions.root[sessions.starts[1]:])


def test_a_session_ends_in_the_first_seconds_of_its_clip(demo_motion_set):
    data, motion = demo_motion_set
    sessions = protocol_sessions(data, 1, seed=0)
    lead_out = int(LEAD_OUT_S * dataset.FPS)
    assert sessions.starts[-1] == round(PERFORMANCE_START_S * dataset.FPS) + lead_out
    last = sessions.quats[-1, 1:]
    truth = motion.local_rotations[lead_out - 1, 1:]
    assert np.degrees(rot.quat_angle(last, truth)).max() < 1e-3
    assert np.isfinite(sessions.wrist_acc).all() and sessions.contacts[-lead_out:].any()


def test_sessions_join_the_training_clips_after_them(demo_motion_set):
    data, _ = demo_motion_set
    sessions = protocol_sessions(data, 2, seed=0)
    both = data.joined(sessions)
    assert both.names == ["demo", "protocol-000", "protocol-001"]
    assert both.starts[-1] == data.starts[-1] + sessions.starts[-1]
    again = both.subset(np.array([2]))
    assert np.array_equal(again.quats, sessions.subset(np.array([1])).quats)
    assert np.array_equal(again.offsets, sessions.offsets[1:])


def _short_armed(data: dataset.MotionSet, scale: float) -> dataset.MotionSet:
    """``data`` performed by a body whose right forearm and hand are ``scale`` times as long."""
    offsets = data.offsets.copy()
    for joint in ("right_elbow", "right_wrist"):
        offsets[:, J(joint)] *= scale
    return dataset.MotionSet(["short-armed"], data.starts, offsets, data.root, data.quats, data.wrist_acc, data.contacts)


def test_a_performer_whose_arm_cannot_reach_the_marks_is_passed_over_for_another(demo_motion_set):
    data, _ = demo_motion_set
    short = _short_armed(data, 0.3)
    both = short.joined(data)
    sessions = protocol_sessions(both, 2, seed=0)
    assert sessions.names == ["protocol-000", "protocol-001"]
    assert np.array_equal(sessions.offsets, np.repeat(data.offsets, 2, axis=0))
    try:
        protocol_sessions(short, 1, seed=0)
    except ValueError as error:
        assert "too few of the training performers" in str(error) and "short-armed" in str(error)
    else:
        raise AssertionError("a set of performers the protocol cannot fit made sessions")


def _archive_clip() -> Motion:
    """A recorded clip (CC BY-NC 4.0, see tests/data/bandai), in the archive rig's convention."""
    return resample_motion(retarget(read_bvh(BANDAI_DIR / "dataset-2_walk-turn-left_active_005.bvh")), dataset.FPS)


def test_turning_bones_about_themselves_moves_no_joint_and_no_sensor():
    clip = _archive_clip()
    turns = rig_turns(clip)
    assert np.degrees(rot.quat_angle(turns[J("left_hip")], np.array([0.0, 0.0, 0.0, 1.0]))) > 150  # the rig's half turn
    again = Motion(clip.skeleton, clip.fps, clip.root_translation, turned(clip.local_rotations, turns))
    assert np.abs(again.joint_positions() - clip.joint_positions()).max() < 1e-9
    sensors = [J("head"), *WRISTS]
    gap = np.einsum("tjab,tjab->tj", again.global_transforms()[1][:, sensors], clip.global_transforms()[1][:, sensors])
    assert np.abs(gap - 3.0).max() < 1e-9  # the same global rotations (the trace of R1^T R2 is 3)


def test_a_session_s_protocol_turns_its_bones_as_its_archive_clip_does():
    """The synthetic performer's hips, spine and collars carry none of the archive rig's turns
    about the bones (the hips about half a turn); a session's protocol takes its clip's, so each
    joint's rotations are in one convention and the blend into the clip turns no bone about itself."""
    clip = _archive_clip()
    data = dataset.MotionSet.from_parts(["walk"], [clip.skeleton.offsets], [dataset.clip_arrays(clip)])
    session = clip_motion(protocol_sessions(data, 1, seed=0), 0)
    protocol = session.slice(0, round(SEGMENTS["blend"][0] * dataset.FPS))
    for joint in ("left_hip", "right_hip", "spine1", "left_collar", "right_collar"):
        gap = np.degrees(rot.quat_angle(rig_turns(protocol)[J(joint)], rig_turns(clip)[J(joint)]))
        assert gap < 30.0, (joint, gap)  # 155-180 degrees for the hips before sessions took their clip's turns
    hip = J("left_hip")
    steps = np.degrees(rot.quat_angle(session.local_rotations[1:, hip], session.local_rotations[:-1, hip]))
    assert steps.max() < 15.0, steps.max()  # no half turn within the blend
