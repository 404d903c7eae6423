"""Run-to-run difference of camera tracking: the same video solved several times.

Tracking seeds every random choice (``tracking.colmap_map.seed_everything`` and each RANSAC's
options), so repeated runs should agree exactly. This solves a video (or a rendered room clip)
``--runs`` times with ``--threads`` threads and prints, as JSON, the largest rotation
(degrees) and position (in units of the trajectory's length, and in map units) difference of
any frame between the first run and each later one, in the map's own coordinates and after
a Sim(3) fit (what any difference in the map's gauge would leave).

    PYTHONPATH=. .venv/bin/python scripts/slam_repeat.py --video tests/fixtures/gopro-karma.mp4 --runs 2
    PYTHONPATH=. .venv/bin/python scripts/slam_repeat.py --room 5 --runs 3 --threads 2
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from mee_addon import rotations as rot
from mee_addon.synth.demo_clip import render_demo_clip
from mee_addon.tracking.accuracy import fit_sim3
from mee_addon.tracking.solve import SolveOptions, solve_video
from mee_addon.tracking.trajectory import LOST


def differences(first: dict, other: dict) -> dict:
    both = (first["status"] != LOST) & (other["status"] != LOST)
    length = float(np.linalg.norm(np.diff(first["p_wc"][both], axis=0), axis=1).sum()) or 1.0
    raw_pos = np.linalg.norm(first["p_wc"][both] - other["p_wc"][both], axis=1)
    raw_rot = np.degrees(rot.matrix_angle(first["R_wc"][both], other["R_wc"][both]))
    s, R, t = fit_sim3(other["p_wc"][both], first["p_wc"][both])
    fit_pos = np.linalg.norm(s * other["p_wc"][both] @ R.T + t - first["p_wc"][both], axis=1)
    fit_rot = np.degrees(rot.matrix_angle(R @ other["R_wc"][both], first["R_wc"][both]))
    return {"frames_compared": int(both.sum()), "status_differs": int(np.sum(first["status"] != other["status"])),
            "max_rot_deg": float(raw_rot.max()), "max_pos_map_units": float(raw_pos.max()),
            "max_pos_per_trajectory_length": float(raw_pos.max() / length),
            "after_sim3_max_rot_deg": float(fit_rot.max()), "after_sim3_max_pos_per_length": float(fit_pos.max() / length)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--video", type=Path, default=None)
    parser.add_argument("--room", type=float, default=None, help="render this many seconds of the room walk instead")
    parser.add_argument("--runs", type=int, default=2)
    parser.add_argument("--threads", type=int, default=None)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        video = args.video
        if video is None:
            video = work / "room.mp4"
            render_demo_clip(video, args.room or 5.0, seed=1)
        runs, seconds, registered = [], [], []
        for number in range(args.runs):
            clock = time.perf_counter()
            summary = solve_video(video, work / f"run{number}", options=SolveOptions(threads=args.threads))
            seconds.append(round(time.perf_counter() - clock, 1))
            registered.append(summary["registered_fraction"])
            with np.load(work / f"run{number}" / "camera.npz") as data:
                runs.append(dict(data))
        print(json.dumps({"video": str(args.video or f"room {args.room or 5.0} s"), "runs": args.runs, "threads": args.threads,
                          "seconds": seconds, "registered_fraction": registered,
                          "vs_first": [differences(runs[0], other) for other in runs[1:]]}))


if __name__ == "__main__":
    main()
