"""The motion manifold: a temporal convolutional autoencoder over 80-frame windows.

F_opt moves a motion only along directions the autoencoder can decode, so that fitting the
wrists to a few noisy 2D keypoints bends the whole body plausibly instead of twisting one
arm (supplement 4.4). Three strided 1D convolutions (kernel 25, stride 2) take a window of
80 frames to 10 latent frames of 256 channels; three transposed ones bring it back.

A window is seen in the frame of its root at the centre frame (the pelvis's heading and
horizontal position; heights stay above the floor), so the manifold needs to learn a motion
once, not once per place and direction. Per frame it holds the root's position (3) and
rotation (6D) in that frame, the 21 other body joints' local rotations (6D each) and the two
foot contacts: 137 channels, standardised by the training statistics the model carries.

The design (DESIGN.md) asks for 256 channels in every layer; the hidden layers here have 96
and 160 so that the weights ship in under 10 MB (float16) and a minute of take optimises in
about a minute on two cores; the latent keeps its 256.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass

import torch
from torch import nn

from .. import rotations_torch as rt
from ..estimation.features import BODY_JOINTS, Frame, heading_matrix
from ..estimation.kinematics import forward_kinematics
from ..skeleton import SMPL_PARENTS

WINDOW = 80
CONTACTS = 2
CHANNELS = 3 + 6 * BODY_JOINTS + CONTACTS
BODY_PARENTS = SMPL_PARENTS[:BODY_JOINTS]


@dataclass(frozen=True)
class ManifoldConfig:
    window: int = WINDOW
    hidden: tuple[int, int] = (96, 160)
    latent: int = 256
    kernel: int = 25

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> ManifoldConfig:
        values = json.loads(text)
        values["hidden"] = tuple(values["hidden"])
        return cls(**values)

    @property
    def latent_frames(self) -> int:
        return self.window // 8


@dataclass
class Windows:
    """Motion windows in their own frames: what the autoencoder reads and writes."""

    root: torch.Tensor  # (B, W, 3) root position in the window frame, height above the floor
    rotations: torch.Tensor  # (B, W, 22, 3, 3) local rotations, the root's in the window frame
    contacts: torch.Tensor  # (B, W, 2) in [0, 1]

    def channels(self) -> torch.Tensor:
        """(B, W, CHANNELS), before standardisation."""
        return torch.cat([self.root, rt.matrix_to_6d(self.rotations).flatten(-2), self.contacts], dim=-1)

    @classmethod
    def from_channels(cls, x: torch.Tensor) -> Windows:
        sixd = x[..., 3 : 3 + 6 * BODY_JOINTS].reshape(x.shape[:-1] + (BODY_JOINTS, 6))
        return cls(x[..., :3], rt.sixd_to_matrix(sixd), x[..., -CONTACTS:].clamp(0.0, 1.0))

    def positions(self, offsets: torch.Tensor) -> torch.Tensor:
        """Body joint positions (B, W, 22, 3) in the window frame; ``offsets`` (B, 22, 3)."""
        pos, _ = forward_kinematics(BODY_PARENTS, offsets[:, None], self.root, self.rotations)
        return pos


def window_frame(root: torch.Tensor, root_rot: torch.Tensor) -> Frame:
    """The frame of each window's root at its centre frame (``root`` (B, W, 3), ``root_rot``
    (B, W, 3, 3) world)."""
    mid = root.shape[1] // 2
    origin = root[:, mid].clone()
    origin[:, 2] = 0.0
    return Frame(heading_matrix(root_rot[:, mid]), origin)


def to_windows(root: torch.Tensor, rotations: torch.Tensor, contacts: torch.Tensor) -> tuple[Windows, Frame]:
    """World motion windows (root (B, W, 3), local rotations (B, W, 22, 3, 3) with the root's
    in world axes, contacts (B, W, 2)) in their own frames, and those frames."""
    frame = window_frame(root, rotations[:, :, 0])
    local = rotations.clone()
    local[:, :, 0] = frame.rot_to_local(rotations[:, :, 0])
    return Windows(frame.to_local(root - frame.origin[:, None]), local, contacts), frame


def to_world(windows: Windows, frame: Frame) -> tuple[torch.Tensor, torch.Tensor]:
    """World root positions and local rotations (the root's in world axes) of ``windows``."""
    rotations = windows.rotations.clone()
    rotations[:, :, 0] = frame.rot_to_world(windows.rotations[:, :, 0])
    return frame.to_world(windows.root) + frame.origin[:, None], rotations


def _conv_stack(sizes: list[int], kernel: int, transposed: bool) -> nn.Sequential:
    layers: list[nn.Module] = []
    for k, (a, b) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
        if transposed:
            layers.append(nn.ConvTranspose1d(a, b, kernel, stride=2, padding=kernel // 2, output_padding=1))
        else:
            layers.append(nn.Conv1d(a, b, kernel, stride=2, padding=kernel // 2))
        if k < len(sizes) - 2:
            layers.append(nn.LeakyReLU(0.2))
    return nn.Sequential(*layers)


class MotionManifold(nn.Module):
    """Encoder and decoder; ``channel_mean``/``channel_std`` standardise the 137 channels."""

    def __init__(self, cfg: ManifoldConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.register_buffer("channel_mean", torch.zeros(CHANNELS))
        self.register_buffer("channel_std", torch.ones(CHANNELS))
        sizes = [CHANNELS, *cfg.hidden, cfg.latent]
        self.encoder = _conv_stack(sizes, cfg.kernel, transposed=False)
        self.decoder = _conv_stack(sizes[::-1], cfg.kernel, transposed=True)

    def encode(self, windows: Windows) -> torch.Tensor:
        """Latents (B, latent, W / 8)."""
        x = (windows.channels() - self.channel_mean) / self.channel_std
        return self.encoder(x.transpose(1, 2))

    def decode(self, latent: torch.Tensor) -> Windows:
        x = self.decoder(latent).transpose(1, 2) * self.channel_std + self.channel_mean
        return Windows.from_channels(x)
