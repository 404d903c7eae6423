"""Training F_est on the Bandai Namco clips: ``python -m mee_addon train``.

Each step draws 40-frame windows from the training clips, turns and rescales them at random
(a new performer facing a new way), computes the sensor inputs by forward kinematics with
the noise real captures add (sensor noise, a few degrees of calibration error on each watch,
a slightly wrong head), and fits the outputs with rotation, position, velocity, root,
end-effector and contact losses. The schedule is a fixed number of steps (cosine decay), so
a seed reproduces a run; ``minutes`` caps the wall time and compresses the schedule if the
machine is slower. The checkpoint kept is the one with the best validation MPJPE.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from torch.nn import functional as F

from .. import rotations_torch as rt
from ..skeleton import SMPL_PARENTS
from .checkpoint import save_checkpoint
from .dataset import MotionSet
from .features import BODY_JOINTS, HEAD, input_features, targets_from_truth
from .kinematics import forward_kinematics
from .model import FEst, ModelConfig
from .schedule import optimiser_step, scheduled_lr

SENSOR_JOINTS = [HEAD, 20, 21]  # head, left wrist, right wrist
TOES = [10, 11]
BODY_PARENTS = SMPL_PARENTS[:BODY_JOINTS]


@dataclass(frozen=True)
class Augment:
    """What real captures add to the ideal inputs (angles in degrees, lengths in metres)."""

    scale: tuple[float, float] = (0.85, 1.25)  # the clips' performer is 1.50 m: 1.28-1.88 m
    mount_error_deg: float = 3.0  # per watch and window: sensor-to-wrist offset error
    heading_error_deg: float = 2.0  # per watch and window: reference-frame yaw error
    wrist_noise_deg: float = 0.5  # per frame
    accel_noise_ms2: float = 0.1  # per frame
    head_rot_error_deg: float = 1.0  # per window
    head_pos_noise_m: float = 0.005  # per frame


@dataclass(frozen=True)
class Recipe:
    steps: int = 5000
    batch: int = 96
    lr: float = 1e-3
    weight_decay: float = 1e-4
    warmup: int = 200
    seed: int = 0
    validate_every_s: float = 240.0


LOSS_WEIGHTS = {"rot": 1.0, "pos": 5.0, "vel": 0.5, "root": 5.0, "ee": 5.0, "contact": 0.1}


class WindowSource:
    """Windows of a ``MotionSet`` as torch tensors, with the ground truth's forward kinematics
    done once: turning and rescaling a window afterwards is linear, so a batch needs no FK."""

    def __init__(self, data: MotionSet, window: int) -> None:
        self.window = window
        root = torch.from_numpy(data.root.astype(np.float32))
        local = rt.quat_to_matrix(torch.from_numpy(data.quats.astype(np.float32)))
        self.offsets = torch.from_numpy(data.offsets.astype(np.float32))
        self.clip = torch.from_numpy(data.clip_of_frame())
        pos, glob = [], []
        for rows in torch.arange(len(root)).split(65536):
            p, g = forward_kinematics(SMPL_PARENTS, self.offsets[self.clip[rows]], root[rows], local[rows])
            pos.append(p[:, :BODY_JOINTS])
            glob.append(g[:, SENSOR_JOINTS])
        self.pos, self.glob = torch.cat(pos), torch.cat(glob)
        self.local = local[:, :BODY_JOINTS].contiguous()
        self.acc = torch.from_numpy(data.wrist_acc.astype(np.float32))
        self.contacts = torch.from_numpy(data.contacts.astype(np.float32))
        lengths = np.diff(data.starts)
        self.starts = torch.from_numpy(np.concatenate(
            [np.arange(s, s + n - window + 1) for s, n in zip(data.starts[:-1], lengths, strict=True) if n >= window]))

    def gather(self, starts: torch.Tensor) -> dict[str, torch.Tensor]:
        idx = starts[:, None] + torch.arange(self.window)
        return {"pos": self.pos[idx], "glob": self.glob[idx], "local": self.local[idx], "acc": self.acc[idx],
                "contacts": self.contacts[idx], "offsets": self.offsets[self.clip[starts]]}


def _random_rotations(shape: tuple[int, ...], degrees: float, gen: torch.Generator) -> torch.Tensor:
    """Rotations about random axes, each component of the rotation vector ~ N(0, degrees/sqrt(3))."""
    sigma = math.radians(degrees) / math.sqrt(3.0)
    return rt.axis_angle_to_matrix(torch.randn(shape + (3,), generator=gen) * sigma)


def simulate(batch: dict[str, torch.Tensor], cfg: ModelConfig, gen: torch.Generator | None, aug: Augment = Augment()):
    """Network input, targets and the ground truth needed by the losses for one batch.

    With ``gen`` None nothing is randomised (validation): the ideal sensors of the clip.
    """
    pos, glob, local, acc, offsets = batch["pos"], batch["glob"], batch["local"].clone(), batch["acc"], batch["offsets"]
    b = pos.shape[0]
    if gen is not None:
        yaw = (torch.rand(b, generator=gen) * 2 - 1) * math.pi
        turn = rt.axis_angle_to_matrix(torch.stack([torch.zeros(b), torch.zeros(b), yaw], -1))[:, None, None]
        scale = (aug.scale[0] + torch.rand(b, generator=gen) * (aug.scale[1] - aug.scale[0]))[:, None, None, None]
        pos = (turn @ pos[..., None])[..., 0] * scale
        acc = (turn @ acc[..., None])[..., 0] * scale
        glob = turn @ glob
        local[:, :, 0] = turn[:, 0] @ local[:, :, 0]
        offsets = offsets * scale[:, 0]
    head_pos, head_rot, wrist_rot = pos[:, :, HEAD], glob[:, :, 0], glob[:, :, 1:]
    if gen is not None:
        w = pos.shape[1]
        yaw_err = torch.randn((b, 1, 2), generator=gen) * math.radians(aug.heading_error_deg)
        frame_err = rt.axis_angle_to_matrix(yaw_err[..., None] * torch.tensor([0.0, 0.0, 1.0]))
        wrist_rot = frame_err @ wrist_rot @ _random_rotations((b, 1, 2), aug.mount_error_deg, gen)
        wrist_rot = _random_rotations((b, w, 2), aug.wrist_noise_deg, gen) @ wrist_rot
        acc = (frame_err @ acc[..., None])[..., 0] + torch.randn(acc.shape, generator=gen) * aug.accel_noise_ms2
        head_rot = head_rot @ _random_rotations((b, 1), aug.head_rot_error_deg, gen)
        head_pos = head_pos + torch.randn(head_pos.shape, generator=gen) * aug.head_pos_noise_m
    features, frame = input_features(head_pos, head_rot, wrist_rot, acc, dual=cfg.dual)
    targets = targets_from_truth(frame, head_pos, pos, local, batch["contacts"])
    truth_local_pos = frame.to_local(pos - head_pos[:, :, None])
    return features, targets, truth_local_pos, offsets


def predicted_positions(out: dict[str, torch.Tensor], offsets: torch.Tensor) -> torch.Tensor:
    """Body joint positions in the window frame, relative to the head, from the outputs."""
    rots = rt.sixd_to_matrix(out["rot6d"])
    pos, _ = forward_kinematics(BODY_PARENTS, offsets[:, None, :BODY_JOINTS], out["root"], rots)
    return pos


def losses(model: FEst, features, targets, truth_pos, offsets) -> tuple[torch.Tensor, dict[str, float], torch.Tensor]:
    out = model(features)
    pos = predicted_positions(out, offsets)
    parts = {
        "rot": F.l1_loss(out["rot6d"], rt.matrix_to_6d(targets.rotations)),
        "pos": F.l1_loss(pos, truth_pos),
        "vel": F.l1_loss(torch.diff(pos, dim=1), torch.diff(truth_pos, dim=1)) * 30.0,
        "root": F.l1_loss(out["root"], targets.root),
        "contact": F.binary_cross_entropy_with_logits(out["contact_logits"], targets.contacts),
    }
    if "end_effectors" in out:
        parts["ee"] = F.l1_loss(out["end_effectors"], targets.end_effectors)
    total = sum(LOSS_WEIGHTS[k] * v for k, v in parts.items())
    mpjpe = (pos - truth_pos).norm(dim=-1).mean()
    return total, {k: float(v.detach()) for k, v in parts.items()}, mpjpe


def input_statistics(source: WindowSource, cfg: ModelConfig, gen: torch.Generator, batches: int = 20) -> tuple[torch.Tensor, torch.Tensor]:
    feats = []
    for _ in range(batches):
        starts = source.starts[torch.randint(len(source.starts), (256,), generator=gen)]
        feats.append(simulate(source.gather(starts), cfg, gen)[0].reshape(-1, cfg.input_dim))
    stacked = torch.cat(feats)
    return stacked.mean(0), stacked.std(0).clamp_min(1e-3)


def training_body(data: MotionSet, source: WindowSource) -> tuple[torch.Tensor, torch.Tensor]:
    """The training performer's rest offsets (median over clips) and the median heights of
    its head and toe joints over frames with both feet on the floor."""
    standing = (source.contacts > 0.5).all(dim=-1)
    heights = torch.stack([source.pos[standing, HEAD, 2].median(), source.pos[standing][:, TOES, 2].median()])
    return torch.from_numpy(np.median(data.offsets, axis=0)).float(), heights


@torch.no_grad()
def validate(model: FEst, source: WindowSource, stride: int = 20) -> float:
    """Mean per-joint position error (cm) over validation windows, ideal sensors."""
    model.eval()
    starts = source.starts[::stride]
    total, count = 0.0, 0
    for chunk in starts.split(512):
        features, targets, truth_pos, offsets = simulate(source.gather(chunk), model.cfg, None)
        total += float(losses(model, features, targets, truth_pos, offsets)[2]) * len(chunk)
        count += len(chunk)
    model.train()
    return 100.0 * total / count


def train(
    train_set: MotionSet, val_set: MotionSet, out: str, cfg: ModelConfig | None = None, recipe: Recipe | None = None,
    minutes: float = 62.0, log: Callable[[str], None] = print,
) -> dict:
    """Fit F_est; writes the best checkpoint to ``out`` and returns the training summary."""
    cfg, recipe = cfg or ModelConfig(), recipe or Recipe()
    torch.manual_seed(recipe.seed)
    gen = torch.Generator().manual_seed(recipe.seed)
    train_src, val_src = WindowSource(train_set, cfg.window), WindowSource(val_set, cfg.window)
    model = FEst(cfg)
    model.input_mean, model.input_std = input_statistics(train_src, cfg, gen)
    model.body_offsets, model.body_standing_heights = training_body(train_set, train_src)
    opt = torch.optim.AdamW(model.parameters(), lr=recipe.lr, weight_decay=recipe.weight_decay)
    params = sum(p.numel() for p in model.parameters())
    log(f"model {cfg.to_json()} params {params}; train windows {len(train_src.starts)}, val windows {len(val_src.starts)}")
    start = time.perf_counter()
    budget = minutes * 60.0
    best, best_step, last_val, history = math.inf, 0, start, []
    step = 0
    while step < recipe.steps:
        elapsed = time.perf_counter() - start
        progress = max(step / recipe.steps, elapsed / budget)
        if progress >= 1.0:
            break
        lr = scheduled_lr(recipe.lr, recipe.warmup, step, progress)
        starts = train_src.starts[torch.randint(len(train_src.starts), (recipe.batch,), generator=gen)]
        total, parts, mpjpe = losses(model, *simulate(train_src.gather(starts), cfg, gen))
        optimiser_step(opt, model, total, lr)
        step += 1
        if step % 50 == 0:
            log(f"step {step} {elapsed:.0f}s lr {lr:.2e} loss {float(total):.4f} mpjpe {100 * float(mpjpe):.2f}cm "
                + " ".join(f"{k} {v:.4f}" for k, v in parts.items()))
        if time.perf_counter() - last_val > recipe.validate_every_s or step == recipe.steps:
            last_val = time.perf_counter()
            val = validate(model, val_src)
            history.append((step, round(last_val - start), round(val, 3)))
            log(f"validation step {step}: window MPJPE {val:.2f} cm (best {min(best, val):.2f})")
            if val < best:
                best, best_step = val, step
                save_checkpoint(out, model, _summary(cfg, recipe, minutes, params, step, best_step, best, start, history, train_set, val_set))
    val = validate(model, val_src)
    history.append((step, round(time.perf_counter() - start), round(val, 3)))
    if val < best:
        best, best_step = val, step
        save_checkpoint(out, model, _summary(cfg, recipe, minutes, params, step, best_step, best, start, history, train_set, val_set))
    summary = _summary(cfg, recipe, minutes, params, step, best_step, best, start, history, train_set, val_set)
    log(f"done: {step} steps in {summary['train_seconds']:.0f} s, best window MPJPE {best:.2f} cm at step {best_step}")
    return summary


def train_from_archive(out: str, minutes: float, seed: int = 0, steps: int = Recipe.steps, dual: bool = True,
                       two_stage: bool = True, archive: str | None = None, threads: int = 2) -> dict:
    """What ``python -m mee_addon train`` runs: the cached data, the fixed split, the recipe."""
    from . import dataset

    torch.set_num_threads(threads)
    data = dataset.load(archive or dataset.DEFAULT_ARCHIVE)
    train_set, val_set = data.split()
    cfg = ModelConfig(dual=dual, two_stage=two_stage)
    return train(train_set, val_set, out, cfg, Recipe(steps=steps, seed=seed), minutes, log=lambda m: print(m, flush=True))


def _summary(cfg, recipe, minutes, params, step, best_step, best, start, history, train_set, val_set) -> dict:
    return {
        "config": cfg.to_json(), "recipe": recipe.__dict__, "augment": Augment().__dict__, "loss_weights": LOSS_WEIGHTS,
        "minutes_cap": minutes, "parameters": params, "steps_run": step, "best_step": best_step,
        "val_window_mpjpe_cm": round(best, 3), "train_seconds": round(time.perf_counter() - start, 1),
        "validation_history": history, "train_clips": len(train_set.names), "train_frames": int(train_set.starts[-1]),
        "val_clips": len(val_set.names), "val_frames": int(val_set.starts[-1]), "torch": torch.__version__,
        "threads": torch.get_num_threads(),
    }
