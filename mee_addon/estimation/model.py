"""The two transformer stages of F_est (supplement 4.3), sized for a laptop CPU.

F_ee maps the input window to end-effector positions (wrists and ankles, 12 values a
frame); F_body maps the input and F_ee's output, each projected to half the width and
concatenated, to the root, 22 joint rotations in 6D and two foot-contact logits. Each stage
is a transformer encoder over the 40-frame window with a learned position embedding and a
2-layer MLP head through 256 units, as in the paper; widths and depth are smaller so the
model trains on two CPU cores in about an hour. ``two_stage=False`` and ``dual=False``
are the ablations of supplement table 3.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass

import torch
from torch import nn

from ..skeleton import END_EFFECTORS, SMPL_JOINTS
from .features import BODY_JOINTS, FEATURES_PER_REP, INTEGRATED_PER_REP

EE_OUT = 3 * len(END_EFFECTORS)
BODY_OUT = 3 + 6 * BODY_JOINTS + 2


@dataclass(frozen=True)
class ModelConfig:
    window: int = 40
    width: int = 128
    heads: int = 4
    layers: int = 3
    feedforward: int = 256
    dual: bool = True
    two_stage: bool = True
    #: Dropout in the encoder layers while training: a regulariser against learning the
    #: training styles by heart (inference is unaffected; 0 in checkpoints made before it).
    dropout: float = 0.0
    #: Share of input values hidden while training, each frame's each feature on its own, read
    #: as its training mean (0 after standardising) and not rescaled, so the values the model
    #: sees keep inference's scale: noise on the input, a regulariser like ``dropout``, not a
    #: lost sensor (a hidden value is mostly recoverable from its neighbours and the dual
    #: representation's twin). 0 in checkpoints made before it.
    input_dropout: float = 0.0
    #: Whether the inputs carry each wrist's twice-integrated, detrended path
    #: (``features.detrended_paths``). False in checkpoints made before it.
    integrated: bool = False

    @property
    def input_dim(self) -> int:
        return (FEATURES_PER_REP + (INTEGRATED_PER_REP if self.integrated else 0)) * (2 if self.dual else 1)

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> ModelConfig:
        return cls(**json.loads(text))


class _Encoder(nn.Module):
    """Transformer encoder over a window, then the per-frame MLP head."""

    def __init__(self, cfg: ModelConfig, out_dim: int) -> None:
        super().__init__()
        self.position = nn.Parameter(torch.zeros(1, cfg.window, cfg.width))
        layer = nn.TransformerEncoderLayer(cfg.width, cfg.heads, cfg.feedforward, dropout=cfg.dropout, batch_first=True, norm_first=True)
        self.encoder = nn.TransformerEncoder(layer, cfg.layers, enable_nested_tensor=False)
        self.head = nn.Sequential(nn.LayerNorm(cfg.width), nn.Linear(cfg.width, 256), nn.GELU(), nn.Linear(256, out_dim))

    def forward(self, tokens: torch.Tensor) -> torch.Tensor:
        return self.head(self.encoder(tokens + self.position[:, : tokens.shape[1]]))


class FEst(nn.Module):
    """Input windows (B, W, input_dim), already normalised by ``input_mean``/``input_std``."""

    #: Buffers that weights written before them lack; loading leaves them at their defaults.
    OPTIONAL_BUFFERS = ("mirror_twists",)

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.register_buffer("input_mean", torch.zeros(cfg.input_dim))
        self.register_buffer("input_std", torch.ones(cfg.input_dim))
        # The body the model learned (every training clip has the same performer) and how high
        # its head and toe joints are when it stands: a take's performer is this body scaled
        # to their standing head height, so the feet land where training put them.
        self.register_buffer("body_offsets", torch.zeros(len(SMPL_JOINTS), 3))
        self.register_buffer("body_standing_heights", torch.ones(2))  # head, toes
        # The training rig's twists for mirror images (``mirror.convention_twists``); zeros in
        # weights trained before they were kept, which cannot estimate a mirror image.
        self.register_buffer("mirror_twists", torch.zeros(len(SMPL_JOINTS), 3, 3))
        half = cfg.width // 2
        if cfg.two_stage:
            self.ee_in = nn.Linear(cfg.input_dim, cfg.width)
            self.ee = _Encoder(cfg, EE_OUT)
            self.body_in = nn.Linear(cfg.input_dim, half)
            self.body_mid = nn.Linear(EE_OUT, cfg.width - half)
        else:
            self.body_in = nn.Linear(cfg.input_dim, cfg.width)
        self.body = _Encoder(cfg, BODY_OUT)
        identity_6d = torch.tensor([1.0, 0.0, 0.0, 0.0, 1.0, 0.0]).repeat(BODY_JOINTS)
        self.register_buffer("rest_6d", identity_6d)

    @property
    def knows_mirror_twists(self) -> bool:
        """Whether the weights keep their rig's twists, which estimating a mirror image needs."""
        return bool(self.mirror_twists.abs().sum() > 0)

    def forward(self, features: torch.Tensor) -> dict[str, torch.Tensor]:
        x = (features - self.input_mean) / self.input_std
        if self.training and self.cfg.input_dropout > 0.0:
            x = x.masked_fill(torch.rand(x.shape, device=x.device) < self.cfg.input_dropout, 0.0)
        batch, window = x.shape[:2]
        out: dict[str, torch.Tensor] = {}
        if self.cfg.two_stage:
            ee = self.ee(self.ee_in(x))
            out["end_effectors"] = ee.reshape(batch, window, len(END_EFFECTORS), 3)
            tokens = torch.cat([self.body_in(x), self.body_mid(ee)], dim=-1)
        else:
            tokens = self.body_in(x)
        body = self.body(tokens)
        out["root"] = body[..., :3]
        out["rot6d"] = (body[..., 3 : 3 + 6 * BODY_JOINTS] + self.rest_6d).reshape(batch, window, BODY_JOINTS, 6)
        out["contact_logits"] = body[..., -2:]
        return out
