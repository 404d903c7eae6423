"""The body's quick motion put on the head's; its slow motion left to F_est."""

import numpy as np
from conftest import BANDAI_DIR

from mee_addon.bvh import read_bvh
from mee_addon.estimation import dataset
from mee_addon.estimation.head_pin import HEAD, head_pinned
from mee_addon.motion import resample_motion
from mee_addon.retarget import retarget


def test_a_quick_wobble_of_the_head_moves_the_body_and_a_slow_offset_does_not():
    motion = resample_motion(retarget(read_bvh(BANDAI_DIR / "dataset-1_walk_happy_002.bvh")), dataset.FPS)
    positions = motion.joint_positions()
    t = np.arange(motion.num_frames)[:, None] / motion.fps
    quick = 0.02 * np.sin(2 * np.pi * 3.0 * t) * np.array([1.0, 0.5, 0.3])
    slow = 0.08 * np.sin(2 * np.pi * 0.1 * t) * np.array([1.0, -1.0, 0.5])
    moved_motion, (moved_positions, _) = head_pinned(motion, positions[:, HEAD] + quick + slow)
    pinned = moved_motion.joint_positions()
    assert np.allclose(moved_positions, pinned, atol=1e-9)  # the transforms it hands on are the moved body's
    moved = pinned[:, HEAD] - positions[:, HEAD]
    inner = slice(30, -30)
    assert np.abs(moved - quick)[inner].max() < 0.006  # the quick part followed
    assert np.abs(moved)[inner].max() < 0.03  # the slow part (up to 8 cm) not
    assert np.allclose(pinned - pinned[:, :1], positions - positions[:, :1], atol=1e-9)  # the body moves whole
