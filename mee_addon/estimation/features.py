"""The network's inputs and outputs: one definition for training and inference.

Every window is seen in a reference frame fixed by the head at the window's centre frame:
a yaw about the vertical (the head's heading) and the head's horizontal position; heights
stay measured from the floor. The "normalised" representation expresses everything in that
frame, which removes where the performer stands and which way they face. The "global"
representation keeps the world's axes (only the horizontal position is removed, since where
the room's origin lies says nothing about a pose): it tells the network what normalising
took away, the paper's dual representation (supplement 2.2).

Per frame and representation, 31 values as in the reference design: head height (1),
gravity's direction in the head frame (3), head rotation in 6D (6) and position (3), and
for each wrist its rotation in 6D (6) and acceleration (3). Optionally (``integrated``) 6 more:
each wrist's path over the window from its acceleration integrated twice, less the best
quadratic in time (the unknown start, speed and the watch's bias). Where the arms are between
wrist rotations is most of the error on styles never seen (wrists 12.7 cm, elbows 9.6 on
*happy*); the accelerations say it, but only integrated twice, which a small network need not
learn to do (``train --integrated``; the weights README has what it measured).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from .. import rotations_torch as rt
from ..skeleton import END_EFFECTORS

FEATURES_PER_REP = 31
#: Values per representation that ``integrated`` adds: each wrist's detrended path (3 + 3).
INTEGRATED_PER_REP = 6
#: F_est's clock (frames a second), the time step of the integration.
INTEGRATION_FPS = 30.0
BODY_JOINTS = 22
HEAD = 15


def heading_matrix(rot: torch.Tensor) -> torch.Tensor:
    """The rotation about world Z closest to ``rot`` (..., 3, 3): the yaw of a head or body.

    ``atan2(R10 - R01, R00 + R11)`` maximises the trace with the rotation, so it is defined
    for any head pitch, looking straight down included.
    """
    yaw = torch.atan2(rot[..., 1, 0] - rot[..., 0, 1], rot[..., 0, 0] + rot[..., 1, 1])
    c, s = torch.cos(yaw), torch.sin(yaw)
    zero, one = torch.zeros_like(yaw), torch.ones_like(yaw)
    return torch.stack([c, -s, zero, s, c, zero, zero, zero, one], dim=-1).reshape(yaw.shape + (3, 3))


@dataclass
class Frame:
    """A window's reference frame: world = heading @ local + origin."""

    heading: torch.Tensor  # (B, 3, 3)
    origin: torch.Tensor  # (B, 3), z = 0

    def to_local(self, vec: torch.Tensor) -> torch.Tensor:
        """Directions (B, W, ..., 3) from world axes into the frame's."""
        h = self.heading.reshape(self.heading.shape[:1] + (1,) * (vec.dim() - 2) + (3, 3))
        return (h.transpose(-1, -2) @ vec[..., None])[..., 0]

    def rot_to_local(self, rot: torch.Tensor) -> torch.Tensor:
        h = self.heading.reshape(self.heading.shape[:1] + (1,) * (rot.dim() - 3) + (3, 3))
        return h.transpose(-1, -2) @ rot

    def to_world(self, vec: torch.Tensor) -> torch.Tensor:
        h = self.heading.reshape(self.heading.shape[:1] + (1,) * (vec.dim() - 2) + (3, 3))
        return (h @ vec[..., None])[..., 0]

    def rot_to_world(self, rot: torch.Tensor) -> torch.Tensor:
        h = self.heading.reshape(self.heading.shape[:1] + (1,) * (rot.dim() - 3) + (3, 3))
        return h @ rot


def reference_frame(head_pos: torch.Tensor, head_rot: torch.Tensor) -> Frame:
    """The frame of the head at each window's centre frame (head arrays are (B, W, ...))."""
    mid = head_pos.shape[1] // 2
    origin = head_pos[:, mid].clone()
    origin[:, 2] = 0.0
    return Frame(heading_matrix(head_rot[:, mid]), origin)


def detrended_paths(wrist_acc: torch.Tensor) -> torch.Tensor:
    """Each wrist's path (B, W, 2, 3; metres, world axes) over its window: the acceleration
    integrated twice, less its least-squares quadratic in time, which takes up the unknown
    position and velocity at the start and a constant bias alike."""
    window = wrist_acc.shape[1]
    steps = torch.cumsum(wrist_acc, dim=1) / INTEGRATION_FPS ** 2  # x[k+1] - x[k], up to a constant
    # x[k] is the sum of the steps before k: a second difference undone exactly (a plain double
    # sum lags half a frame, 3.7 cm on a 10 cm wave at 1.5 Hz).
    path = torch.cumsum(steps, dim=1) - steps
    t = torch.linspace(-1.0, 1.0, window, dtype=wrist_acc.dtype)
    basis, _ = torch.linalg.qr(torch.stack([torch.ones_like(t), t, t * t], dim=1))  # (W, 3), orthonormal
    residual = torch.eye(window, dtype=wrist_acc.dtype) - basis @ basis.T
    return torch.einsum("vw,bw...->bv...", residual, path)


def _one_representation(axes: Frame, origin: torch.Tensor, head_pos, head_rot, wrist_rot, wrist_acc,
                        paths: torch.Tensor | None = None) -> torch.Tensor:
    batch, window = head_pos.shape[:2]
    head_r = axes.rot_to_local(head_rot)
    gravity_in_head = head_rot[..., 2, :]  # R^T e_z: the world's up seen from the head
    parts = [
        head_pos[..., 2:3], gravity_in_head, rt.matrix_to_6d(head_r),
        axes.to_local(head_pos - origin[:, None]),
        rt.matrix_to_6d(axes.rot_to_local(wrist_rot)).reshape(batch, window, 12),
        axes.to_local(wrist_acc).reshape(batch, window, 6),
    ]
    if paths is not None:
        parts.append(axes.to_local(paths).reshape(batch, window, INTEGRATED_PER_REP))
    return torch.cat(parts, dim=-1)


def input_features(
    head_pos: torch.Tensor, head_rot: torch.Tensor, wrist_rot: torch.Tensor, wrist_acc: torch.Tensor, dual: bool = True,
    integrated: bool = False,
) -> tuple[torch.Tensor, Frame]:
    """Network input (B, W, 31 or 62; 37 or 74 ``integrated``) and the window's reference frame.

    ``head_pos`` (B, W, 3) with heights above the floor, ``head_rot`` (B, W, 3, 3),
    ``wrist_rot`` (B, W, 2, 3, 3) global wrist joint rotations [left, right], ``wrist_acc``
    (B, W, 2, 3) world accelerations in m/s^2.
    """
    frame = reference_frame(head_pos, head_rot)
    paths = detrended_paths(wrist_acc) if integrated else None
    normalised = _one_representation(frame, frame.origin, head_pos, head_rot, wrist_rot, wrist_acc, paths)
    if not dual:
        return normalised, frame
    world_axes = Frame(torch.eye(3, dtype=head_pos.dtype).expand_as(frame.heading), frame.origin)
    global_ = _one_representation(world_axes, frame.origin, head_pos, head_rot, wrist_rot, wrist_acc, paths)
    return torch.cat([normalised, global_], dim=-1), frame


@dataclass
class Targets:
    """What the network predicts, in a window's reference frame, relative to the head."""

    end_effectors: torch.Tensor  # (B, W, 4, 3): END_EFFECTORS minus the head, frame axes
    root: torch.Tensor  # (B, W, 3): root minus the head, frame axes
    rotations: torch.Tensor  # (B, W, 22, 3, 3): local; the root's in frame axes
    contacts: torch.Tensor  # (B, W, 2)


def targets_from_truth(frame: Frame, head_pos: torch.Tensor, positions: torch.Tensor, local_rot: torch.Tensor,
                       contacts: torch.Tensor) -> Targets:
    """Ground truth as the network should output it (``positions`` are world joint positions)."""
    ee = frame.to_local(positions[..., list(END_EFFECTORS), :] - head_pos[..., None, :])
    root = frame.to_local(positions[..., 0, :] - head_pos)
    rots = local_rot[..., :BODY_JOINTS, :, :].clone()
    rots[..., 0, :, :] = frame.rot_to_local(local_rot[..., 0, :, :])
    return Targets(ee, root, rots, contacts)


def decode_world(frame: Frame, head_pos: torch.Tensor, root: torch.Tensor, rotations: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """World root positions (B, W, 3) and local rotations (B, W, 22, 3, 3) from outputs."""
    world_root = head_pos + frame.to_world(root)
    world_rot = rotations.clone()
    world_rot[..., 0, :, :] = frame.rot_to_world(rotations[..., 0, :, :])
    return world_root, world_rot
