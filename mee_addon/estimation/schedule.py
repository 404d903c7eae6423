"""One optimiser step of a training run, under the schedule both of this project's trainings use.

F_est and the motion manifold train alike: linear warm-up, then cosine decay to zero over a
``progress`` that is the larger of steps done and wall time spent (so a slow machine ends on
time), gradients clipped to norm 1.
"""

from __future__ import annotations

import math

import torch


def scheduled_lr(base: float, warmup: int, step: int, progress: float) -> float:
    return base * min(1.0, (step + 1) / warmup) * 0.5 * (1 + math.cos(math.pi * progress))


def optimiser_step(opt: torch.optim.Optimizer, model: torch.nn.Module, loss: torch.Tensor, lr: float) -> None:
    for group in opt.param_groups:
        group["lr"] = lr
    opt.zero_grad(set_to_none=True)
    loss.backward()
    torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
    opt.step()
