"""Retargeting real Bandai Namco clips and a CMU-layout file onto the SMPL-like skeleton."""

import numpy as np
import pytest
from conftest import BANDAI_CLIPS

from mee_addon import rotations as rot
from mee_addon.bvh import read_bvh, write_bvh
from mee_addon.errors import InputError
from mee_addon.motion import Motion
from mee_addon.retarget import BANDAI_NAMCO_MAP, CMU_MAP, retarget
from mee_addon.skeleton import SMPL_JOINTS, SMPL_PARENTS, Skeleton


def _mapped_errors_cm(clip, motion, joint_map):
    """Per mapped joint, the worst distance (cm) to the source's own forward kinematics.

    Both sides are scaled to the same stature first, as a user comparing two rigs would.
    """
    src, _ = clip.global_transforms()
    ours = motion.joint_positions()
    errors = {}
    for target, source in joint_map.items():
        if source:
            d = ours[:, SMPL_JOINTS.index(target)] - src[:, clip.names.index(source)]
            errors[target] = 100 * np.linalg.norm(d, axis=-1).max()
    return errors


@pytest.mark.parametrize("path", BANDAI_CLIPS, ids=lambda p: p.stem)
def test_bandai_clips_keep_every_mapped_joint_within_2cm(path):
    clip = read_bvh(path)
    motion = retarget(clip)
    errors = _mapped_errors_cm(clip, motion, BANDAI_NAMCO_MAP)
    assert max(errors.values()) < 2.0, errors
    assert motion.fps == pytest.approx(30.0, rel=1e-3)
    assert 1.3 < motion.skeleton.stature() < 2.1


def test_height_scaling_scales_positions_but_not_poses(demo_clip):
    motion = retarget(demo_clip)
    tall = retarget(demo_clip, height_m=1.90)
    assert tall.skeleton.stature() == pytest.approx(1.90)
    factor = 1.90 / motion.skeleton.stature()
    np.testing.assert_allclose(tall.joint_positions(), motion.joint_positions() * factor, atol=1e-9)


def test_walking_performer_faces_where_they_walk(demo_clip):
    motion = retarget(demo_clip)
    _, world = motion.global_transforms()
    facing = -world[:, 0, :, 1]  # the T-pose faces -Y
    velocity = np.diff(motion.root_translation, axis=0)
    speed = np.linalg.norm(velocity[:, :2], axis=-1)
    agreement = np.sum(facing[1:, :2] * velocity[:, :2], axis=-1).sum() / speed.sum()
    assert agreement > 0.9
    # The left hip is on the performer's left: +X in the pelvis frame.
    left = motion.joint_positions()[:, 1] - motion.joint_positions()[:, 0]
    assert np.einsum("tij,ti->tj", world[:, 0], left)[:, 0].mean() > 0.03


def test_feet_stay_on_the_floor_side(demo_clip):
    pos = retarget(demo_clip).joint_positions()
    assert pos[:, :, 2].min() > -0.05
    assert pos[:, SMPL_JOINTS.index("head"), 2].min() > 1.2


CMU_TREE = [
    ("Hips", None, "pelvis"), ("LHipJoint", "Hips", None), ("LeftUpLeg", "LHipJoint", "left_hip"),
    ("LeftLeg", "LeftUpLeg", "left_knee"), ("LeftFoot", "LeftLeg", "left_ankle"), ("LeftToeBase", "LeftFoot", "left_foot"),
    ("RHipJoint", "Hips", None), ("RightUpLeg", "RHipJoint", "right_hip"), ("RightLeg", "RightUpLeg", "right_knee"),
    ("RightFoot", "RightLeg", "right_ankle"), ("RightToeBase", "RightFoot", "right_foot"),
    ("LowerBack", "Hips", "spine1"), ("Spine", "LowerBack", "spine2"), ("Spine1", "Spine", "spine3"),
    ("Neck", "Spine1", None), ("Neck1", "Neck", "neck"), ("Head", "Neck1", "head"),
    ("LeftShoulder", "Spine1", "left_collar"), ("LeftArm", "LeftShoulder", "left_shoulder"),
    ("LeftForeArm", "LeftArm", "left_elbow"), ("LeftHand", "LeftForeArm", "left_wrist"),
    ("LeftFingerBase", "LeftHand", "left_hand"), ("LeftHandIndex1", "LeftFingerBase", None), ("LThumb", "LeftHand", None),
    ("RightShoulder", "Spine1", "right_collar"), ("RightArm", "RightShoulder", "right_shoulder"),
    ("RightForeArm", "RightArm", "right_elbow"), ("RightHand", "RightForeArm", "right_wrist"),
    ("RightFingerBase", "RightHand", "right_hand"), ("RightHandIndex1", "RightFingerBase", None), ("RThumb", "RightHand", None),
]


def _cmu_layout_file(tmp_path, source: Motion):
    """A 31-joint CMU-layout BVH carrying ``source``'s pose, written by our own writer.

    Its zero pose is the T-pose with arms along the bones, as CMU's is, and the extra
    joints (LHipJoint, Neck, fingers) hold still, as they do in the CMU files.
    """
    names = [n for n, _, _ in CMU_TREE]
    parents = [-1 if p is None else names.index(p) for _, p, _ in CMU_TREE]
    rest = source.skeleton.rest_positions()
    anchor = {}
    for i, (_, _, smpl) in enumerate(CMU_TREE):
        if smpl:
            anchor[i] = rest[SMPL_JOINTS.index(smpl)]
        else:  # between its parent and child, or a short stub past a leaf
            anchor[i] = anchor[parents[i]] + np.array([0.0, 0.0, 0.02]) * (i % 2)
    offsets = np.array([anchor[i] - (anchor[p] if p >= 0 else 0) for i, p in enumerate(parents)])
    world = source.global_transforms()[1]
    local = np.tile(np.eye(3), (source.num_frames, len(names), 1, 1))
    glob = np.empty_like(local)
    for i, (_, _, smpl) in enumerate(CMU_TREE):
        p = parents[i]
        glob[:, i] = world[:, SMPL_JOINTS.index(smpl)] if smpl else glob[:, p]
        local[:, i] = glob[:, i] if p < 0 else np.swapaxes(glob[:, p], -1, -2) @ glob[:, i]
    cmu = Motion(Skeleton(tuple(names), tuple(parents), offsets), source.fps, source.root_translation, rot.matrix_to_quat(local))
    path = tmp_path / "cmu_like.bvh"
    write_bvh(path, cmu, order="ZYX")
    return path


def test_cmu_layout_is_detected_and_retargeted_within_2cm(tmp_path, demo_clip):
    path = _cmu_layout_file(tmp_path, retarget(demo_clip))
    clip = read_bvh(path)
    assert len(clip.names) == 31
    motion = retarget(clip)
    errors = _mapped_errors_cm(clip, motion, CMU_MAP)
    assert max(errors.values()) < 2.0, errors


def test_unknown_skeleton_names_the_joints_it_could_not_map():
    renamed = read_bvh("renamed.bvh", BANDAI_CLIPS[0].read_text().replace("UpperLeg_L", "LegUp_L"))
    with pytest.raises(InputError) as err:
        retarget(renamed)
    message = str(err.value)
    assert "UpperLeg_L" in message and "LegUp_L" in message and "joint map" in message


def test_custom_map_with_a_missing_joint_is_refused(demo_clip):
    bad = dict(BANDAI_NAMCO_MAP, left_knee="Knee_L")
    with pytest.raises(InputError, match="Knee_L"):
        retarget(demo_clip, bad)


def test_parents_of_the_skeleton_are_smpl_parents(demo_clip):
    assert retarget(demo_clip).skeleton.parents == SMPL_PARENTS


def test_our_own_bvh_export_comes_back_unchanged(tmp_path, demo_clip):
    motion = retarget(demo_clip)
    write_bvh(tmp_path / "ours.bvh", motion)
    again = retarget(read_bvh(tmp_path / "ours.bvh"))
    np.testing.assert_allclose(again.joint_positions(), motion.joint_positions(), atol=1e-4)
