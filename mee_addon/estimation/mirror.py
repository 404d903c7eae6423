"""The mirror image of a performer: reflected in the world's x = 0 plane, left and right exchanged.

Reflecting a motion is not only negating x and swapping sides. The archive's skeleton turns
some bones about their own axis by a fixed amount in every frame, and not alike on both sides
(the spine's first joint about 90°, which the chest turns back; the left collar -85° and the
right +82°): a twist that moves no joint, and so is the rig's convention, not the motion. The
plain reflection M L M of each local rotation carries the right collar's +82° to the left, where
no recorded frame has it, so a mirrored training window taught rotations in a convention F_est
never meets, and an estimate of a mirror image could not be brought back. ``convention_twists``
measures, per joint, the turn about its bone that puts the reflection back in the recorded
convention (from the mean local rotations, where a twist is a constant: 180° at the spine's
first joint, whose +90° the reflection made -90°, and 170° at the collars); with it a mirror image
is a performer like the recorded one, left-handed, which training can show F_est
(``windows.WindowSource.augmented``) and inference can average with the take itself
(``Estimator(mirror=True)``).

With C_j the twist of joint j and p its parent, a local rotation L_j becomes
C_p^T (M L_m(j) M) C_j, so a global rotation G_j becomes M G_m(j) M C_j: the twists cancel
along the chain and each joint keeps only its own.
"""

from __future__ import annotations

from dataclasses import replace

import torch

from .. import rotations_torch as rt
from ..motion import Motion
from ..skeleton import SMPL_JOINTS, SMPL_PARENTS

#: The joint each joint becomes in the mirror image (left and right exchanged).
MIRROR = [SMPL_JOINTS.index(n.replace("left", "@").replace("right", "left").replace("@", "right")) for n in SMPL_JOINTS]
#: The reflection's matrix M, as the signs it puts on a vector's axes.
FLIP = torch.tensor([-1.0, 1.0, 1.0])
#: The parent of each joint, -1 for the root.
PARENTS = torch.tensor(SMPL_PARENTS)


def mirror_vectors(vec: torch.Tensor) -> torch.Tensor:
    """Positions or accelerations (..., 3) in the mirror: x negated."""
    return vec * FLIP.to(vec.dtype)


def reflect_rotations(rot: torch.Tensor) -> torch.Tensor:
    """Rotation matrices (..., 3, 3) reflected: M R M, a proper rotation again."""
    signs = FLIP.to(rot.dtype)
    return rot * signs[:, None] * signs[None, :]


def _skew(axis: torch.Tensor) -> torch.Tensor:
    """The matrix K with K v = axis x v."""
    k = torch.zeros(3, 3, dtype=axis.dtype)
    k[0, 1], k[0, 2], k[1, 2] = -axis[2], axis[1], -axis[0]
    return k - k.T


def _parent_twists(twists: torch.Tensor, joints: int, dtype: torch.dtype) -> torch.Tensor:
    """C_p for each of the first ``joints`` joints (J, 3, 3), the identity above the root."""
    return torch.cat([torch.eye(3, dtype=dtype)[None], twists[PARENTS[1:joints]].to(dtype)])


def bone_axes(offsets: torch.Tensor) -> torch.Tensor:
    """Per joint (J, 3), the unit axis a twist of it turns about: its one child's bone, or where
    it has several children or none, its own bone from its parent (the root's is unused). A joint
    on the body's midline turns about an axis in the mirror plane (x = 0), as its twist must for
    the mirror image of the mirror image to be the motion again."""
    joints = len(offsets)
    axes = torch.zeros(joints, 3, dtype=offsets.dtype)
    for j in range(1, joints):
        children = [c for c in range(joints) if SMPL_PARENTS[c] == j]
        bone = (offsets[children[0]] if len(children) == 1 else offsets[j]).clone()
        if MIRROR[j] == j:
            bone[0] = 0.0
        axes[j] = bone / bone.norm()
    return axes


def convention_twists(local: torch.Tensor, offsets: torch.Tensor) -> torch.Tensor:
    """Per joint (J, 3, 3), the twist C_j about its bone (``bone_axes``) that makes the mirror
    image's mean local rotations the recorded ones', from local rotations (N, J, 3, 3) of any
    number of frames and the skeleton's offsets (J, 3). The midline and left joints are solved
    so; each right joint's twist is its left partner's reflected (C_m(j) = M C_j^T M), so that
    mirroring twice gives the motion back."""
    q = rt.nearest_rotation(local.double().mean(0))
    axes = bone_axes(offsets.double())
    joints = len(q)
    twists = torch.eye(3, dtype=torch.float64).repeat(joints, 1, 1)
    for j in range(1, joints):
        if "right" in SMPL_JOINTS[j]:
            twists[j] = reflect_rotations(twists[MIRROR[j]].T)
            continue
        # The twist maximising trace(Q_j^T C_p^T (M Q_m M) R(b, theta)): a cos + b sin + c in theta.
        a = q[j].T @ twists[SMPL_PARENTS[j]].T @ reflect_rotations(q[MIRROR[j]])
        b = axes[j]
        theta = torch.atan2(torch.trace(a @ _skew(b)), torch.trace(a) - b @ a @ b)
        twists[j] = rt.axis_angle_to_matrix(b * theta)
    return twists.to(local.dtype)


def mirror_local(local: torch.Tensor, twists: torch.Tensor) -> torch.Tensor:
    """Local rotations (..., J, 3, 3) of the mirror image, the root's in world axes: C_p^T (M L_m M) C_j."""
    joints = local.shape[-3]
    parent = _parent_twists(twists, joints, local.dtype)
    return parent.transpose(-1, -2) @ reflect_rotations(local[..., MIRROR[:joints], :, :]) @ twists[:joints].to(local.dtype)


def mirror_offsets(offsets: torch.Tensor, twists: torch.Tensor) -> torch.Tensor:
    """Rest offsets (..., J, 3) of the mirror image's skeleton, each in its parent's twisted frame."""
    joints = offsets.shape[-2]
    parent = _parent_twists(twists, joints, offsets.dtype)
    return (parent.transpose(-1, -2) @ mirror_vectors(offsets[..., MIRROR[:joints], :])[..., None])[..., 0]


def mirror_sensors(head_pos: torch.Tensor, head_rot: torch.Tensor, wrist_rot: torch.Tensor, wrist_acc: torch.Tensor,
                   twists: torch.Tensor, head: int, wrists: tuple[int, int]) -> tuple[torch.Tensor, ...]:
    """F_est's inputs (``features.input_features``' layout) as the mirror image's sensors would
    read them: the head reflected, each wrist's watch the other wrist's reflected, each in the
    recorded convention (G_j becomes M G_m(j) M C_j)."""
    swap = [1, 0]
    dtype = head_rot.dtype
    return (mirror_vectors(head_pos), reflect_rotations(head_rot) @ twists[head].to(dtype),
            reflect_rotations(wrist_rot[..., swap, :, :]) @ twists[list(wrists)].to(dtype),
            mirror_vectors(wrist_acc[..., swap, :]))


def unmirror_estimate(root: torch.Tensor, local: torch.Tensor, contact_logits: torch.Tensor,
                      twists: torch.Tensor) -> tuple[torch.Tensor, ...]:
    """An estimate of the mirror image ((..., 3) world root, (..., J, 3, 3) local rotations with the
    root's in world axes, (..., 2) left/right foot contacts) brought back to the performer:
    ``mirror_local`` undone, L_m(j) = M C_p L'_j C_j^T M."""
    joints = local.shape[-3]
    parent = _parent_twists(twists, joints, local.dtype)
    back = reflect_rotations(parent @ local @ twists[:joints].to(local.dtype).transpose(-1, -2))
    return mirror_vectors(root), back[..., MIRROR[:joints], :, :], contact_logits.flip(-1)


def unmirror_ends(ends: torch.Tensor) -> torch.Tensor:
    """F_ee's ends of the mirror image ((..., 4, 3) world, ``skeleton.END_EFFECTORS``' order:
    left and right wrists, left and right ankles) brought back to the performer."""
    return mirror_vectors(ends)[..., [1, 0, 3, 2], :]


def mirror_motion(motion: Motion, twists: torch.Tensor) -> Motion:
    """A whole motion's mirror image on the SMPL-like skeleton: the same performance done
    left-handed, each joint's rotation in the rig's convention."""
    local = mirror_local(rt.quat_to_matrix(torch.tensor(motion.local_rotations)), twists.double())
    offsets = mirror_offsets(torch.tensor(motion.skeleton.offsets), twists.double())
    return Motion(replace(motion.skeleton, offsets=offsets.numpy()), motion.fps,
                  mirror_vectors(torch.tensor(motion.root_translation)).numpy(), rt.matrix_to_quat(local).numpy())
