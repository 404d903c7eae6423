"""F_est on the whole validation split, ground-truth head: a markdown table of the metrics.

Usage: python scripts/eval_fest_split.py [--weights LABEL=PATH ...] [--archive FILE] [--out TABLE.md] [--json]
Reads the validation clips straight from the archive (the fixed split of
``mee_addon.estimation.dataset``), synthesises their sensors, estimates each clip as one take
and scores it over every frame. Means are over frames of the whole split; the per-content
rows are for the first model given.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import tarfile
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mee_addon.bvh import read_bvh  # noqa: E402
from mee_addon.estimation import dataset  # noqa: E402
from mee_addon.estimation.checkpoint import DEFAULT_WEIGHTS  # noqa: E402
from mee_addon.estimation.evaluate import evaluate_motion  # noqa: E402
from mee_addon.estimation.infer import Estimator  # noqa: E402
from mee_addon.motion import resample_motion  # noqa: E402
from mee_addon.retarget import retarget  # noqa: E402

KEYS = ("mpjpe_cm", "rmpjpe_cm", "root_pe_cm", "mpjve_cms", "jitter", "jitter_gt", "wrist_pe_cm")
HEADER = ("MPJPE cm", "r.MPJPE cm", "Root PE cm", "MPJVE cm/s", "jitter m/s^3", "truth jitter m/s^3", "wrist PE cm")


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
    parser.add_argument("--weights", nargs="*", default=[f"full={DEFAULT_WEIGHTS}"], help="LABEL=PATH of each model")
    parser.add_argument("--archive", default=str(dataset.DEFAULT_ARCHIVE))
    parser.add_argument("--out", default=None, help="markdown file for the tables")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    models = dict(w.split("=", 1) for w in args.weights)
    estimators = {label: Estimator(path) for label, path in models.items()}
    per_model: dict[str, list[dict]] = defaultdict(list)
    per_content: dict[str, list[dict]] = defaultdict(list)
    first = next(iter(models))
    with tarfile.open(args.archive) as archive:
        for member in archive:
            if not (member.name.endswith(".bvh") and dataset.is_validation(member.name)):
                continue
            text = archive.extractfile(member).read().decode("utf-8", errors="replace")
            motion = resample_motion(retarget(read_bvh(member.name, text)), dataset.FPS)
            if motion.num_frames < 2:
                continue
            for label, estimator in estimators.items():
                metrics = evaluate_motion(estimator, motion)
                per_model[label].append(metrics)
                if label == first:
                    content = re.search(r"dataset-[12]_(.+?)_", Path(member.name).name).group(1)
                    per_content[content].append(metrics)
    summary = {label: frame_mean(rows) for label, rows in per_model.items()}
    text = table("Validation split, ground-truth head", summary)
    text += "\n" + table(f"By content ({first})", {c: frame_mean(r) for c, r in sorted(per_content.items())})
    if args.out:
        Path(args.out).write_text(text)
    print(text)
    if args.json:
        print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
