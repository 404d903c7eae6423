"""F_est on both validation sets, ground-truth head: markdown tables of the metrics.

Usage: python scripts/eval_fest_split.py [--weights LABEL=PATH ...] [--overlap N ...] [--smooth S ...] [--mirror 0|1 ...]
                                         [--reach 0|1 ...] [--lock-feet 0|1 ...] [--watch-paths 0|1 ...] [--head-pin 0|1 ...]
                                         [--watches ideal|noisy|real|real-unfiltered|real-dropouts|real-dropouts-unmarked ...] [--other-body] [--mirrored]
                                         [--archive FILE] [--out TABLE.md] [--json]
Reads the validation clips straight from the archive (the fixed split of
``mee_addon.estimation.dataset``: unseen styles, then other takes of seen styles), synthesises
their sensors, estimates each clip as one take and scores it over every frame. Means are over
frames of each set. ``--overlap`` scores each model with that many windows blended per frame,
``--smooth`` with its output smoothed over that many frames (a Gaussian's standard deviation),
``--mirror`` with (1) or without (0) its mirror image averaged in (default: as the estimate stage),
``--reach`` with (1, as a take's motion) or without (0) its limbs moved towards F_ee's ends
(``end_effectors``), ``--lock-feet`` with (1) or without (0) its planted feet held (``foot_lock``),
``--watch-paths`` with (1) or without (0) its wrists on the paths their watches' accelerations
say (``watch_paths``), ``--head-pin`` with (1) or without (0) the body's quick motion put on the
head's (``head_pin``); ``--watches noisy`` reads the watches as training
simulates real ones (``train.SensorNoise``: heading, drift, tilt, bias, noise, dropouts; the same
errors for every model) instead of their ideal signals, ``--watches real`` reads a real watch's
true acceleration as calibration filters it (``dataset.measured_acceleration_as_trained``) and
``real-unfiltered`` the same smoothed alone, as calibration read it before 2026-12-24;
``real-dropouts`` as ``real`` with one Bluetooth dropout per watch (``DROPOUT_S``, the watch app
repeating its last sample) marked as calibration marks it (``watch_paths.unmeasured``), and
``real-dropouts-unmarked`` the same read as measured, as before those marks;
``--other-body`` also scores the unseen styles performed by a body unlike the archive's
performer (``OTHER_BODY``: taller, longer legs, shorter arms), the clips' own rotations on it;
``--mirrored`` performed left-handed, as their mirror images (``estimation.mirror``).
The per-content rows are for the first model given; the unseen styles are also scored style by
style for every model, since only a style no model trained on compares models fairly.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import tarfile
import zlib
from collections import defaultdict
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mee_addon.bvh import read_bvh  # noqa: E402
from mee_addon.capture.imu_stream import smooth_acceleration  # noqa: E402
from mee_addon.estimation import dataset  # noqa: E402
from mee_addon.estimation.checkpoint import DEFAULT_WEIGHTS  # noqa: E402
from mee_addon.estimation.evaluate import evaluate_motion  # noqa: E402
from mee_addon.estimation.infer import DEFAULT_OVERLAP, DEFAULT_SMOOTH_FRAMES, Estimator  # noqa: E402
from mee_addon.estimation.inputs import SensorInputs, from_motion  # noqa: E402
from mee_addon.estimation.mirror import mirror_motion  # noqa: E402
from mee_addon.estimation.train import with_watch_errors  # noqa: E402
from mee_addon.estimation.watch_paths import unmeasured  # noqa: E402
from mee_addon.motion import Motion, resample_motion  # noqa: E402
from mee_addon.retarget import retarget  # noqa: E402
from mee_addon.skeleton import SMPL_JOINTS  # noqa: E402
from mee_addon.synth.true_acceleration import acceleration_at  # noqa: E402

#: Another performer: each bone's length relative to the archive's (1.80 m instead of 1.50 m overall).
OTHER_BODY = {"stature": 1.20, "left_knee": 1.1, "right_knee": 1.1, "left_ankle": 1.1, "right_ankle": 1.1,
              "left_elbow": 0.92, "right_elbow": 0.92, "left_wrist": 0.92, "right_wrist": 0.92,
              "spine1": 1.05, "spine2": 1.05, "spine3": 1.05}


def other_body(motion: Motion) -> Motion:
    """The motion's local rotations performed on ``OTHER_BODY``: its travel scaled by the stature,
    its height set so the feet are as low over the clip as the performer's (longer legs lift the hips)."""
    factors = np.array([OTHER_BODY.get(name, 1.0) for name in SMPL_JOINTS]) * OTHER_BODY["stature"]
    skeleton = replace(motion.skeleton, offsets=motion.skeleton.offsets * factors[:, None])
    moved = replace(motion, skeleton=skeleton, root_translation=motion.root_translation * OTHER_BODY["stature"])
    feet = [SMPL_JOINTS.index(n) for n in ("left_ankle", "right_ankle", "left_foot", "right_foot")]
    lift = motion.joint_positions()[:, feet, 2].min() - moved.joint_positions()[:, feet, 2].min()
    return replace(moved, root_translation=moved.root_translation + [0.0, 0.0, lift])


KEYS = ("mpjpe_cm", "rmpjpe_cm", "root_pe_cm", "mpjve_cms", "jitter", "jitter_gt", "wrist_pe_cm")
HEADER = ("MPJPE cm", "r.MPJPE cm", "Root PE cm", "MPJVE cm/s", "jitter m/s^3", "truth jitter m/s^3", "wrist PE cm")


#: How a real watch's true acceleration reaches F_est: filtered as training derived its own (calibration
#: since 2026-12-24), or smoothed by the moving average alone (calibration before).
TRUE_ACCELERATION_READ = {"real": dataset.measured_acceleration_as_trained,
                          "real-unfiltered": lambda acc, fps: smooth_acceleration(acc, dataset.acceleration_window(fps))}


#: ``--watches``: real watches with dropouts, marked (True) or read as measured.
DROPOUTS = {"real-dropouts": True, "real-dropouts-unmarked": False}
#: How long each watch's dropout lasts in ``--watches real-dropouts`` (s, uniform); it starts
#: anywhere but the clip's first and last 20 frames.
DROPOUT_S = (0.2, 0.6)


def true_acceleration(motion: Motion) -> np.ndarray:
    """Both wrists' world accelerations (T, 2, 3) as a watch on each reports them, averaged over its
    30 Hz sample (``synth.true_acceleration``)."""
    wrists = motion.joint_positions()[:, list(dataset.WRISTS)].reshape(motion.num_frames, -1)
    true = acceleration_at(wrists, motion.fps, np.arange(motion.num_frames) / motion.fps, 1.0 / dataset.FPS)
    return true.reshape(-1, 2, 3)


def true_acceleration_read(motion: Motion, read: Callable[[np.ndarray, float], np.ndarray]) -> np.ndarray:
    """``true_acceleration`` read by ``read``."""
    return read(true_acceleration(motion).reshape(motion.num_frames, -1), motion.fps).reshape(-1, 2, 3)


def with_dropouts(sensors: SensorInputs, motion: Motion, seed: int, marked: bool) -> SensorInputs:
    """Real watches (``--watches real``), each losing one run of samples (``DROPOUT_S``) that its app
    fills by repeating the last one, and those frames marked as calibration marks them or not."""
    rng = np.random.default_rng(seed)
    true, fps = true_acceleration(motion), motion.fps
    share = np.zeros(true.shape[:2])
    for k in range(2 if len(true) > 40 + DROPOUT_S[1] * fps else 0):  # a clip too short keeps its samples
        length = int(rng.integers(round(DROPOUT_S[0] * fps), round(DROPOUT_S[1] * fps) + 1))
        first = int(rng.integers(20, len(true) - 20 - length))
        true[first:first + length, k] = true[first - 1, k]
        share[first:first + length, k] = 1.0
    read = dataset.measured_acceleration_as_trained(true.reshape(len(true), -1), fps).reshape(true.shape)
    return replace(sensors, wrist_acc=read, wrist_acc_measured=~unmeasured(share, fps) if marked else None)


def frame_mean(rows: list[dict]) -> dict:
    frames = np.array([r["frames"] for r in rows], dtype=float)
    return {"clips": len(rows), "frames": int(frames.sum()),
            **{k: float(np.dot(frames, [r[k] for r in rows]) / frames.sum()) for k in KEYS}}


def table(title: str, rows: dict[str, dict]) -> str:
    lines = [f"### {title}", "", "| | clips | frames | " + " | ".join(HEADER) + " |", "|---" * (len(HEADER) + 3) + "|"]
    for label, m in rows.items():
        lines.append(f"| {label} | {m['clips']} | {m['frames']} | " + " | ".join(f"{m[k]:.2f}" for k in KEYS) + " |")
    return "\n".join(lines) + "\n"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--weights", nargs="*", default=[f"shipped={DEFAULT_WEIGHTS}"], help="LABEL=PATH of each model")
    parser.add_argument("--overlap", nargs="*", type=int, default=[DEFAULT_OVERLAP], help="windows blended per frame")
    parser.add_argument("--smooth", nargs="*", type=float, default=[DEFAULT_SMOOTH_FRAMES],
                        help="the output's Gaussian smoothing, frames (0 for none)")
    parser.add_argument("--mirror", nargs="+", type=int, choices=(0, 1), default=None,
                        help="1: also estimate the mirror image and average the two, 0: not (default: as the "
                             "estimate stage does, where the weights allow)")
    parser.add_argument("--reach", nargs="+", type=int, choices=(0, 1), default=[1],
                        help="1: limbs moved towards F_ee's wrists and ankles, as in a take's motion (default); 0: not")
    parser.add_argument("--lock-feet", nargs="+", type=int, choices=(0, 1), default=[1],
                        help="1: planted feet held still, as in a take's motion (default); 0: F_est's output as it is")
    parser.add_argument("--watch-paths", nargs="+", type=int, choices=(0, 1), default=[1],
                        help="1: the wrists on the paths their watches' accelerations say, as in a take's motion "
                             "(default); 0: not")
    parser.add_argument("--head-pin", nargs="+", type=int, choices=(0, 1), default=[1],
                        help="1: the body's quick motion put on the head's, as in a take's motion (default); 0: not")
    parser.add_argument("--watches", nargs="+", choices=("ideal", "noisy", *TRUE_ACCELERATION_READ, *DROPOUTS), default=["ideal"],
                        help="the watches' signals: ideal (default), with real watches' errors as training simulates "
                             "them, or real watches' true accelerations filtered by calibration (real) or smoothed alone")
    parser.add_argument("--other-body", action="store_true", help="also score the unseen styles on another body")
    parser.add_argument("--mirrored", action="store_true",
                        help="also score the unseen styles performed left-handed (their mirror images; the first "
                             "model's rig twists)")
    parser.add_argument("--archive", default=str(dataset.DEFAULT_ARCHIVE))
    parser.add_argument("--out", default=None, help="markdown file for the tables")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    models = dict(w.split("=", 1) for w in args.weights)
    mirrors = [None] if args.mirror is None else [bool(m) for m in args.mirror]
    models_run = {(label, o, s, m): Estimator(path, overlap=o, smooth_frames=s, mirror=m)
                  for label, path in models.items() for o in args.overlap for s in args.smooth for m in mirrors}
    estimators = {", ".join([label] + ([f"overlap {o}"] if len(args.overlap) > 1 else [])
                            + ([f"smooth {s:g}"] if len(args.smooth) > 1 else [])
                            + ([f"mirror {int(m)}"] if len(mirrors) > 1 else [])
                            + ([f"limbs reach {r}"] if len(args.reach) > 1 else [])
                            + ([f"feet held {lock}"] if len(args.lock_feet) > 1 else [])
                            + ([f"watch paths {on}"] if len(args.watch_paths) > 1 else [])
                            + ([f"head pin {pin}"] if len(args.head_pin) > 1 else [])
                            + ([f"{w} watches"] if len(args.watches) > 1 else [])):
                  (estimator, bool(r), bool(lock), bool(on), bool(pin), w)
                  for (label, o, s, m), estimator in models_run.items() for r in args.reach for lock in args.lock_feet
                  for on in args.watch_paths for pin in args.head_pin for w in args.watches}
    first = next(iter(estimators))
    first_model = estimators[first][0].model
    twists = first_model.mirror_twists
    if args.mirrored and not first_model.knows_mirror_twists:
        parser.error(f"--mirrored needs the first model's rig twists, and {estimators[first][0].path} predates them")
    sets = ([*dataset.VALIDATION_SETS] + (["unseen_styles_other_body"] if args.other_body else [])
            + (["unseen_styles_mirrored"] if args.mirrored else []))
    rows: dict[str, dict[str, list[dict]]] = {s: defaultdict(list) for s in sets}
    per_content: dict[str, dict[str, list[dict]]] = {s: defaultdict(list) for s in sets}
    per_style: dict[str, dict[str, list[dict]]] = defaultdict(lambda: defaultdict(list))
    with tarfile.open(args.archive) as archive:
        for member in archive:
            kind = dataset.validation_set(member.name) if member.name.endswith(".bvh") else None
            if kind is None:
                continue
            text = archive.extractfile(member).read().decode("utf-8", errors="replace")
            motion = resample_motion(retarget(read_bvh(member.name, text)), dataset.FPS)
            if motion.num_frames < 2:
                continue
            variants = {kind: motion}
            if args.other_body and kind == "unseen_styles":
                variants["unseen_styles_other_body"] = other_body(motion)
            if args.mirrored and kind == "unseen_styles":
                variants["unseen_styles_mirrored"] = mirror_motion(motion, twists)
            content = re.search(r"dataset-[12]_(.+?)_", Path(member.name).name).group(1)
            style = re.search(r"_([^_]+)_\d+\.bvh$", member.name).group(1)
            for name, clip in variants.items():
                sensors = {"ideal": from_motion(clip)}
                if "noisy" in args.watches:
                    sensors["noisy"] = with_watch_errors(sensors["ideal"], seed=zlib.crc32(f"{name} {member.name}".encode()))
                for read in [w for w in args.watches if w in TRUE_ACCELERATION_READ]:
                    sensors[read] = replace(sensors["ideal"], wrist_acc=true_acceleration_read(clip, TRUE_ACCELERATION_READ[read]))
                for read in [w for w in args.watches if w in DROPOUTS]:
                    sensors[read] = with_dropouts(sensors["ideal"], clip, zlib.crc32(member.name.encode()), DROPOUTS[read])
                made = {}  # each model's estimate of the clip, made once and scored every way it is made into a motion
                for label, (estimator, reach, locked, on, pin, watches) in estimators.items():
                    key = (id(estimator), watches)  # one estimator per model and its settings (models_run)
                    if key not in made:
                        made[key] = estimator.estimate(sensors[watches])
                    metrics = evaluate_motion(estimator, clip, reach, locked, made[key], on, pin)
                    rows[name][label].append(metrics)
                    if name == "unseen_styles":
                        per_style[style][label].append(metrics)
                    if label == first:
                        per_content[name][content].append(metrics)
    summary = {name: {label: frame_mean(r) for label, r in by_model.items()} for name, by_model in rows.items()}
    text = ""
    for name in sets:
        text += table(f"{name.replace('_', ' ').capitalize()}, ground-truth head", summary[name]) + "\n"
    for style, by_model in sorted(per_style.items()):
        text += table(f"Unseen style {style}", {label: frame_mean(r) for label, r in by_model.items()}) + "\n"
    for name in sets:
        text += table(f"{name.replace('_', ' ').capitalize()} by content ({first})",
                      {c: frame_mean(r) for c, r in sorted(per_content[name].items())}) + "\n"
    if args.out:
        Path(args.out).write_text(text)
    print(text)
    if args.json:
        print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
