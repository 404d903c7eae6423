"""Training windows of motion capture, as recorded or as a new performer would move them.

One performer in two datasets is all the training data has, so a user's own body, handedness
and pace are what F_est has never seen. ``WindowSource.augmented`` makes each window another
performer: a left/right mirror image, bones each longer or shorter (stature 1.45-2.0 m), the
motion played 0.8-1.25x as fast, and (``pose_jitter``) the upper body held a little otherwise,
a style of its own. Each of these changes the wrists' paths, so the window is put
through forward kinematics again and its wrist accelerations are derived anew exactly as the
dataset's are (supplement equation 3, then the 7-frame average), over a margin of frames on
either side so the window's first and last frames have their full filter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from .. import rotations_torch as rt
from ..imu_acceleration import ACCEL_STEP
from ..skeleton import SMPL_JOINTS, SMPL_PARENTS
from .dataset import ACCELERATION_WINDOW, FPS, MotionSet
from .features import BODY_JOINTS, HEAD
from .kinematics import forward_kinematics
from .mirror import convention_twists, mirror_local, mirror_offsets, mirror_vectors

SENSOR_JOINTS = [HEAD, 20, 21]  # head, left wrist, right wrist
WRIST_JOINTS = [20, 21]
#: Frames either side of a window that its accelerations need: equation 3's step, then half the average.
MARGIN = ACCEL_STEP + ACCELERATION_WINDOW // 2
#: Bones that vary together, by the joint at their end: a body's two sides alike.
SEGMENTS = {
    "hips": ("left_hip", "right_hip"), "thighs": ("left_knee", "right_knee"), "shins": ("left_ankle", "right_ankle"),
    "feet": ("left_foot", "right_foot"), "spine": ("spine1", "spine2", "spine3"), "neck": ("neck", "head"),
    "collars": ("left_collar", "right_collar"), "shoulders": ("left_shoulder", "right_shoulder"),
    "upper_arms": ("left_elbow", "right_elbow"), "forearms": ("left_wrist", "right_wrist"),
    "hands": ("left_hand", "right_hand"),
}
SEGMENT_OF_JOINT = torch.tensor([next((i for i, js in enumerate(SEGMENTS.values()) if n in js), -1) for n in SMPL_JOINTS])
LEG_JOINTS = [SMPL_JOINTS.index(n) for n in ("left_knee", "left_ankle")]  # the thigh's and the shin's scale
#: Every how many frames the mirror's twists are measured from (``convention_twists``).
TWIST_SAMPLE_STRIDE = 20
#: The clips' performer's stature, metres: body scale 1 (the archive's notes).
ARCHIVE_STATURE_M = 1.50
#: How far ``pose_jitter`` turns each upper-body joint from its recorded rotation (degrees, at
#: most, at each end of a window; it turns steadily between the two). A style the archive never
#: recorded holds the arms and the back otherwise, and the watches, read by forward kinematics
#: again, report the new pose, so the model must read it off the sensors rather than recall it.
#: The legs and hips are left as recorded, so the feet stay planted where the clip planted them.
POSE_JITTER_DEG = {
    "spine1": 5.0, "spine2": 5.0, "spine3": 5.0, "neck": 6.0, "head": 6.0, "left_collar": 5.0, "right_collar": 5.0,
    "left_shoulder": 25.0, "right_shoulder": 25.0, "left_elbow": 20.0, "right_elbow": 20.0,
    "left_wrist": 15.0, "right_wrist": 15.0,
}
POSE_JITTER_JOINTS = [SMPL_JOINTS.index(name) for name in POSE_JITTER_DEG]


@dataclass(frozen=True)
class MotionAugment:
    """How far each window's performer may differ from the recorded one."""

    mirror_probability: float = 0.5
    bone_scale: float = 0.15  # each segment 1 +- this
    stature_m: tuple[float, float] = (1.45, 2.0)
    speed: tuple[float, float] = (0.8, 1.25)  # log-uniform
    pose_jitter: float = 0.0  # share of windows whose upper body is turned (POSE_JITTER_DEG)

    @classmethod
    def none(cls, scale: tuple[float, float] = (0.85, 1.25)) -> MotionAugment:
        """The first recipe's: only a uniform rescaling of the recorded performer."""
        return cls(0.0, 0.0, (scale[0] * ARCHIVE_STATURE_M, scale[1] * ARCHIVE_STATURE_M), (1.0, 1.0))


class WindowSource:
    """Windows of a ``MotionSet`` as torch tensors. ``gather`` gives them as recorded, with the
    forward kinematics done once for every frame; ``augmented`` makes new performers of them."""

    def __init__(self, data: MotionSet, window: int) -> None:
        self.window = window
        self.root = torch.from_numpy(data.root.astype(np.float32))
        self.quats = torch.from_numpy(data.quats.astype(np.float32))
        local = rt.quat_to_matrix(self.quats)
        self.offsets = torch.from_numpy(data.offsets.astype(np.float32))
        self.clip = torch.from_numpy(data.clip_of_frame())
        self.clip_bounds = torch.from_numpy(np.stack([data.starts[:-1], data.starts[1:]], 1))[self.clip]
        pos, glob = [], []
        for rows in torch.arange(len(self.root)).split(65536):
            p, g = forward_kinematics(SMPL_PARENTS, self.offsets[self.clip[rows]], self.root[rows], local[rows])
            pos.append(p[:, :BODY_JOINTS])
            glob.append(g[:, SENSOR_JOINTS])
        self.pos, self.glob = torch.cat(pos), torch.cat(glob)
        self.local = local[:, :BODY_JOINTS].contiguous()
        #: The archive rig's twists that a mirror image must keep (``mirror.convention_twists``).
        self.twists = convention_twists(local[::TWIST_SAMPLE_STRIDE], self.offsets.median(dim=0).values)
        self.acc = torch.from_numpy(data.wrist_acc.astype(np.float32))
        self.contacts = torch.from_numpy(data.contacts.astype(np.float32))
        lengths = np.diff(data.starts)
        self.starts = torch.from_numpy(np.concatenate(
            [np.arange(s, s + n - window + 1) for s, n in zip(data.starts[:-1], lengths, strict=True) if n >= window]))

    def gather(self, starts: torch.Tensor) -> dict[str, torch.Tensor]:
        """Windows at ``starts`` as recorded: body positions, sensor joints' rotations, local
        rotations, wrist accelerations, contacts and the performer's offsets."""
        idx = starts[:, None] + torch.arange(self.window)
        return {"pos": self.pos[idx], "glob": self.glob[idx], "local": self.local[idx], "acc": self.acc[idx],
                "contacts": self.contacts[idx], "offsets": self.offsets[self.clip[starts]]}

    def augmented(self, starts: torch.Tensor, gen: torch.Generator, aug: MotionAugment) -> dict[str, torch.Tensor]:
        """The windows at ``starts`` performed by new performers, in ``gather``'s layout."""
        b, w = len(starts), self.window
        speed = torch.exp(math.log(aug.speed[0]) + torch.rand(b, generator=gen) * math.log(aug.speed[1] / aug.speed[0]))
        first, end = self.clip_bounds[starts, 0], self.clip_bounds[starts, 1]
        # A faster window reads further into its clip; where the clip ends first, it is sped up less.
        speed = torch.minimum(speed, (end - 1 - starts).float() / (w - 1))
        times = starts[:, None] + speed[:, None] * torch.arange(-MARGIN, w + MARGIN)
        times = torch.maximum(torch.minimum(times, (end - 1)[:, None].float()), first[:, None].float())
        lo = times.floor().long()
        hi = torch.minimum(lo + 1, (end - 1)[:, None])
        frac = (times - lo)[..., None]
        root = self.root[lo] * (1 - frac) + self.root[hi] * frac
        quats = rt.quat_slerp(self.quats[lo], self.quats[hi], frac.expand(-1, -1, self.quats.shape[1]))
        contacts = torch.where(frac > 0.5, self.contacts[hi], self.contacts[lo])
        scales = body_scales(b, gen, aug)
        offsets = self.offsets[self.clip[starts]] * scales
        # The hips ride on the legs: their height (and the stride) grow with the legs' length,
        # so the new body's feet meet the floor where the performer's did.
        root = root * scales[:, LEG_JOINTS].mean(dim=1)[:, None]
        mirrored = torch.rand(b, generator=gen) < aug.mirror_probability
        root, local, offsets, contacts = _mirror(mirrored, root, rt.quat_to_matrix(quats), offsets, contacts, self.twists)
        if aug.pose_jitter > 0:  # drawing nothing otherwise keeps earlier recipes' random streams
            local = jittered_pose(local, torch.rand(b, generator=gen) < aug.pose_jitter, gen)
        pos, glob = forward_kinematics(SMPL_PARENTS, offsets[:, None], root, local)
        acc = _wrist_acceleration(pos[:, :, WRIST_JOINTS])
        keep = slice(MARGIN, MARGIN + w)
        return {"pos": pos[:, keep, :BODY_JOINTS], "glob": glob[:, keep][:, :, SENSOR_JOINTS], "acc": acc,
                "local": local[:, keep, :BODY_JOINTS], "contacts": contacts[:, keep], "offsets": offsets,
                "speed": speed, "mirrored": mirrored}


def body_scales(b: int, gen: torch.Generator, aug: MotionAugment) -> torch.Tensor:
    """Per window and joint (B, 24, 1): each segment's own factor times a stature's."""
    segment = 1 + (torch.rand(b, len(SEGMENTS), generator=gen) * 2 - 1) * aug.bone_scale
    per_joint = torch.cat([torch.ones(b, 1), segment], 1)[:, SEGMENT_OF_JOINT + 1]
    low, high = (s / ARCHIVE_STATURE_M for s in aug.stature_m)
    stature = low + torch.rand(b, 1, generator=gen) * (high - low)
    return (per_joint * stature)[..., None]


def jittered_pose(local: torch.Tensor, which: torch.Tensor, gen: torch.Generator) -> torch.Tensor:
    """Local rotations (B, T, 24, 3, 3) with the chosen windows' upper-body joints turned, each
    about an axis of its own by up to its POSE_JITTER_DEG, the turn moving steadily from one
    drawn at the window's start to one drawn at its end (so the new pose also moves otherwise)."""
    b, t = local.shape[:2]
    limit = torch.deg2rad(torch.tensor(list(POSE_JITTER_DEG.values())))

    def drawn() -> torch.Tensor:
        axis = torch.nn.functional.normalize(torch.randn(b, len(limit), 3, generator=gen), dim=-1)
        return axis * (torch.rand(b, len(limit), 1, generator=gen) * limit[:, None])

    ramp = torch.linspace(0.0, 1.0, t)[None, :, None, None]
    rotvec = (drawn()[:, None] * (1 - ramp) + drawn()[:, None] * ramp) * which[:, None, None, None]
    turned = local.clone()
    turned[:, :, POSE_JITTER_JOINTS] = local[:, :, POSE_JITTER_JOINTS] @ rt.axis_angle_to_matrix(rotvec)
    return turned


def _mirror(which: torch.Tensor, root: torch.Tensor, local: torch.Tensor, offsets: torch.Tensor,
            contacts: torch.Tensor, twists: torch.Tensor) -> tuple[torch.Tensor, ...]:
    """The chosen windows' mirror images (``mirror``): positions reflected in x = 0, left and
    right exchanged, rotations and offsets kept in the archive rig's convention."""
    pick = which[:, None, None]
    return (torch.where(pick, mirror_vectors(root), root),
            torch.where(pick[..., None, None], mirror_local(local, twists), local),
            torch.where(pick, mirror_offsets(offsets, twists), offsets),
            torch.where(pick, contacts.flip(-1), contacts))


def _wrist_acceleration(wrists: torch.Tensor) -> torch.Tensor:
    """World acceleration (B, W, 2, 3) of wrist paths that carry MARGIN extra frames at each end,
    as ``dataset.wrist_acceleration`` derives it: equation 3, then the centred moving average."""
    n = ACCEL_STEP
    acc = (wrists[:, : -2 * n] + wrists[:, 2 * n:] - 2 * wrists[:, n:-n]) * (FPS / n) ** 2
    return acc.unfold(1, ACCELERATION_WINDOW, 1).mean(-1)
