"""The calibration protocol as training clips, because every take opens with it and no
motion-capture clip holds it.

A take begins with supplement 3.2's protocol: a T-pose, the camera carried to the board's
marks, ten seconds of standing still and arm swings that bring both hands in front of the
head camera. The swing is where the camera sees the hands best, so it is where keypoints are
detected and where the animator's correction loop starts from F_est's guess. A model trained
only on the archive's performances guessed the swing's wrists 20 cm low (run D: 237 pixels
off the detection on the keypoint test's take, against 15 for the first recipe's model),
further than F_opt's keypoint term can pull them back.

So training adds the protocol as the synthetic performer plays it (``synth.protocol``),
performed by the training performer from a training clip's first pose, blending into that
clip's first seconds. The windows' augmentations make each session another body, handedness
and pace. The clips are named ``protocol-NNN`` so that no split rule mistakes them for an
archive clip.

The synthetic performer's rotations carry none of the archive rig's turns of bones about
themselves (the hips about half a turn, spine1 a quarter, the collars -84 degrees; weights
README, run S), which move no joint, so a session's protocol is turned into its clip's
convention before it blends into the clip. Without that, each leg's rotation targets came in
two conventions the network could not tell apart by the joints they move, and a model could
learn one leg in each, so that its mirror images (mirror averaging) met the other.
"""

from __future__ import annotations

from functools import partial

import numpy as np

from .. import rotations as rot
from ..motion import Motion
from ..skeleton import SMPL_JOINTS, SMPL_PARENTS, WRISTS, Skeleton
from ..synth.protocol import build_session
from .dataset import FPS, MotionSet, clip_arrays

#: How much of the performance each session keeps after the protocol's blend into it: long
#: enough to hold the blend's far side and a step or two of the performance, short enough that
#: the sessions stay a protocol and not more copies of their clips.
LEAD_OUT_S = 2.0
#: Joints kept as the synthetic performer turns them: the sensors' (their global rotations are
#: the head camera's and the watches' readings, which the protocol's calibration defines) and
#: those without one bone to turn about (the pelvis and chest have several children, the
#: feet, hands and head none).
UNTURNED = frozenset({SMPL_JOINTS.index("head"), *WRISTS})


def rig_turns(clip: Motion) -> np.ndarray:
    """Each joint's turn about its own bone in ``clip``, as quaternions (J, 4): the circular mean
    over the clip of its local rotation's twist about the offset of its one child; identity for
    ``UNTURNED`` joints and those with no single child."""
    turns = np.tile([0.0, 0.0, 0.0, 1.0], (clip.skeleton.num_joints, 1))
    for j in range(clip.skeleton.num_joints):
        children = clip.skeleton.children(j)
        if j in UNTURNED or len(children) != 1:
            continue
        axis = clip.skeleton.offsets[children[0]] / np.linalg.norm(clip.skeleton.offsets[children[0]])
        q = clip.local_rotations[:, j]  # x, y, z, w
        angle = 2.0 * np.arctan2(q[:, :3] @ axis, q[:, 3])
        mean = np.arctan2(np.sin(angle).mean(), np.cos(angle).mean())
        turns[j] = rot.axis_angle_to_quat(axis * mean)
    return turns


def turned(quats: np.ndarray, turns: np.ndarray) -> np.ndarray:
    """Local rotations (T, J, 4) with each joint turned by ``turns`` about its bone: L' = T_p^-1
    L T_j, so every global rotation becomes G T_j, every joint stays where it was, and a joint
    with no turn keeps its global rotation."""
    identity = np.array([0.0, 0.0, 0.0, 1.0])
    parents = np.array([identity if p < 0 else turns[p] for p in SMPL_PARENTS])
    return rot.quat_multiply(rot.quat_multiply(rot.quat_conjugate(parents), quats), turns)


def clip_motion(data: MotionSet, clip: int) -> Motion:
    """One clip of a ``MotionSet`` as a ``Motion`` on its own performer's skeleton, which the
    protocol's carrying arm is planned on (the arrays alone do not say its bone lengths)."""
    frames = slice(int(data.starts[clip]), int(data.starts[clip + 1]))
    skeleton = Skeleton(tuple(SMPL_JOINTS), tuple(SMPL_PARENTS), data.offsets[clip])
    return Motion(skeleton, FPS, data.root[frames].astype(np.float64), data.quats[frames].astype(np.float64))


def protocol_sessions(data: MotionSet, count: int, seed: int = 0) -> MotionSet:
    """``count`` protocol sessions, each led into a clip of ``data`` drawn at random (a
    different one while there are enough), each with its own sway.

    A performer whose right arm cannot carry the camera to the board's marks (``build_session``
    refuses the plan) is passed over for another clip drawn at random, so one short-armed
    performer in an archive does not end a training run; the timeline, stand point and carry
    path are the protocol's own, so sessions differ by performer, sway and lead-out, and
    ``count`` mostly weights how often the protocol is drawn."""
    if count < 1 or not data.names:
        raise ValueError(f"protocol sessions need at least one session and one clip (asked {count} of {len(data.names)})")
    rng = np.random.default_rng(seed)
    drawn = [int(c) for c in rng.choice(len(data.names), size=count, replace=count > len(data.names))]
    names, offsets, parts, refused = [], [], [], []
    while len(parts) < count:
        clip = drawn.pop(0) if drawn else int(rng.integers(len(data.names)))
        try:
            motion = clip_motion(data, clip)
            session = build_session(motion, rng, partial(turned, turns=rig_turns(motion)))
        except ValueError as error:
            refused.append(f"{data.names[clip]}: {error}")
            if len(refused) > max(10, 2 * count):
                raise ValueError("the protocol fits too few of the training performers; last refused "
                                 + "; ".join(refused[-3:])) from error
            continue
        end = min(session.motion.num_frames, session.performance_start + int(LEAD_OUT_S * FPS))
        names.append(f"protocol-{len(parts):03d}")
        offsets.append(data.offsets[clip])
        parts.append(clip_arrays(session.motion.slice(0, end)))
    return MotionSet.from_parts(names, offsets, parts)
