"""Two-bone inverse kinematics on a motion's limbs: an end joint put where it should be.

A limb is three joints, root, middle and end (shoulder, elbow, wrist; hip, knee, ankle). Its root
stays, its two bones keep their lengths, the middle joint bends to the side it bent to, and the
end joint keeps its global orientation (the watch's wrist, the foot on the floor), so only the
root's and the middle's rotations change, and the end's local rotation makes up for them. A
target near or past full reach is not met: the limb stops short, eased so it never snaps
straight: a target beyond ``EASED_FROM`` of the limb's length is missed by under a centimetre,
and a limb standing beyond it is drawn in by as much wherever its target moves at all (on
F_est's legs, which stand within 98 % of their length, by under 2 mm at the knee). A limb
straight in every frame has no side to bend to and bends to an arbitrary one.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .. import rotations as rot
from ..motion import Motion

#: How close to straight a limb may be brought (its reach over the two bones' lengths) before the
#: reach is eased: a limb pulled straight snaps from straight back to bent in one frame when its
#: target comes back within reach, so beyond this share the reach approaches full length smoothly.
EASED_FROM = 0.97


def middle_joint(root: np.ndarray, middle: np.ndarray, end: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The middle joint (T, 3) that puts the end towards ``target`` with the bones' lengths kept,
    bending to the side it bent to: in the plane of the target and the middle joint's offset from
    the limb's own line (root to end as it was). Near full reach (``EASED_FROM``) the limb stops
    short of the target; out of reach it points at it, almost straight."""
    upper = np.linalg.norm(middle - root, axis=-1, keepdims=True)
    lower = np.linalg.norm(end - middle, axis=-1, keepdims=True)
    to_target = target - root
    distance = np.linalg.norm(to_target, axis=-1, keepdims=True)
    u = to_target / np.maximum(distance, 1e-9)
    longest = upper + lower
    ease = EASED_FROM * longest
    margin = longest - ease
    eased = np.where(distance > ease, ease + margin * np.tanh((distance - ease) / np.maximum(margin, 1e-12)), distance)
    d = np.clip(eased, np.abs(upper - lower) + 1e-6, longest - 1e-6)
    line = end - root
    w = line / np.maximum(np.linalg.norm(line, axis=-1, keepdims=True), 1e-9)
    pole = _held_where_missing((middle - root) - np.sum((middle - root) * w, axis=-1, keepdims=True) * w)
    v = pole - np.sum(pole * u, axis=-1, keepdims=True) * u
    # A pole along the new line (or none in any frame) leaves no plane: any side across the line.
    across = np.cross(u, np.where(np.abs(u[..., 2:]) < 0.9, [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]))
    v = np.where(np.linalg.norm(v, axis=-1, keepdims=True) > 1e-9, v, across)
    v /= np.linalg.norm(v, axis=-1, keepdims=True)
    cos_a = np.clip((upper**2 + d**2 - lower**2) / (2 * upper * d), -1.0, 1.0)
    return root + upper * (cos_a * u + np.sqrt(1 - cos_a**2) * v)


def _held_where_missing(pole: np.ndarray) -> np.ndarray:
    """Frames of a straight limb (no bend to follow) take the bend of the nearest frame that has one."""
    valid = np.linalg.norm(pole, axis=-1) > 1e-6
    if valid.all() or not valid.any():
        return pole
    frames = np.arange(len(pole))
    nearest = np.interp(frames, frames[valid], frames[valid]).round().astype(int)
    return pole[nearest]


def reach(motion: Motion, limbs: dict[tuple[int, int, int], np.ndarray],
          transforms: tuple[np.ndarray, np.ndarray] | None = None) -> Motion:
    """``motion`` with each limb (root, middle, end joints) reaching its target (T, 3) at every
    frame where the target differs from where the end joint is. Limbs are solved on the pose as
    it was, so none may hang from another's joints. ``transforms``: the motion's
    ``global_transforms()`` where the caller already has them."""
    pos, glob = motion.global_transforms() if transforms is None else transforms
    quats = motion.local_rotations
    for (a, b, c), target in limbs.items():
        moving = np.linalg.norm(target - pos[:, c], axis=-1) > 1e-6
        if not moving.any():
            continue
        new_b = middle_joint(pos[:, a], pos[:, b], pos[:, c], target)
        turn_upper = rot.rotation_between(pos[:, b] - pos[:, a], new_b - pos[:, a])
        a_glob = turn_upper @ glob[:, a]
        old_lower = (turn_upper @ (pos[:, c] - pos[:, b])[..., None])[..., 0]
        b_glob = rot.rotation_between(old_lower, target - new_b) @ turn_upper @ glob[:, b]
        parent = glob[:, motion.skeleton.parents[a]]
        new_local = {
            a: np.swapaxes(parent, -1, -2) @ a_glob,
            b: np.swapaxes(a_glob, -1, -2) @ b_glob,
            c: np.swapaxes(b_glob, -1, -2) @ glob[:, c],  # the end keeps its orientation
        }
        quats = quats.copy()
        for joint, value in new_local.items():
            quats[moving, joint] = rot.matrix_to_quat(value[moving])
        quats[:, [a, b, c]] = rot.quat_continuous(quats[:, [a, b, c]])
    return replace(motion, local_rotations=quats)
