"""Training F_est on the Bandai Namco clips: ``python -m mee_addon train``.

Each step draws 40-frame windows from the training clips, turns and rescales them at random
(a new performer facing a new way), computes the sensor inputs by forward kinematics with
the noise real captures add (sensor noise, a few degrees of calibration error on each watch,
a slightly wrong head), and fits the outputs with rotation, position, velocity, root,
end-effector and contact losses. The schedule is a fixed number of steps (cosine decay), so
a seed reproduces a run; ``minutes`` caps the wall time and compresses the schedule if the
machine is slower. The checkpoint kept is the one with the best validation MPJPE. The clips
are the archive's and a few sessions of the calibration protocol (``protocol_clips``), which
opens every take and which no archive clip holds.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
import torch
from torch.nn import functional as F

from .. import rotations_torch as rt
from ..skeleton import SMPL_PARENTS
from .checkpoint import save_checkpoint
from .dataset import FPS, MotionSet, clip_styles
from .features import BODY_JOINTS, HEAD, input_features, targets_from_truth
from .inputs import SensorInputs
from .kinematics import forward_kinematics
from .model import FEst, ModelConfig
from .schedule import optimiser_step, scheduled_lr
from .windows import MotionAugment, WindowSource

TOES = [10, 11]
BODY_PARENTS = SMPL_PARENTS[:BODY_JOINTS]
GRAVITY = torch.tensor([0.0, 0.0, 9.81])


@dataclass(frozen=True)
class SensorNoise:
    """What real sensors add to the ideal inputs (angles in degrees, lengths in metres).

    A watch's attitude filter is wrong by a small heading (it has no magnetometer to hold it)
    that drifts slowly, and by a small tilt, which also leaks gravity into the world
    acceleration it reports; its accelerometer has a bias; Bluetooth drops samples, which
    the watch app repeats.
    """

    mount_error_deg: float = 4.0  # per watch and window: sensor-to-wrist offset error
    heading_error_deg: float = 3.0  # per watch and window: reference-frame yaw error
    heading_drift_deg_s: float = 0.5  # per watch and window: the yaw error's rate of change
    tilt_error_deg: float = 1.0  # per watch and window: the attitude's error about horizontal axes
    wrist_noise_deg: float = 0.5  # per frame
    accel_bias_ms2: float = 0.1  # per watch and window, each axis
    accel_noise_ms2: float = 0.15  # per frame
    dropout_probability: float = 0.1  # per watch and window: a run of repeated samples
    dropout_frames: tuple[int, int] = (2, 10)
    head_rot_error_deg: float = 1.0  # per window
    head_pos_noise_m: float = 0.005  # per frame
    #: Camera tracking's own errors, off unless ``slam_head``: per window a white noise of up to
    #: this (uniform), a drift at a constant velocity (horizontal, vertical; standard deviations
    #: per axis) and a height off by a constant.
    head_pos_noise_max_m: float = 0.0
    head_drift_m_s: tuple[float, float] = (0.0, 0.0)
    head_height_error_m: float = 0.0

    @classmethod
    def ideal_watches(cls) -> SensorNoise:
        """The first recipe's: constant calibration errors and white noise, nothing that drifts or drops."""
        return cls(3.0, 2.0, 0.0, 0.0, 0.5, 0.0, 0.1, 0.0, (2, 10), 1.0, 0.005)

    def slam_head(self) -> SensorNoise:
        """These watches with a head as camera tracking gives it on the synthetic takes
        (docs/camera-tracking.md, weights README *What the pipeline's figure is made of*): white
        noise 0.2-1.3 cm a frame, 1.3-5.9 cm of drift across the floor within a window, heights
        4-10 cm off over a performance. The ideal head's 5 mm noise stays under them."""
        return replace(self, head_pos_noise_max_m=0.013, head_drift_m_s=(0.025, 0.01), head_height_error_m=0.05)


#: The velocity term was 0.5 in the first recipe; 2.0 (with the regularisation below) gave the
#: style no model trained on 6.53 cm instead of 7.03 and 29.9 cm/s instead of 34.0 (weights README).
LOSS_WEIGHTS = {"rot": 1.0, "pos": 5.0, "vel": 2.0, "root": 5.0, "ee": 5.0, "contact": 0.1}
#: Dropout in the encoder layers, with AdamW's weight decay at 0.05 (the first recipe had none and 1e-4).
DEFAULT_DROPOUT = 0.1


@dataclass(frozen=True)
class Recipe:
    steps: int = 5000
    batch: int = 96
    lr: float = 1e-3
    weight_decay: float = 0.05
    warmup: int = 200
    seed: int = 0
    validate_every_s: float = 240.0
    motion: MotionAugment = MotionAugment()
    sensors: SensorNoise = SensorNoise()
    #: How often a window comes from dataset 1 (None: as often as its frames say, about 7 %).
    #: Dataset 1 is few frames but most of the contents (dash, bow, punch, kick, dance) and
    #: styles, so drawing it a third of the time keeps its variety from drowning in dataset 2.
    dataset_1_share: float | None = 1 / 3
    #: The velocity loss's weight (LOSS_WEIGHTS' by default): heavier trades position error
    #: for smoother motion on styles the model has not seen.
    velocity_weight: float = LOSS_WEIGHTS["vel"]
    #: Calibration-protocol sessions added to the training clips (``protocol_clips``), about
    #: 8 % of the frames of the archive's dataset 2: every take opens with the protocol. Named
    #: like no archive clip, they are drawn with dataset 2's windows (about 5 % of windows when
    #: dataset 1 has its share); their standing frames count towards the body's standing heights,
    #: which is right, since they are the training performers standing.
    protocol_sessions: int = 20

    @property
    def loss_weights(self) -> dict[str, float]:
        return {**LOSS_WEIGHTS, "vel": self.velocity_weight}


#: The augmentations ``--augment`` can leave out, for the ablations (``balance``: dataset 1's share).
AUGMENT_PARTS = ("mirror", "body", "speed", "watch", "balance")


def recipe_with(parts: set[str], **fields) -> Recipe:
    """A recipe using only the named augmentations, the others as the first recipe had them
    (for the ablations); ``fields`` set the rest, which are otherwise the default recipe's,
    the protocol sessions included (``protocol_sessions=0`` for the first recipe's data)."""
    unknown = parts - set(AUGMENT_PARTS)
    if unknown:
        raise ValueError(f"unknown augmentations {sorted(unknown)}; choose from {', '.join(AUGMENT_PARTS)}")
    full, first = MotionAugment(), MotionAugment.none()
    motion = MotionAugment(
        full.mirror_probability if "mirror" in parts else 0.0,
        full.bone_scale if "body" in parts else 0.0,
        full.stature_m if "body" in parts else first.stature_m,
        full.speed if "speed" in parts else first.speed,
    )
    return Recipe(motion=motion, sensors=SensorNoise() if "watch" in parts else SensorNoise.ideal_watches(),
                  dataset_1_share=Recipe.dataset_1_share if "balance" in parts else None, **fields)


class WindowDraw:
    """Random training windows: uniformly over all windows, or with dataset 1 drawn at a set share."""

    def __init__(self, data: MotionSet, source: WindowSource, dataset_1_share: float | None) -> None:
        first_dataset = np.array([name.startswith("dataset-1") for name in data.names])[source.clip[source.starts].numpy()]
        self.pools = [source.starts] if dataset_1_share is None else [
            source.starts[torch.from_numpy(first_dataset)], source.starts[torch.from_numpy(~first_dataset)]]
        if any(len(pool) == 0 for pool in self.pools):
            self.pools = [source.starts]
        self.share = dataset_1_share

    def __call__(self, count: int, gen: torch.Generator) -> torch.Tensor:
        if len(self.pools) == 1:
            pool = self.pools[0]
            return pool[torch.randint(len(pool), (count,), generator=gen)]
        first = torch.rand(count, generator=gen) < self.share
        picks = [pool[torch.randint(len(pool), (count,), generator=gen)] for pool in self.pools]
        return torch.where(first, picks[0], picks[1])


def _random_rotations(shape: tuple[int, ...], degrees: float, gen: torch.Generator) -> torch.Tensor:
    """Rotations about random axes, each component of the rotation vector ~ N(0, degrees/sqrt(3))."""
    sigma = math.radians(degrees) / math.sqrt(3.0)
    return rt.axis_angle_to_matrix(torch.randn(shape + (3,), generator=gen) * sigma)


def _about_z(angle: torch.Tensor) -> torch.Tensor:
    return rt.axis_angle_to_matrix(angle[..., None] * torch.tensor([0.0, 0.0, 1.0]))


def watch_errors(wrist_rot: torch.Tensor, acc: torch.Tensor, noise: SensorNoise,
                 gen: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """The watches' rotations (B, W, 2, 3, 3) and world accelerations (B, W, 2, 3) as real ones report them."""
    b, w = acc.shape[:2]
    seconds = (torch.arange(w) - (w - 1) / 2) / FPS
    heading = (torch.randn((b, 1, 2), generator=gen) * noise.heading_error_deg
               + torch.randn((b, 1, 2), generator=gen) * noise.heading_drift_deg_s * seconds[:, None])
    tilt_axis = torch.cat([torch.randn((b, 1, 2, 2), generator=gen), torch.zeros(b, 1, 2, 1)], -1)
    tilt = rt.axis_angle_to_matrix(tilt_axis * math.radians(noise.tilt_error_deg) / math.sqrt(2.0))
    attitude = _about_z(torch.deg2rad(heading)) @ tilt
    wrist_rot = attitude @ wrist_rot @ _random_rotations((b, 1, 2), noise.mount_error_deg, gen)
    wrist_rot = _random_rotations((b, w, 2), noise.wrist_noise_deg, gen) @ wrist_rot
    acc = (attitude @ (acc + GRAVITY)[..., None])[..., 0] - GRAVITY
    acc = acc + torch.randn((b, 1, 2, 3), generator=gen) * noise.accel_bias_ms2
    acc = acc + torch.randn(acc.shape, generator=gen) * noise.accel_noise_ms2
    return _dropouts(wrist_rot, acc, noise, gen)


def with_watch_errors(inputs: SensorInputs, seed: int, noise: SensorNoise = SensorNoise()) -> SensorInputs:
    """A whole take's sensors with its watches erring as ``watch_errors`` makes training's, the take
    as one window: to score F_est on watches like real ones rather than on ideal signals."""
    rot, acc = watch_errors(torch.from_numpy(inputs.wrist_rot[None]).float(), torch.from_numpy(inputs.wrist_acc[None]).float(),
                            noise, torch.Generator().manual_seed(seed))
    return replace(inputs, wrist_rot=rot[0].double().numpy(), wrist_acc=acc[0].double().numpy())


def _tracking_errors(shape: torch.Size, noise: SensorNoise, gen: torch.Generator) -> torch.Tensor:
    """Per window (B, W, 3): a white noise of its own size, a drift through the window's centre
    and a height offset, as camera tracking errs. A constant horizontal offset is left out: the
    window frame is centred on the head, so it would change nothing. Off, it draws nothing, so
    every recipe from before it keeps its random stream and a seed still repeats its run."""
    if not (noise.head_pos_noise_max_m or any(noise.head_drift_m_s) or noise.head_height_error_m):
        return torch.zeros(shape)
    b, w = shape[:2]
    seconds = (torch.arange(w) - (w - 1) / 2) / FPS
    white = torch.randn(shape, generator=gen) * torch.rand((b, 1, 1), generator=gen) * noise.head_pos_noise_max_m
    drift = torch.randn((b, 1, 3), generator=gen) * torch.tensor([noise.head_drift_m_s[0]] * 2 + [noise.head_drift_m_s[1]])
    height = torch.randn((b, 1, 1), generator=gen) * noise.head_height_error_m * torch.tensor([0.0, 0.0, 1.0])
    return white + drift * seconds[:, None] + height


def _dropouts(wrist_rot: torch.Tensor, acc: torch.Tensor, noise: SensorNoise, gen: torch.Generator):
    """Per watch, maybe one run of samples repeating the last one before it."""
    b, w = acc.shape[:2]
    frames = torch.arange(w)[None, :, None].expand(b, w, 2)
    dropped = torch.rand((b, 1, 2), generator=gen) < noise.dropout_probability
    length = torch.randint(noise.dropout_frames[0], noise.dropout_frames[1] + 1, (b, 1, 2), generator=gen)
    first = torch.randint(1, w, (b, 1, 2), generator=gen)
    held = dropped & (frames >= first) & (frames < first + length)
    source = torch.where(held, first - 1, frames)
    rot = torch.gather(wrist_rot, 1, source[..., None, None].expand_as(wrist_rot))
    return rot, torch.gather(acc, 1, source[..., None].expand_as(acc))


def training_batch(source: WindowSource, starts: torch.Tensor, gen: torch.Generator | None,
                   recipe: Recipe) -> dict[str, torch.Tensor]:
    """Windows as recorded (``gen`` None, validation) or by a new performer each."""
    return source.gather(starts) if gen is None else source.augmented(starts, gen, recipe.motion)


def simulate(batch: dict[str, torch.Tensor], cfg: ModelConfig, gen: torch.Generator | None,
             noise: SensorNoise = SensorNoise()):
    """Network input, targets and the ground truth needed by the losses for one batch.

    With ``gen`` None nothing is randomised (validation): the ideal sensors of the clip.
    Otherwise each window faces a random way and its sensors err as ``noise`` says.
    """
    pos, glob, local, acc, offsets = batch["pos"], batch["glob"], batch["local"].clone(), batch["acc"], batch["offsets"]
    b = pos.shape[0]
    if gen is not None:
        turn = _about_z((torch.rand(b, generator=gen) * 2 - 1) * math.pi)[:, None, None]
        pos = (turn @ pos[..., None])[..., 0]
        acc = (turn @ acc[..., None])[..., 0]
        glob = turn @ glob
        local[:, :, 0] = turn[:, 0] @ local[:, :, 0]
    head_pos, head_rot, wrist_rot = pos[:, :, HEAD], glob[:, :, 0], glob[:, :, 1:]
    if gen is not None:
        wrist_rot, acc = watch_errors(wrist_rot, acc, noise, gen)
        head_rot = head_rot @ _random_rotations((b, 1), noise.head_rot_error_deg, gen)
        head_pos = head_pos + torch.randn(head_pos.shape, generator=gen) * noise.head_pos_noise_m
        head_pos = head_pos + _tracking_errors(head_pos.shape, noise, gen)
    features, frame = input_features(head_pos, head_rot, wrist_rot, acc, dual=cfg.dual, integrated=cfg.integrated)
    targets = targets_from_truth(frame, head_pos, pos, local, batch["contacts"])
    truth_local_pos = frame.to_local(pos - head_pos[:, :, None])
    return features, targets, truth_local_pos, offsets


def predicted_positions(out: dict[str, torch.Tensor], offsets: torch.Tensor) -> torch.Tensor:
    """Body joint positions in the window frame, relative to the head, from the outputs."""
    rots = rt.sixd_to_matrix(out["rot6d"])
    pos, _ = forward_kinematics(BODY_PARENTS, offsets[:, None, :BODY_JOINTS], out["root"], rots)
    return pos


def losses(model: FEst, features, targets, truth_pos, offsets,
           weights: dict[str, float] = LOSS_WEIGHTS) -> tuple[torch.Tensor, dict[str, float], torch.Tensor]:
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
    total = sum(weights[k] * v for k, v in parts.items())
    mpjpe = (pos - truth_pos).norm(dim=-1).mean()
    return total, {k: float(v.detach()) for k, v in parts.items()}, mpjpe


def input_statistics(source: WindowSource, draw: WindowDraw, cfg: ModelConfig, recipe: Recipe, gen: torch.Generator,
                     batches: int = 20) -> tuple[torch.Tensor, torch.Tensor]:
    feats = []
    for _ in range(batches):
        starts = draw(256, gen)
        feats.append(simulate(training_batch(source, starts, gen, recipe), cfg, gen, recipe.sensors)[0].reshape(-1, cfg.input_dim))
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
    train_set: MotionSet, val_sets: dict[str, MotionSet], out: str, cfg: ModelConfig | None = None,
    recipe: Recipe | None = None, minutes: float = 62.0, log: Callable[[str], None] = print,
) -> dict:
    """Fit F_est on ``train_set`` and the recipe's protocol sessions; writes the checkpoint best
    on the first of ``val_sets`` to ``out`` and the final one beside it (``last_checkpoint_path``),
    and returns the training summary. The first set is what a model is chosen by (unseen
    styles); every set's figure is logged and kept in the history. The final weights are kept
    too because the best on unseen styles can come early, while the seen styles go on improving."""
    cfg, recipe = cfg or ModelConfig(), recipe or Recipe()
    if recipe.protocol_sessions > 0:
        from .protocol_clips import protocol_sessions

        train_set = train_set.joined(protocol_sessions(train_set, recipe.protocol_sessions, recipe.seed))
    torch.manual_seed(recipe.seed)
    gen = torch.Generator().manual_seed(recipe.seed)
    train_src = WindowSource(train_set, cfg.window)
    val_srcs = {name: WindowSource(data, cfg.window) for name, data in val_sets.items()}
    chooser = next(iter(val_srcs))
    model = FEst(cfg)
    draw = WindowDraw(train_set, train_src, recipe.dataset_1_share)
    model.input_mean, model.input_std = input_statistics(train_src, draw, cfg, recipe, gen)
    model.body_offsets, model.body_standing_heights = training_body(train_set, train_src)
    model.mirror_twists = train_src.twists
    opt = torch.optim.AdamW(model.parameters(), lr=recipe.lr, weight_decay=recipe.weight_decay)
    params = sum(p.numel() for p in model.parameters())
    log(f"model {cfg.to_json()} params {params}; train windows {len(train_src.starts)}, validation windows "
        + ", ".join(f"{name} {len(src.starts)}" for name, src in val_srcs.items()))
    start = time.perf_counter()
    budget = minutes * 60.0
    run = {"best": math.inf, "best_step": 0, "history": []}

    def summary(step: int) -> dict:
        return _summary(cfg, recipe, minutes, params, step, run, start, train_set, val_sets)

    def check(step: int) -> None:
        figures = {name: round(validate(model, src), 3) for name, src in val_srcs.items()}
        run["history"].append({"step": step, "seconds": round(time.perf_counter() - start), **figures})
        log(f"validation step {step}: window MPJPE " + ", ".join(f"{n} {v:.2f} cm" for n, v in figures.items())
            + f" (best {chooser} {min(run['best'], figures[chooser]):.2f})")
        if figures[chooser] < run["best"]:
            run["best"], run["best_step"] = figures[chooser], step
            save_checkpoint(out, model, summary(step))

    last_val, step = start, 0
    while step < recipe.steps:
        elapsed = time.perf_counter() - start
        progress = max(step / recipe.steps, elapsed / budget)
        if progress >= 1.0:
            break
        lr = scheduled_lr(recipe.lr, recipe.warmup, step, progress)
        starts = draw(recipe.batch, gen)
        batch = simulate(training_batch(train_src, starts, gen, recipe), cfg, gen, recipe.sensors)
        total, parts, mpjpe = losses(model, *batch, recipe.loss_weights)
        optimiser_step(opt, model, total, lr)
        step += 1
        if step % 50 == 0:
            log(f"step {step} {elapsed:.0f}s lr {lr:.2e} loss {float(total.detach()):.4f} mpjpe {100 * float(mpjpe.detach()):.2f}cm "
                + " ".join(f"{k} {v:.4f}" for k, v in parts.items()))
        if time.perf_counter() - last_val > recipe.validate_every_s and step < recipe.steps:
            last_val = time.perf_counter()
            check(step)
    check(step)
    result = summary(step)
    save_checkpoint(last_checkpoint_path(out), model, result)
    log(f"done: {step} steps in {result['train_seconds']:.0f} s, best window MPJPE ({chooser}) {run['best']:.2f} cm "
        f"at step {run['best_step']}")
    return result


def last_checkpoint_path(out: str | os.PathLike) -> Path:
    """Where ``train`` writes its final weights: ``fest.safetensors`` -> ``fest-last.safetensors``."""
    out = Path(out)
    return out.with_name(f"{out.stem}-last{out.suffix}")


def train_from_archive(out: str, minutes: float, seed: int = 0, steps: int = Recipe.steps, dual: bool = True,
                       two_stage: bool = True, archive: str | None = None, threads: int = 2,
                       augment: set[str] | None = None, dropout: float = DEFAULT_DROPOUT, weight_decay: float = Recipe.weight_decay,
                       velocity_weight: float = Recipe.velocity_weight, unseen_styles: tuple[str, ...] | None = None,
                       protocol_sessions: int = Recipe.protocol_sessions, input_dropout: float = 0.0,
                       width: int = ModelConfig.width, integrated: bool = False,
                       slam_head: bool = False, pose_jitter: float = 0.0) -> dict:
    """What ``python -m mee_addon train`` runs: the cached data, the split (dataset 1's
    ``unseen_styles`` held out, the fixed three by default), the recipe with the named
    augmentations (all of them by default)."""
    from . import dataset

    torch.set_num_threads(threads)
    data = dataset.load(archive or dataset.DEFAULT_ARCHIVE)
    train_set, val_sets = data.split_validation(unseen_styles)
    cfg = ModelConfig(dual=dual, two_stage=two_stage, dropout=dropout, input_dropout=input_dropout,
                      width=width, feedforward=2 * width, integrated=integrated)
    recipe = recipe_with(set(AUGMENT_PARTS) if augment is None else augment, steps=steps, seed=seed,
                         weight_decay=weight_decay, velocity_weight=velocity_weight, protocol_sessions=protocol_sessions)
    if slam_head:
        recipe = replace(recipe, sensors=recipe.sensors.slam_head())
    if pose_jitter > 0:
        recipe = replace(recipe, motion=replace(recipe.motion, pose_jitter=pose_jitter))
    return train(train_set, val_sets, out, cfg, recipe, minutes, log=lambda m: print(m, flush=True))


def _summary(cfg: ModelConfig, recipe: Recipe, minutes: float, params: int, step: int, run: dict, start: float,
             train_set: MotionSet, val_sets: dict[str, MotionSet]) -> dict:
    return {
        "config": cfg.to_json(), "recipe": asdict(recipe), "loss_weights": recipe.loss_weights,
        "minutes_cap": minutes, "parameters": params, "steps_run": step, "best_step": run["best_step"],
        "chosen_by": next(iter(val_sets)), "val_window_mpjpe_cm": round(run["best"], 3),
        "train_seconds": round(time.perf_counter() - start, 1), "validation_history": run["history"],
        "train_clips": len(train_set.names), "train_frames": int(train_set.starts[-1]),
        "validation_sets": {name: {"clips": len(v.names), "frames": int(v.starts[-1]), "styles": clip_styles(v.names)}
                            for name, v in val_sets.items()},
        "torch": torch.__version__, "threads": torch.get_num_threads(),
    }
