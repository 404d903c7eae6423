"""Two-bone IK on a recorded motion's limbs (``estimation.limb_ik``)."""

import numpy as np
import pytest
from conftest import BANDAI_DIR

from mee_addon import rotations as rot
from mee_addon.bvh import read_bvh
from mee_addon.estimation import dataset
from mee_addon.estimation.end_effectors import LIMB_OF_END
from mee_addon.estimation.limb_ik import EASED_FROM, reach
from mee_addon.motion import resample_motion
from mee_addon.retarget import retarget
from mee_addon.skeleton import SMPL_JOINTS

RIGHT_ARM = tuple(SMPL_JOINTS.index(f"right_{j}") for j in ("shoulder", "elbow", "wrist"))
LEFT_LEG = tuple(SMPL_JOINTS.index(f"left_{j}") for j in ("hip", "knee", "ankle"))


@pytest.fixture(scope="module")
def clip():
    return resample_motion(retarget(read_bvh(BANDAI_DIR / "dataset-2_raise-up-both-hands_normal_001.bvh")), dataset.FPS)


def _bend_side(pos, limb):
    """Which side of the root-to-end line the middle joint lies on, per frame (unit vector)."""
    a, b, c = (pos[:, j] for j in limb)
    u = (c - a) / np.linalg.norm(c - a, axis=-1, keepdims=True)
    off = (b - a) - np.sum((b - a) * u, axis=-1, keepdims=True) * u
    return off / np.linalg.norm(off, axis=-1, keepdims=True)


def test_a_wrist_moved_towards_the_shoulder_gets_there_with_the_arm_whole_and_the_hand_as_it_was(clip):
    pos, glob = clip.global_transforms()
    shoulder, elbow, wrist = RIGHT_ARM
    target = pos[:, wrist] + 0.3 * (pos[:, shoulder] - pos[:, wrist]) + [0.0, 0.03, 0.0]
    moved = reach(clip, {RIGHT_ARM: target})
    new_pos, new_glob = moved.global_transforms()
    reachable = np.linalg.norm(target - pos[:, shoulder], axis=-1) < EASED_FROM * (
        np.linalg.norm(clip.skeleton.offsets[elbow]) + np.linalg.norm(clip.skeleton.offsets[wrist]))
    assert reachable.mean() > 0.95
    assert np.abs(new_pos[reachable, wrist] - target[reachable]).max() < 1e-6
    for joint in (elbow, wrist):  # the bones keep their lengths
        assert np.allclose(np.linalg.norm(new_pos[:, joint] - new_pos[:, clip.skeleton.parents[joint]], axis=-1),
                           np.linalg.norm(clip.skeleton.offsets[joint]), atol=1e-9)
    assert np.degrees(rot.matrix_angle(new_glob[:, wrist], glob[:, wrist])).max() < 1e-5  # the watch's hand
    others = [j for j in range(len(SMPL_JOINTS)) if j not in (elbow, wrist, *range(22, 24))]
    assert np.allclose(new_pos[:, others], pos[:, others], atol=1e-9)
    # The elbow bends to the side it bent to.
    assert (np.sum(_bend_side(new_pos, RIGHT_ARM) * _bend_side(pos, RIGHT_ARM), axis=-1) > 0.5).mean() > 0.95


def test_an_arm_swung_past_the_elbow_s_side_keeps_the_elbow_on_its_side(clip):
    """The side to bend to is taken from the limb as it was (shoulder to wrist), not from the line to
    the target: from the target's line the old elbow lies on the far side once the wrist swings past
    it, and the elbow would bend backwards."""
    pos = clip.joint_positions()
    shoulder, elbow, wrist = RIGHT_ARM
    length = np.linalg.norm(pos[:, wrist] - pos[:, shoulder], axis=-1, keepdims=True)
    past = 2 * (pos[:, elbow] - pos[:, shoulder]) - (pos[:, wrist] - pos[:, shoulder])  # the wrist mirrored in the upper arm
    target = pos[:, shoulder] + 0.9 * length * past / np.linalg.norm(past, axis=-1, keepdims=True)
    new_pos = reach(clip, {RIGHT_ARM: target}).joint_positions()
    assert np.abs(new_pos[:, wrist] - target).max() < 1e-6
    assert (np.sum(_bend_side(new_pos, RIGHT_ARM) * _bend_side(pos, RIGHT_ARM), axis=-1) > 0).mean() > 0.95


def test_a_target_out_of_reach_straightens_the_limb_towards_it(clip):
    pos = clip.joint_positions()
    hip, knee, ankle = LEFT_LEG
    target = pos[:, hip] + [0.0, 0.0, -3.0]
    new_pos = reach(clip, {LEFT_LEG: target}).joint_positions()
    leg = np.linalg.norm(clip.skeleton.offsets[knee]) + np.linalg.norm(clip.skeleton.offsets[ankle])
    assert np.isfinite(new_pos).all()
    assert np.allclose(np.linalg.norm(new_pos[:, ankle] - new_pos[:, hip], axis=-1), leg, atol=1e-4)
    assert (new_pos[:, ankle, 2] < new_pos[:, hip, 2] - 0.99 * leg).all()  # pointing straight down


def test_a_target_where_the_end_already_is_changes_nothing(clip):
    pos = clip.joint_positions()
    same = reach(clip, {limb: pos[:, end] for end, limb in LIMB_OF_END.items()})
    assert np.allclose(same.local_rotations, clip.local_rotations, atol=1e-12)
