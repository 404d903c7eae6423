"""F_opt's accuracy on synthetic takes: the wrists where the head camera saw them, before and after.

    PYTHONPATH=. .venv/bin/python scripts/optimise_accuracy.py CLIP.bvh [CLIP.bvh ...] --out DIR [--seeds 1 2] [--jobs 1]
        [--refit]

Each clip becomes a synthetic take in a realistically textured room, filmed through the GoPro
Wide lens with the GoPro effects (rolling shutter, blur, exposure, noise, compression), and goes
through every stage: import, SLAM, calibration, F_est, the keypoints stage (the simulated
detector, with its stated noise, dropouts, swaps and false positives) and F_opt. Takes already
in DIR are reused; ``--refit`` re-runs only keypoints and optimise on them. Prints one JSON line
per take, then a Markdown table: the wrist error over the performance frames with a keypoint,
in the world and relative to the head, for the estimate and the optimised motion, and MPJPE for
both. Use validation clips (``estimation.dataset.is_validation``) with the hands in view.
"""

from __future__ import annotations

import argparse
import json
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from mee_addon.evaluation import evaluate_take
from mee_addon.evaluation.table import markdown_table
from mee_addon.stages import STAGES, run_stage
from mee_addon.synth.camera_effects import EFFECTS
from mee_addon.synth.session import synthesise

COLUMNS = ("clip", "seed", "wrist_seen_frames", "seen_est_cm", "seen_opt_cm", "seen_change", "rel_est_cm", "rel_opt_cm",
           "rel_change", "mpjpe_est_cm", "mpjpe_opt_cm", "optimise_s")


def one_take(clip: Path, seed: int, out: Path, refit: bool) -> dict:
    take = out / f"{clip.stem}-s{seed}"
    row: dict = {"clip": clip.stem, "seed": seed}
    try:
        if not (take / "gt.npz").exists():
            synthesise(clip, take, seed=seed, scene="room", lens="wide", effects=EFFECTS["gopro"])
        for name in STAGES:
            if not refit or name in ("keypoints", "optimise") or not (take / f"stage_{name}.json").exists():
                run_stage(take, name)
    except Exception as exc:  # noqa: BLE001 - the table says which take failed and why
        row["error"] = f"{type(exc).__name__}: {exc}"
        return row
    est, opt = evaluate_take(take, "est"), evaluate_take(take, "opt")
    row.update(wrist_seen_frames=est.get("wrist_seen_frames"), seen_est_cm=est.get("wrist_seen_pe_cm"),
               seen_opt_cm=opt.get("wrist_seen_pe_cm"), rel_est_cm=est.get("wrist_seen_head_rel_cm"),
               rel_opt_cm=opt.get("wrist_seen_head_rel_cm"), mpjpe_est_cm=est.get("mpjpe_cm"), mpjpe_opt_cm=opt.get("mpjpe_cm"),
               optimise_s=opt.get("seconds", {}).get("optimise"))
    for key in ("seen", "rel"):
        before, after = row[f"{key}_est_cm"], row[f"{key}_opt_cm"]
        row[f"{key}_change"] = None if not before or after is None else after / before - 1.0
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("clips", nargs="+", type=Path)
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--seeds", nargs="*", type=int, default=[1])
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--refit", action="store_true", help="re-run only the keypoints and optimise stages")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    work = [(clip, seed) for clip in args.clips for seed in args.seeds]
    with ProcessPoolExecutor(min(args.jobs, os.cpu_count() or 1)) as pool:
        rows = list(pool.map(one_take, *zip(*work, strict=True), [args.out] * len(work), [args.refit] * len(work)))
    for row in rows:
        print(json.dumps(row))
    print(markdown_table(rows, COLUMNS))


if __name__ == "__main__":
    main()
