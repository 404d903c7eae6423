"""The SMPL-like skeleton and forward kinematics over the Motion type."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mee_addon.motion import Motion, rest_motion
from mee_addon.skeleton import SMPL_JOINTS, SMPL_PARENTS, smpl_like_skeleton


def test_names_and_parents_are_smpls():
    skel = smpl_like_skeleton()
    assert skel.names == SMPL_JOINTS and len(SMPL_JOINTS) == 24
    assert skel.parents[SMPL_JOINTS.index("left_wrist")] == SMPL_JOINTS.index("left_elbow")


@pytest.mark.parametrize("height", [1.50, 1.70, 1.95])
def test_stature_and_proportions(height):
    skel = smpl_like_skeleton(height)
    assert skel.stature() == pytest.approx(height)
    pos = skel.rest_positions()
    j = SMPL_JOINTS.index
    assert pos[:, 2].min() >= 0.0  # feet on the floor, nothing below it
    assert pos[j("head"), 2] == pytest.approx(0.9 * height)
    # T-pose: arms level and out to the sides, left on +X.
    arm = pos[j("left_wrist")] - pos[j("left_shoulder")]
    assert arm[0] > 0.3 * height and abs(arm[2]) < 1e-9
    # Symmetric about the sagittal plane.
    for name in SMPL_JOINTS:
        if name.startswith("left_"):
            mirrored = pos[j("right_" + name[5:])] * [-1, 1, 1]
            np.testing.assert_allclose(pos[j(name)], mirrored, atol=1e-12)
    # Toes point forward (-Y).
    assert pos[j("left_foot"), 1] < pos[j("left_ankle"), 1] - 0.08 * height


def test_forward_kinematics_of_a_bent_elbow():
    skel = smpl_like_skeleton(1.70)
    motion = rest_motion(skel, frames=2)
    quats = motion.local_rotations.copy()
    elbow = SMPL_JOINTS.index("left_elbow")
    # Bend the left elbow 90 degrees forward (about +Z turns +X towards +Y; we want -Y).
    quats[1, elbow] = Rotation.from_euler("z", -90, degrees=True).as_quat()
    bent = Motion(skel, 30.0, motion.root_translation, quats)
    pos = bent.joint_positions()
    wrist = SMPL_JOINTS.index("left_wrist")
    forearm = np.linalg.norm(skel.offsets[wrist])
    np.testing.assert_allclose(pos[1, wrist], pos[1, elbow] + [0, -forearm, 0], atol=1e-12)
    np.testing.assert_allclose(pos[0], skel.rest_positions(), atol=1e-12)


def test_motion_checks_its_shapes():
    skel = smpl_like_skeleton()
    with pytest.raises(ValueError, match="rotations"):
        Motion(skel, 30.0, np.zeros((5, 3)), np.zeros((5, 23, 4)))
    assert SMPL_PARENTS[0] == -1
