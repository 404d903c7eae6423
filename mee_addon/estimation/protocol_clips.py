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
"""

from __future__ import annotations

import numpy as np

from ..motion import Motion
from ..skeleton import SMPL_JOINTS, SMPL_PARENTS, Skeleton
from ..synth.protocol import build_session
from .dataset import FPS, MotionSet, clip_arrays

#: How much of the performance each session keeps after the protocol's blend into it.
LEAD_OUT_S = 2.0


def clip_motion(data: MotionSet, clip: int) -> Motion:
    """One clip of a ``MotionSet`` as a ``Motion`` on its own performer's skeleton."""
    frames = slice(int(data.starts[clip]), int(data.starts[clip + 1]))
    skeleton = Skeleton(tuple(SMPL_JOINTS), tuple(SMPL_PARENTS), data.offsets[clip])
    return Motion(skeleton, FPS, data.root[frames].astype(np.float64), data.quats[frames].astype(np.float64))


def protocol_sessions(data: MotionSet, count: int, seed: int = 0) -> MotionSet:
    """``count`` protocol sessions, each led into a clip of ``data`` drawn at random (a
    different one while there are enough), each with its own sway."""
    rng = np.random.default_rng(seed)
    clips = rng.choice(len(data.names), size=count, replace=count > len(data.names))
    names, offsets, parts = [], [], []
    for k, clip in enumerate(clips):
        motion = clip_motion(data, int(clip))
        session = build_session(motion, rng)
        end = min(session.motion.num_frames, session.performance_start + int(LEAD_OUT_S * FPS))
        names.append(f"protocol-{k:03d}")
        offsets.append(data.offsets[clip])
        parts.append(clip_arrays(session.motion.slice(0, end)))
    return MotionSet.from_parts(names, offsets, parts)
