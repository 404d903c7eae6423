"""Training data for F_est: the Bandai Namco clips retargeted, with their synthetic wrist IMU.

Reading and retargeting 2769 BVH files takes a minute or two, so the result is cached as one
``.npz`` outside the repository (``~/.cache/mee-for-blender/``); the clips themselves are
read straight from the archive and never written out. Only what cannot be derived cheaply
per batch is stored: root translations, local rotations, the wrist accelerations of
supplement equation 3 (n = 4, window-7 average) and foot-contact labels. Everything that
depends on the augmentation (yaw, scale) is linear in these and is applied in ``train``.
"""

from __future__ import annotations

import os
import re
import tarfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..bvh import read_bvh
from ..capture.imu_stream import smooth_acceleration
from ..errors import InputError
from ..imu_acceleration import ACCEL_STEP, as_equation_3, box_average, finite_difference_acceleration
from ..motion import Motion
from ..retarget import retarget
from ..skeleton import SMPL_JOINTS

DEFAULT_ARCHIVE = Path(__file__).resolve().parents[3] / "shared" / "data" / "bandai-namco-motion.tar.xz"
CACHE_DIR = Path(os.environ.get("MEE_CACHE", Path.home() / ".cache" / "mee-for-blender"))
CACHE_VERSION = 1
FPS = 30.0
WRISTS = (SMPL_JOINTS.index("left_wrist"), SMPL_JOINTS.index("right_wrist"))
#: Per foot: the ankle and the toe joint; a foot is planted when either one rests on the floor.
FEET = ((SMPL_JOINTS.index("left_ankle"), SMPL_JOINTS.index("left_foot")),
        (SMPL_JOINTS.index("right_ankle"), SMPL_JOINTS.index("right_foot")))
CONTACT_HEIGHT_M = 0.04
CONTACT_SPEED_MS = 0.5

#: Validation split, fixed, in two parts that answer two questions. Unseen styles: every clip
#: of three of dataset 1's styles, never trained on, which is what a user's own way of moving
#: is to F_est; models are chosen by this figure. Seen styles: dataset 2's takes whose number
#: ends in 5 (005, 015, 025, ...), every content and style, other takes of what training saw.
UNSEEN_STYLES_DATASET_1 = ("happy", "chimpira", "musical")
VALIDATION_TAKE_DIGIT_DATASET_2 = "5"
VALIDATION_SETS = ("unseen_styles", "seen_styles")
_NAME = re.compile(r"(dataset-[12])_(.+)_([^_]+)_(\d+)\.bvh$")


def validation_set(name: str, unseen_styles: tuple[str, ...] = UNSEEN_STYLES_DATASET_1) -> str | None:
    """Which validation set a clip (by file name) belongs to, or None for a training clip.
    ``unseen_styles`` are the dataset-1 styles held out whole; a run that must compare with a
    model trained on more styles holds out fewer (``train --unseen-styles happy``)."""
    match = _NAME.search(name)
    if match is None:
        return None
    dataset, _content, style, take = match.groups()
    if dataset == "dataset-1":
        return "unseen_styles" if style in unseen_styles else None
    return "seen_styles" if take.endswith(VALIDATION_TAKE_DIGIT_DATASET_2) else None


def clip_styles(names: list[str]) -> list[str]:
    """The styles the clips (by file name) perform, sorted, so a summary says what a set held."""
    return sorted({m.group(3) for m in map(_NAME.search, names) if m})


def is_validation(name: str) -> bool:
    """Whether a clip (by file name) belongs to the fixed validation split, either set."""
    return validation_set(name) is not None


#: Frames of the moving average over wrist accelerations at FPS, as supplement 3.2 smooths real watches.
ACCELERATION_WINDOW = 7


def acceleration_window(fps: float) -> int:
    """The moving average's length at ``fps`` covering the time training's covers at FPS (odd, so centred)."""
    return 2 * int(round((ACCELERATION_WINDOW * fps / FPS - 1) / 2)) + 1


def wrist_acceleration(positions: np.ndarray, fps: float) -> np.ndarray:
    """World acceleration of both wrist joints (T, 2, 3) as the watches report it after import:
    supplement equation 3 with n = 4, then the moving average of real data."""
    acc = finite_difference_acceleration(positions[:, list(WRISTS)].reshape(len(positions), -1), fps)
    return smooth_acceleration(acc, acceleration_window(fps)).reshape(-1, 2, 3)


def filter_lengths(fps: float) -> tuple[float, float]:
    """Equation 3's step and the moving average's length, in frames at ``fps`` (any, not only
    whole frames), covering the times they cover at FPS: at 24 fps 3.2 and 5.6 frames."""
    return ACCEL_STEP * fps / FPS, ACCELERATION_WINDOW * fps / FPS


def measured_acceleration_as_trained(acceleration: np.ndarray, fps: float) -> np.ndarray:
    """A watch's true acceleration (T, ...) on frames at ``fps`` as ``wrist_acceleration`` derives
    one from positions at FPS: equation 3's difference (``as_equation_3``), then the moving average,
    each over the time it covers at FPS (``filter_lengths``). Read as it is, a real watch's 2 Hz
    swing would be 1.27 times what F_est learned from. Values beyond the ends are taken as held."""
    step, box = filter_lengths(fps)
    return box_average(as_equation_3(acceleration, step), box)


def contact_labels(positions: np.ndarray, fps: float, floor_z: float = 0.0) -> np.ndarray:
    """Foot contacts (T, 2) from the ground truth: a foot's ankle or toe within 4 cm of its
    lowest height in the clip and slower than 0.5 m/s."""
    labels = np.zeros((len(positions), 2), dtype=bool)
    speed = np.zeros(positions.shape[:2])
    speed[1:] = np.linalg.norm(np.diff(positions, axis=0), axis=-1) * fps
    speed[0] = speed[1] if len(speed) > 1 else 0.0
    for side, joints in enumerate(FEET):
        for j in joints:
            rest = max(np.percentile(positions[:, j, 2], 2), floor_z)
            labels[:, side] |= (positions[:, j, 2] < rest + CONTACT_HEIGHT_M) & (speed[:, j] < CONTACT_SPEED_MS)
    return labels


@dataclass(frozen=True)
class MotionSet:
    """Clips laid end to end: per-frame arrays and where each clip starts."""

    names: list[str]
    starts: np.ndarray  # (C + 1,) frame index of each clip's start, then the total
    offsets: np.ndarray  # (C, 24, 3) skeleton rest offsets, metres
    root: np.ndarray  # (N, 3)
    quats: np.ndarray  # (N, 24, 4) local rotations, xyzw
    wrist_acc: np.ndarray  # (N, 2, 3)
    contacts: np.ndarray  # (N, 2) bool

    def clip_of_frame(self) -> np.ndarray:
        return np.repeat(np.arange(len(self.names)), np.diff(self.starts))

    def subset(self, keep: np.ndarray) -> MotionSet:
        """The clips whose indices are in ``keep``, in order."""
        pieces = [np.arange(self.starts[c], self.starts[c + 1]) for c in keep]
        frames = np.concatenate(pieces) if pieces else np.zeros(0, dtype=int)
        lengths = np.array([len(p) for p in pieces], dtype=int)
        return MotionSet(
            [self.names[c] for c in keep], np.concatenate([[0], np.cumsum(lengths)]), self.offsets[keep],
            self.root[frames], self.quats[frames], self.wrist_acc[frames], self.contacts[frames],
        )

    @classmethod
    def from_parts(cls, names: list[str], offsets: list[np.ndarray], parts: list[dict[str, np.ndarray]]) -> MotionSet:
        """Clips made in memory (``clip_arrays`` each, such as the protocol sessions) laid end to
        end, so they train like the archive's cached ones."""
        lengths = [len(p["root"]) for p in parts]
        return cls(
            names, np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64), np.array(offsets, dtype=np.float32),
            *(np.concatenate([p[k] for p in parts]).astype(np.float32 if k != "contacts" else bool)
              for k in ("root", "quats", "wrist_acc", "contacts")),
        )

    def joined(self, other: MotionSet) -> MotionSet:
        """These clips, then ``other``'s: one set to draw windows from, so added clips are drawn
        as often as their frames say and the split rules still read every name."""
        return MotionSet(
            self.names + other.names, np.concatenate([self.starts, self.starts[-1] + other.starts[1:]]),
            *(np.concatenate([getattr(self, k), getattr(other, k)]) for k in ("offsets", "root", "quats", "wrist_acc", "contacts")),
        )

    def dataset_1_styles(self) -> list[str]:
        """The styles of dataset 1's clips, sorted: what ``--unseen-styles`` may name."""
        return clip_styles([n for n in self.names if "dataset-1_" in n])

    def split(self) -> tuple[MotionSet, MotionSet]:
        """(training, validation) by the fixed rule of ``is_validation``."""
        val = np.array([is_validation(n) for n in self.names])
        return self.subset(np.flatnonzero(~val)), self.subset(np.flatnonzero(val))

    def split_validation(self, unseen_styles: tuple[str, ...] | None = None) -> tuple[MotionSet, dict[str, MotionSet]]:
        """(training, each validation set by name, unseen styles first). Styles named here must
        exist, or a typo would hold out nothing and choose the model on an empty set."""
        missing = sorted(set(unseen_styles or ()) - set(self.dataset_1_styles()))
        unseen_styles = unseen_styles or UNSEEN_STYLES_DATASET_1
        if missing:
            raise InputError("--unseen-styles", f"dataset 1 has no clips of the style(s) {', '.join(missing)}",
                             f"Name styles from: {', '.join(self.dataset_1_styles())}")
        kinds = np.array([validation_set(n, unseen_styles) or "" for n in self.names])
        return self.subset(np.flatnonzero(kinds == "")), {k: self.subset(np.flatnonzero(kinds == k)) for k in VALIDATION_SETS}


def clip_arrays(motion: Motion) -> dict[str, np.ndarray]:
    """What the training set keeps of one retargeted clip."""
    positions = motion.joint_positions()
    return {
        "root": motion.root_translation, "quats": motion.local_rotations,
        "wrist_acc": wrist_acceleration(positions, motion.fps), "contacts": contact_labels(positions, motion.fps),
    }


def build(archive: str | os.PathLike = DEFAULT_ARCHIVE, min_frames: int = 40) -> MotionSet:
    """Every clip of the archive at least ``min_frames`` long, retargeted (reads the archive once)."""
    if not Path(archive).exists():
        raise InputError(archive, "not found", "Pass the Bandai Namco archive (bandai-namco-motion.tar.xz) with --data")
    names, offsets, parts = [], [], []
    with tarfile.open(archive) as tar:
        for member in tar:
            if not member.name.endswith(".bvh"):
                continue
            text = tar.extractfile(member).read().decode("utf-8", errors="replace")
            motion = retarget(read_bvh(member.name, text))
            if abs(motion.fps - FPS) > 1e-6 or motion.num_frames < min_frames:
                continue
            names.append(Path(member.name).name)
            offsets.append(motion.skeleton.offsets)
            parts.append(clip_arrays(motion))
    return MotionSet.from_parts(names, offsets, parts)


def load(archive: str | os.PathLike = DEFAULT_ARCHIVE) -> MotionSet:
    """The archive's training arrays, from the cache when it matches the archive."""
    stat = Path(archive).stat() if Path(archive).exists() else None
    tag = f"v{CACHE_VERSION}-{stat.st_size if stat else 0}"
    cache = CACHE_DIR / f"fest-bandai-{tag}.npz"
    if cache.exists():
        with np.load(cache) as data:
            return MotionSet([str(n) for n in data["names"]], data["starts"], data["offsets"], data["root"],
                             data["quats"], data["wrist_acc"], data["contacts"])
    data = build(archive)
    cache.parent.mkdir(parents=True, exist_ok=True)
    tmp = cache.with_suffix(".partial.npz")
    np.savez(tmp, names=np.array(data.names), starts=data.starts, offsets=data.offsets, root=data.root,
             quats=data.quats, wrist_acc=data.wrist_acc, contacts=data.contacts)
    os.replace(tmp, cache)
    return data
