"""Training the motion manifold on F_est's training clips: ``python -m mee_addon train-manifold``.

The autoencoder learns to reproduce 80-frame windows of the training split (the same split as
F_est's, so validation clips stay unseen by both). Each window is rescaled to a random body
size, as F_est's training does, and the encoder reads it with a little noise added (a denoising
autoencoder): F_opt starts from F_est's estimate, which is not quite on the manifold, and
the decoder should bring such a window back to a clean motion rather than copy its errors.
Loss: L1 on the root, the 6D rotations, the forward-kinematics positions and the contacts.
The schedule is a fixed number of steps under cosine decay, compressed to ``minutes``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import torch
from torch.nn import functional as F

from .. import rotations_torch as rt
from ..estimation.checkpoint import save_checkpoint
from ..estimation.dataset import MotionSet
from ..estimation.schedule import optimiser_step, scheduled_lr
from ..estimation.train import WindowSource
from .manifold import ManifoldConfig, MotionManifold, Windows, to_windows


@dataclass(frozen=True)
class ManifoldRecipe:
    steps: int = 4000
    batch: int = 48
    lr: float = 1e-3
    warmup: int = 100
    seed: int = 0
    scale: tuple[float, float] = (0.85, 1.25)
    input_noise: float = 0.05  # standardised units
    validate_every_s: float = 300.0


LOSS_WEIGHTS = {"root": 5.0, "rot": 1.0, "pos": 5.0, "contact": 1.0}


def training_windows(source: WindowSource, starts: torch.Tensor, gen: torch.Generator | None,
                     recipe: ManifoldRecipe) -> tuple[Windows, torch.Tensor]:
    """Windows at ``starts`` in their own frames and their body offsets (B, 22, 3), rescaled
    at random when ``gen`` is given."""
    batch = source.gather(starts)
    root, offsets = batch["pos"][:, :, 0], batch["offsets"][:, : batch["local"].shape[2]]
    if gen is not None:
        scale = recipe.scale[0] + torch.rand(len(starts), generator=gen) * (recipe.scale[1] - recipe.scale[0])
        root, offsets = root * scale[:, None, None], offsets * scale[:, None, None]
    windows, _ = to_windows(root, batch["local"], batch["contacts"])
    return windows, offsets


def reconstruction_losses(model: MotionManifold, windows: Windows, offsets: torch.Tensor,
                          noise: torch.Tensor | None = None) -> tuple[torch.Tensor, dict[str, float], torch.Tensor]:
    """Weighted loss, its parts, and the reconstruction's mean joint position error (m)."""
    latent = model.encode(windows) if noise is None else model.encoder(
        ((windows.channels() - model.channel_mean) / model.channel_std + noise).transpose(1, 2))
    out = model.decode(latent)
    truth_pos, pos = windows.positions(offsets), out.positions(offsets)
    parts = {
        "root": F.l1_loss(out.root, windows.root),
        "rot": F.l1_loss(rt.matrix_to_6d(out.rotations), rt.matrix_to_6d(windows.rotations)),
        "pos": F.l1_loss(pos, truth_pos),
        "contact": F.l1_loss(out.contacts, windows.contacts),
    }
    total = sum(LOSS_WEIGHTS[k] * v for k, v in parts.items())
    return total, {k: float(v.detach()) for k, v in parts.items()}, (pos - truth_pos).norm(dim=-1).mean()


@torch.no_grad()
def validate(model: MotionManifold, source: WindowSource, recipe: ManifoldRecipe, stride: int = 40) -> dict[str, float]:
    """Reconstruction of validation windows: joint position error (cm), root error (cm),
    rotation error (degrees, median over joints and frames) and contact agreement."""
    model.eval()
    sums = {"mpjpe_cm": 0.0, "root_cm": 0.0, "rotation_deg": 0.0, "contact_agreement": 0.0}
    count = 0
    for chunk in source.starts[::stride].split(256):
        windows, offsets = training_windows(source, chunk, None, recipe)
        out = model.decode(model.encode(windows))
        angle = rt.matrix_to_axis_angle(out.rotations.transpose(-1, -2) @ windows.rotations).norm(dim=-1)
        sums["mpjpe_cm"] += 100 * float((out.positions(offsets) - windows.positions(offsets)).norm(dim=-1).mean()) * len(chunk)
        sums["root_cm"] += 100 * float((out.root - windows.root).norm(dim=-1).mean()) * len(chunk)
        sums["rotation_deg"] += math.degrees(float(angle.median())) * len(chunk)
        sums["contact_agreement"] += float(((out.contacts > 0.5) == (windows.contacts > 0.5)).float().mean()) * len(chunk)
        count += len(chunk)
    model.train()
    return {k: round(v / count, 4) for k, v in sums.items()}


def channel_statistics(source: WindowSource, recipe: ManifoldRecipe, gen: torch.Generator, batches: int = 20) -> tuple[torch.Tensor, torch.Tensor]:
    rows = []
    for _ in range(batches):
        starts = source.starts[torch.randint(len(source.starts), (256,), generator=gen)]
        rows.append(training_windows(source, starts, gen, recipe)[0].channels().flatten(0, 1))
    stacked = torch.cat(rows)
    return stacked.mean(0), stacked.std(0).clamp_min(1e-3)


def train_manifold(train_set: MotionSet, val_set: MotionSet, out: str, cfg: ManifoldConfig | None = None,
                   recipe: ManifoldRecipe | None = None, minutes: float = 55.0,
                   log: Callable[[str], None] = print) -> dict:
    """Fit the autoencoder; writes the best checkpoint (float16) to ``out``, returns the summary."""
    cfg, recipe = cfg or ManifoldConfig(), recipe or ManifoldRecipe()
    torch.manual_seed(recipe.seed)
    gen = torch.Generator().manual_seed(recipe.seed)
    train_src, val_src = WindowSource(train_set, cfg.window), WindowSource(val_set, cfg.window)
    model = MotionManifold(cfg)
    model.channel_mean, model.channel_std = channel_statistics(train_src, recipe, gen)
    opt = torch.optim.AdamW(model.parameters(), lr=recipe.lr, weight_decay=1e-5)
    params = sum(p.numel() for p in model.parameters())
    log(f"manifold {cfg.to_json()} params {params}; train windows {len(train_src.starts)}, val windows {len(val_src.starts)}")
    start = last_val = time.perf_counter()
    best, best_step, history, step = math.inf, 0, [], 0

    def summary() -> dict:
        return {"config": cfg.to_json(), "recipe": recipe.__dict__, "loss_weights": LOSS_WEIGHTS, "minutes_cap": minutes,
                "parameters": params, "steps_run": step, "best_step": best_step, "validation": history[-1][2] if history else None,
                "best_val_mpjpe_cm": round(best, 3), "validation_history": history,
                "train_seconds": round(time.perf_counter() - start, 1), "train_clips": len(train_set.names),
                "val_clips": len(val_set.names), "torch": torch.__version__, "threads": torch.get_num_threads()}

    def check() -> None:
        nonlocal best, best_step, last_val
        last_val = time.perf_counter()
        figures = validate(model, val_src, recipe)
        history.append((step, round(last_val - start), figures))
        log(f"validation step {step}: {figures}")
        if figures["mpjpe_cm"] < best:
            best, best_step = figures["mpjpe_cm"], step
            save_checkpoint(out, model, summary(), half=True)

    while step < recipe.steps:
        progress = max(step / recipe.steps, (time.perf_counter() - start) / (minutes * 60.0))
        if progress >= 1.0:
            break
        lr = scheduled_lr(recipe.lr, recipe.warmup, step, progress)
        starts = train_src.starts[torch.randint(len(train_src.starts), (recipe.batch,), generator=gen)]
        windows, offsets = training_windows(train_src, starts, gen, recipe)
        noise = torch.randn(windows.root.shape[:2] + (model.channel_mean.shape[0],), generator=gen) * recipe.input_noise
        total, parts, mpjpe = reconstruction_losses(model, windows, offsets, noise)
        optimiser_step(opt, model, total, lr)
        step += 1
        if step % 50 == 0:
            log(f"step {step} {time.perf_counter() - start:.0f}s lr {lr:.2e} loss {float(total):.4f} "
                f"mpjpe {100 * float(mpjpe):.2f}cm " + " ".join(f"{k} {v:.4f}" for k, v in parts.items()))
        if time.perf_counter() - last_val > recipe.validate_every_s:
            check()
    check()
    result = summary()
    log(f"done: {step} steps in {result['train_seconds']:.0f} s, best reconstruction MPJPE {best:.2f} cm at step {best_step}")
    return result


def train_manifold_from_archive(out: str, minutes: float, seed: int = 0, steps: int = ManifoldRecipe.steps,
                                archive: str | None = None, threads: int = 2) -> dict:
    """What ``python -m mee_addon train-manifold`` runs: F_est's cached data and split."""
    from ..estimation import dataset

    torch.set_num_threads(threads)
    data = dataset.load(archive or dataset.DEFAULT_ARCHIVE)
    train_set, val_set = data.split()
    return train_manifold(train_set, val_set, out, recipe=ManifoldRecipe(steps=steps, seed=seed), minutes=minutes,
                          log=lambda m: print(m, flush=True))
