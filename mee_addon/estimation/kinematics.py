"""Forward kinematics on torch tensors, batched over any leading shape, differentiable.

The training loss compares joint positions, so FK must run inside autograd; it loops over
joints (24 steps), never over frames or windows.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch


def forward_kinematics(
    parents: Sequence[int], offsets: torch.Tensor, root: torch.Tensor, local: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """World positions (..., J, 3) and rotations (..., J, 3, 3).

    ``local`` (..., J, 3, 3) are local rotation matrices, ``root`` (..., 3) the root's
    position, ``offsets`` (..., J, 3) rest offsets broadcastable against them.
    """
    rots: list[torch.Tensor] = []
    pos: list[torch.Tensor] = []
    for j, p in enumerate(parents):
        if p < 0:
            rots.append(local[..., j, :, :])
            pos.append(root)
        else:
            rots.append(rots[p] @ local[..., j, :, :])
            pos.append(pos[p] + (rots[p] @ offsets[..., j, :, None])[..., 0])
    return torch.stack(pos, dim=-2), torch.stack(rots, dim=-3)
