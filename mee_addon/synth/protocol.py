"""The calibration protocol of supplement section 3.2, performed by a synthetic performer.

A real session opens with the watches lying on the board, a T-pose, the camera carried to
four marks on the board, ten seconds of standing still and a few arm swings, and only then
the performance. The generator plays exactly that, at the pace of ``SEGMENTS``, with a
little sway where people sway, so that the calibration stages are tested on the signals
they will really see. What the protocol itself asks (the segments' durations, the board,
the rig) is ``mee_addon.protocol``, which the calibration reads too; this module is only how
a synthetic performer carries it out.

The performer stands behind the board at ``STAND`` and faces -Y in the T-pose, like the
engine's rest pose; carries the camera to the marks in the right hand (``carry``), stepping
and leaning over the table; and after the protocol sets off away from the table. Times are
seconds on the video clock (``timeline``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .. import rotations as rot
from ..motion import Motion
from ..protocol import CAMERA_IN_HEAD, SWINGS
from ..skeleton import Skeleton
from . import carry, reach
from .head_camera import camera_path
from .props import BOARD_ORIGIN, TABLE_FOOTPRINT
from .rig import camera_in_head_rotation
from .timeline import PERFORMANCE_START_S, SEGMENTS, ramp

#: The synthetic head camera's frame rate unless a take asks for another.
FPS = 30.0
#: Where the performer stands (x, y) during the protocol, facing the board at the origin.
STAND = np.array([0.0, 0.95])
SWING_REACH_M = 0.30
#: Where the performance may begin, in the order tried: its first root position (x, y) and
#: heading (radians from -Y towards +X). Straight on from where the protocol ends if that keeps
#: clear of the table; else after a side step to the right or the left of the table (a turn on
#: the spot would show a tracker nothing but rotation); failing those, turned left, right, about.
STARTS = ((STAND, 0.0), (STAND + [-1.0, 0.0], 0.0), (STAND + [1.3, 0.0], 0.0),
          (STAND, np.pi / 2), (STAND, -np.pi / 2), (STAND, np.pi))
_RIGHT_ARM = ("right_shoulder", "right_elbow", "right_wrist")


def _pose(skeleton: Skeleton, arms: dict[str, np.ndarray]) -> np.ndarray:
    quats = np.zeros((skeleton.num_joints, 4))
    quats[:, 3] = 1.0
    for name, q in arms.items():
        quats[skeleton.index(name)] = q
    return quats


def protocol_poses(skeleton: Skeleton) -> dict[str, np.ndarray]:
    """Local rotations (J, 4) of the protocol's held poses: idle, T-pose and hands at the camera.

    At the top of a swing the wrists are 30 cm in front of the head camera, a hand's width
    either side of its axis, which is where the sync stage looks for them.
    """
    rest = skeleton.rest_positions()
    head = rest[skeleton.index("head")]
    r_head_cam = camera_in_head_rotation()
    camera = head + CAMERA_IN_HEAD
    idle, arms_up = {}, {}
    for side, x, sign in (("left", -0.09, 1.0), ("right", 0.09, -1.0)):
        idle |= reach.arm_rotations(skeleton, side, np.eye(3), np.array([0.25 * sign, -0.05, -1.0]),
                                    np.array([0.2 * sign, -0.25, -1.0]))
        hand = camera + r_head_cam @ np.array([x, 0.06, SWING_REACH_M])
        arms_up |= reach.reach_rotations(skeleton, side, np.eye(3), rest[skeleton.index(f"{side}_shoulder")], hand)[0]
    return {"idle": _pose(skeleton, idle), "tpose": _pose(skeleton, {}), "arms_up": _pose(skeleton, arms_up)}


def _blend_quats(a: np.ndarray, b: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Per-frame slerp from pose(s) ``a`` to pose(s) ``b`` with weights ``w`` (T,)."""
    a, b = np.broadcast_arrays(a, b)
    return rot.quat_slerp(a, b, np.broadcast_to(w[:, None], a.shape[:-1]))


def _sway(rng: np.random.Generator, times: np.ndarray, amplitude: float) -> np.ndarray:
    """Slow, smooth random motion (a few sinusoids below 0.5 Hz), shape (T, 3)."""
    out = np.zeros((len(times), 3))
    for axis in range(3):
        for _ in range(3):
            f, phase = rng.uniform(0.05, 0.45), rng.uniform(0, 2 * np.pi)
            out[:, axis] += np.sin(2 * np.pi * f * times + phase)
    return out * amplitude / 3.0


def place_clip(clip: Motion, heading: float = 0.0, start: np.ndarray = STAND) -> Motion:
    """The clip turned about Z and moved so it starts at ``start`` (x, y; by default where the
    protocol ends), facing ``heading`` (radians from -Y towards +X)."""
    _, world = clip.global_transforms()
    forward = -world[0, 0, :, 1]
    start_heading = np.arctan2(forward[0], -forward[1])  # angle from -Y towards +X
    turn = rot.quat_to_matrix(rot.axis_angle_to_quat(np.array([0.0, 0.0, heading - start_heading])))
    quats = clip.local_rotations.copy()
    quats[:, 0] = rot.quat_multiply(rot.matrix_to_quat(turn), quats[:, 0])
    first = clip.root_translation[0]
    trans = (clip.root_translation - [first[0], first[1], 0.0]) @ turn.T + [start[0], start[1], 0.0]
    return Motion(clip.skeleton, clip.fps, trans, quats)


def _table_clearance(path_xy: np.ndarray) -> float:
    """The least distance (metres) from the root's path to the table's footprint."""
    lo, hi = TABLE_FOOTPRINT
    outside = np.maximum(np.maximum(lo - path_xy, path_xy - hi), 0.0)
    return float(np.linalg.norm(outside, axis=1).min())


def performance_start(clip: Motion) -> tuple[np.ndarray, float]:
    """The first of ``STARTS`` whose performance keeps the root ``carry.TABLE_GAP_M`` clear of
    the table (the one that keeps furthest from it when none does): people walk past the board
    after the protocol rather than through it."""
    clearance = [_table_clearance(place_clip(clip, h, xy).root_translation[:, :2]) for xy, h in STARTS]
    clear = [k for k, c in enumerate(clearance) if c >= carry.TABLE_GAP_M]
    xy, heading = STARTS[clear[0] if clear else int(np.argmax(clearance))]
    return np.array(xy, float), float(heading)


@dataclass(frozen=True)
class Session:
    """The performer's whole session on the video clock, protocol then performance."""

    motion: Motion
    performance_start: int  # first frame of the performance
    heading: float = 0.0  # the direction the performance sets off in (``place_clip``)
    start_xy: np.ndarray = field(default_factory=STAND.copy)  # and where

    @property
    def times(self) -> np.ndarray:
        return np.arange(self.motion.num_frames) / self.motion.fps


def build_session(clip: Motion, rng: np.random.Generator,
                  in_clip_convention: Callable[[np.ndarray], np.ndarray] | None = None) -> Session:
    """Protocol poses with sway, then the clip, blended in without a jump, at the clip's frame rate.
    ``in_clip_convention`` re-expresses the protocol's local rotations (T, J, 4) in the clip's
    rig's convention before the blend, so the blend turns no bone about itself."""
    skeleton = clip.skeleton
    poses = protocol_poses(skeleton)
    n_protocol = int(round(PERFORMANCE_START_S * clip.fps))
    t = np.arange(n_protocol) / clip.fps
    quats = np.broadcast_to(poses["idle"], (n_protocol, *poses["idle"].shape)).copy()
    # Into and out of the T-pose.
    tpose = SEGMENTS["tpose"]
    to_t = ramp(t, SEGMENTS["strap_on"][1], tpose[0]) * (1 - ramp(t, tpose[1], SEGMENTS["camera_to_board"][0]))
    quats = _blend_quats(quats, poses["tpose"], to_t)
    # Arm swings: up at each peak, down in between.
    s0, s1 = SEGMENTS["swing"]
    phase = np.clip((t - s0) / (s1 - s0), 0.0, 1.0) * SWINGS
    lift = np.where((t > s0) & (t < s1), 0.5 - 0.5 * np.cos(2 * np.pi * phase), 0.0)
    quats = _blend_quats(quats, poses["arms_up"], lift)
    # Stepping up to each mark and leaning over the table while the camera is on the board.
    root_xy, lean = carry.placement(skeleton, t, STAND)
    for name, q in carry.lean_rotations(lean).items():
        quats[:, skeleton.index(name)] = rot.quat_multiply(quats[:, skeleton.index(name)], q)
    # People are never quite still: sway of the root and the torso.
    sway_pos = _sway(rng, t, 0.006)
    sway_rot = _sway(rng, t, np.radians(0.8))
    quats[:, 0] = rot.quat_multiply(rot.axis_angle_to_quat(sway_rot), quats[:, 0])
    root = np.column_stack([root_xy, np.full(n_protocol, skeleton.offsets[0][2])]) + sway_pos
    quats = _carry_camera(skeleton, root, quats, t)
    if in_clip_convention is not None:
        quats = in_clip_convention(quats)

    start, heading = performance_start(clip)
    performance = place_clip(clip, heading, start)
    b0, b1 = SEGMENTS["blend"]
    w = ramp(t, b0, b1)
    quats = _blend_quats(quats, performance.local_rotations[0], w)
    root = root * (1 - w[:, None]) + performance.root_translation[0] * w[:, None]
    all_quats = rot.quat_continuous(np.concatenate([quats, performance.local_rotations]))
    all_root = np.concatenate([root, performance.root_translation])
    return Session(Motion(skeleton, clip.fps, all_root, all_quats), n_protocol, heading, start)


def _carry_camera(skeleton: Skeleton, root: np.ndarray, quats: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The protocol's local rotations with the right arm taking the camera off the head,
    holding it on its planned path to the marks and back (``head_camera.camera_path``), and
    letting go: wholly the carrying arm while it holds the camera, blended in and out."""
    j = skeleton.index
    pos, rots = Motion(skeleton, 1.0, root, quats).global_transforms()
    camera = camera_path(pos[:, j("head")], rots[:, j("head")], t, BOARD_ORIGIN)
    arm, needed = carry.carrying_arm(skeleton, rots[:, j("right_collar")], pos[:, j("right_shoulder")],
                                     camera.R_wc, camera.p_wc)
    w = carry.holding(t)
    worst = float(needed[w > 0].max())
    if worst > reach.MAX_REACH:
        raise ValueError(f"the camera's path leaves the right arm's reach ({worst:.2f} of its length)")
    out = quats.copy()
    for name in _RIGHT_ARM:
        out[:, j(name)] = rot.quat_slerp(quats[:, j(name)], arm[name], w)
    return out
