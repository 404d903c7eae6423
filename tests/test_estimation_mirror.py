"""The mirror image's algebra (``estimation.mirror``): exact inverses, and twists that follow a rig's convention."""

import math

import pytest
import torch

from mee_addon import rotations_torch as rt
from mee_addon.bvh import read_bvh
from mee_addon.data import DEMO_BVH
from mee_addon.estimation.mirror import (
    MIRROR,
    bone_axes,
    convention_twists,
    mirror_local,
    mirror_offsets,
    reflect_rotations,
    unmirror_estimate,
)
from mee_addon.retarget import retarget
from mee_addon.skeleton import SMPL_JOINTS, SMPL_PARENTS


@pytest.fixture(scope="module")
def demo() -> tuple[torch.Tensor, torch.Tensor]:
    """The demo clip's local rotations (T, 24, 3, 3) and offsets (24, 3), in the archive rig's convention."""
    motion = retarget(read_bvh(DEMO_BVH))
    return rt.quat_to_matrix(torch.tensor(motion.local_rotations)), torch.tensor(motion.skeleton.offsets)


def test_the_mirror_image_of_the_mirror_image_is_the_motion(demo):
    local, offsets = demo
    twists = convention_twists(local, offsets)
    once = mirror_local(local, twists)
    assert (once - local).abs().max() > 0.5  # the mirror image is another motion
    assert torch.allclose(mirror_local(once, twists), local, atol=1e-9)
    assert torch.allclose(mirror_offsets(mirror_offsets(offsets, twists), twists), offsets, atol=1e-12)
    root = torch.randn(len(local), 3, dtype=local.dtype)
    contacts = torch.randn(len(local), 2, dtype=local.dtype)
    reflected_root = root * torch.tensor([-1.0, 1.0, 1.0], dtype=local.dtype)
    back_root, back_local, back_contacts = unmirror_estimate(reflected_root, once, contacts.flip(-1), twists)
    assert torch.allclose(back_local, local, atol=1e-9)  # unmirroring undoes mirror_local
    assert torch.allclose(back_root, root) and torch.equal(back_contacts, contacts)


def test_a_midline_joint_turns_about_an_axis_in_the_mirror_plane(demo):
    _, offsets = demo
    tilted = offsets.clone()
    tilted[SMPL_JOINTS.index("spine3"), 0] = 0.02  # a rig whose chest leans 1 cm to one side
    axes = bone_axes(tilted)
    for name in ("spine1", "spine2", "spine3", "neck", "head"):
        assert axes[SMPL_JOINTS.index(name), 0] == 0.0, name


def test_a_rig_turned_at_one_collar_gets_that_turn_in_its_twist(demo):
    """Another rig, the same motion: the left collar's frame turned 40 degrees about its bone (its
    child's rotations turned back, so no joint moves). The measured twist of that collar takes the
    turn, its partner's the reflection, and every other joint's twist is the same."""
    local, offsets = demo
    collar = SMPL_JOINTS.index("left_collar")
    axis = bone_axes(offsets)[collar]
    turn = rt.axis_angle_to_matrix(axis * math.radians(40.0))
    turned = local.clone()
    turned[:, collar] = local[:, collar] @ turn
    for child in (j for j, p in enumerate(SMPL_PARENTS) if p == collar):
        turned[:, child] = turn.T @ local[:, child]
    before, after = convention_twists(local, offsets), convention_twists(turned, offsets)
    assert torch.allclose(after[collar], before[collar] @ turn, atol=1e-9)
    assert torch.allclose(after[MIRROR[collar]], reflect_rotations((before[collar] @ turn).T), atol=1e-9)
    others = [j for j in range(len(local[0])) if j not in (collar, MIRROR[collar])]
    assert torch.allclose(after[others], before[others], atol=1e-9)
