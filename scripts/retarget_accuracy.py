"""How far retargeted joints land from the source's own forward kinematics, over a BVH archive.

Usage: python scripts/retarget_accuracy.py [ARCHIVE.tar.xz] [--every N] [--json]
Reads the clips straight from the archive (the Bandai Namco data by default), retargets
each with the joint map detected for it, and reports per-clip worst errors in cm.
"""

from __future__ import annotations

import argparse
import json
import sys
import tarfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mee_addon.bvh import read_bvh  # noqa: E402
from mee_addon.retarget import detect_joint_map, retarget  # noqa: E402
from mee_addon.skeleton import SMPL_JOINTS  # noqa: E402

DEFAULT_ARCHIVE = Path(__file__).resolve().parents[2] / "shared" / "data" / "bandai-namco-motion.tar.xz"


def clip_error_cm(name: str, text: str) -> float:
    clip = read_bvh(name, text)
    joint_map = detect_joint_map(clip)
    motion = retarget(clip, joint_map)
    src, _ = clip.global_transforms()
    ours = motion.joint_positions()
    pairs = [(SMPL_JOINTS.index(t), clip.names.index(s)) for t, s in joint_map.items() if s]
    return float(100 * max(np.linalg.norm(ours[:, t] - src[:, s], axis=-1).max() for t, s in pairs))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("archive", nargs="?", default=str(DEFAULT_ARCHIVE))
    parser.add_argument("--every", type=int, default=1, help="use every Nth clip")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    start = time.perf_counter()
    errors, frames = [], 0
    with tarfile.open(args.archive) as archive:
        n = 0
        for member in archive:
            if not member.name.endswith(".bvh"):
                continue
            n += 1
            if (n - 1) % args.every:
                continue
            text = archive.extractfile(member).read().decode("utf-8", errors="replace")
            errors.append(clip_error_cm(member.name, text))
            frames += int(text.split("Frames:", 1)[1].split()[0])
    errors = np.array(errors)
    result = {
        "clips": len(errors), "frames": frames, "median_worst_cm": float(np.median(errors)),
        "max_worst_cm": float(errors.max()), "clips_over_2cm": int((errors > 2.0).sum()),
        "seconds": round(time.perf_counter() - start, 1),
    }
    print(json.dumps(result) if args.json else result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
