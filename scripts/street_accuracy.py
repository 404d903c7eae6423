"""Issue 13's figures: street takes through a GoPro's wide lens and effects against the same takes filmed pinhole.

    PYTHONPATH=. .venv/bin/python scripts/street_accuracy.py --out DIR [--clips A.bvh B.bvh] [--seeds 1 2] [--jobs 2]

Each (clip, seed) becomes synthetic street takes that differ only in the camera: ``wide``
with ``gopro`` effects (rolling shutter, motion blur, auto-exposure, sensor noise,
compression), tracked with the lens table's Wide profile as real footage is; ``pinhole``
without effects (92 degrees across); and ``wide-exact``, the same Wide lens without effects
and with its exact calibration given in take.json, the twin that differs from the first only
in what a GoPro adds to its pictures and in the unit's lens (the pinhole twin also sees less
of the street: 92 degrees against 118). All carry the telemetry a GoPro since the HERO8 writes
with HyperSmooth off (CORI, IORI at identity, GRAV), so calibration levels the street by gravity
as it would a real take (``--stabilisation`` chooses another mode). Each goes through every
stage and ``eval``; one JSON line per take, then a Markdown table with the difference in MPJPE
from each twin (``mpjpe_minus_pinhole_cm``, ``mpjpe_minus_wide_exact_cm``).
The default clips are the two validation clips in ``tests/data/bandai`` (never seen in
training); each take is kept in ``--out``, and a take already synthesised there is reused.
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
from mee_addon.synth import stabilise
from mee_addon.synth.camera_effects import EFFECTS
from mee_addon.synth.session import synthesise
from mee_addon.take import read_take_spec
from mee_addon.take_settings import save_settings

TESTS_DATA = Path(__file__).resolve().parents[1] / "tests" / "data" / "bandai"
DEFAULT_CLIPS = (TESTS_DATA / "dataset-1_walk_happy_002.bvh", TESTS_DATA / "dataset-2_walk-turn-left_active_005.bvh")
#: camera -> (lens, effects, whether take.json gives tracking the exact lens)
CAMERAS = {"wide+gopro": ("wide", "gopro", False), "pinhole": ("pinhole", "none", False), "wide-exact": ("wide", "none", True)}
COLUMNS = ("clip", "seed", "camera", "slam_registered_fraction", "slam_rot_err_deg", "slam_pos_err_cm", "head_rot_err_deg",
           "head_pos_err_cm", "sync_err_ms", "mpjpe_cm", "mpjpe_minus_pinhole_cm", "mpjpe_minus_wide_exact_cm",
           "perf_head_tracked_fraction",
           "mpjpe_head_tracked_cm", "perf_head_joined_fraction", "mpjpe_head_joined_cm", "slam_s")


def one_take(clip: Path, seed: int, camera: str, out: Path, stabilisation: str) -> dict:
    """Synthesise, run and score one take; a failed stage is reported, not raised."""
    lens, effects, given = CAMERAS[camera]
    take = out / f"{clip.stem}-s{seed}-{camera.replace('+', '-')}"
    row: dict = {"clip": clip.stem, "seed": seed, "camera": camera}
    try:
        if not (take / "gt.npz").exists():
            synthesise(clip, take, seed=seed, scene="street", lens=lens, effects=EFFECTS[effects], stabilisation=stabilisation)
        if given:
            exact = read_take_spec(take).extra["ground_truth_lens"]
            save_settings(take, lens={k: exact[k] for k in ("model", "fx", "fy", "cx", "cy", "dist")})
        for name in STAGES:
            run_stage(take, name)
    except Exception as exc:  # noqa: BLE001 - the table says which take failed and why
        row["error"] = f"{type(exc).__name__}: {exc}"
    metrics = evaluate_take(take) if (take / "gt.npz").exists() else {}
    row.update({k: metrics.get(k) for k in COLUMNS if k in metrics})
    row["slam_s"] = metrics.get("seconds", {}).get("slam")
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--clips", nargs="*", type=Path, default=list(DEFAULT_CLIPS))
    parser.add_argument("--seeds", nargs="*", type=int, default=[1])
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--cameras", nargs="*", choices=list(CAMERAS), default=list(CAMERAS))
    parser.add_argument("--stabilisation", choices=stabilise.MODES, default="hypersmooth-off")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    work = [(clip, seed, camera) for clip in args.clips for seed in args.seeds for camera in args.cameras]
    with ProcessPoolExecutor(args.jobs) as pool:
        rows = list(pool.map(one_take, *zip(*work, strict=True), [args.out] * len(work), [args.stabilisation] * len(work)))
    for twin_camera in ("pinhole", "wide-exact"):
        twins = {(r["clip"], r["seed"]): r.get("mpjpe_cm") for r in rows if r["camera"] == twin_camera}
        for row in rows:
            twin = twins.get((row["clip"], row["seed"]))
            if row["camera"] != twin_camera and row.get("mpjpe_cm") is not None and twin is not None:
                row[f"mpjpe_minus_{twin_camera.replace('-', '_')}_cm"] = row["mpjpe_cm"] - twin
    for row in rows:
        print(json.dumps(row))
    print(markdown_table(rows, COLUMNS))


if __name__ == "__main__":
    main()
