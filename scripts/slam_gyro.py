"""Real footage check: solved camera rotations against the GoPro's own gyroscope.

    .venv/bin/python scripts/slam_gyro.py [VIDEO] [--out DIR | --solved DIR] [--threads N] [--span FRAMES]

Runs the tracker on the video (default: ../shared/fixtures/gopro-karma.mp4), integrates the
GPMF GYRO stream (about 400 Hz) over the interval between frames i and i + span, and compares
that rotation with the solved relative rotation R_wc[i]^T R_wc[i + span] (both in the camera
frame). The gyro axes reach us through ``capture.video``'s ORIN mapping, whose X/Y signs are
unverified; so every signed axis permutation of the gyro (48, reflections included) is
scored as a linear map of the rate vectors, and the one that agrees best is reported beside
the reader's own mapping (identity here). A time offset between the gyro and the frames (within 2 s) is searched first, by
correlating rotation speeds, which do not depend on the axis mapping; each mapping gets its
own constant gyro bias, and mappings are ranked on the pairs where the camera turned by more
than MOVING_DEG. Prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from mee_addon.capture.stabilisation import signed_permutations
from mee_addon.capture.video import read_telemetry
from mee_addon.tracking.solve import SolveOptions, solve_video
from mee_addon.tracking.trajectory import LOST, SOLVED

FIXTURE = Path(__file__).resolve().parents[1].parent / "shared" / "fixtures" / "gopro-karma.mp4"
OFFSETS_S = np.arange(-2.0, 2.0001, 0.01)
#: Pairs whose solved rotation is larger than this are "moving": the ones that test a mapping.
MOVING_DEG = 0.5


def gyro_orientation(t: np.ndarray, w: np.ndarray) -> Slerp:
    """Body orientation over time from body rates (trapezoidal steps between samples)."""
    steps = Rotation.from_rotvec(0.5 * (w[:-1] + w[1:]) * np.diff(t)[:, None])
    path = [Rotation.identity()]
    for step in steps:  # body rates compose on the right
        path.append(path[-1] * step)
    return Slerp(t, Rotation.concatenate(path))


def relative(orientation: Slerp, starts: np.ndarray, ends: np.ndarray) -> Rotation:
    """Rotation from each start to its end, in the body frame at the start."""
    return orientation(starts).inv() * orientation(ends)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("video", nargs="?", type=Path, default=FIXTURE)
    parser.add_argument("--out", type=Path, default=None, help="keep camera.npz and points.ply here")
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--solved", type=Path, default=None, help="score the camera.npz in this folder instead of solving")
    parser.add_argument("--span", type=int, default=3, help="frames between compared poses (default 3)")
    args = parser.parse_args()
    summary = {}
    with tempfile.TemporaryDirectory() as tmp:
        out = args.solved or args.out or Path(tmp)
        if args.solved is None:
            summary = solve_video(args.video, out, options=SolveOptions(threads=args.threads))
        with np.load(out / "camera.npz") as data:
            camera = dict(data)
    gyro = read_telemetry(args.video)["GYRO"]
    i = np.flatnonzero((camera["status"][:-args.span] == SOLVED) & (camera["status"][args.span:] == SOLVED))
    j = i + args.span
    R = camera["R_wc"]
    slam = Rotation.from_matrix(np.swapaxes(R[i], 1, 2) @ R[j])
    t0, t1 = camera["time_s"][i], camera["time_s"][j]

    # Time offset first, by correlating rotation speeds, which do not depend on the axis mapping.
    middle = 0.5 * (t0 + t1)
    slam_speed = slam.magnitude() / (t1 - t0)
    rates = np.linalg.norm(gyro.values, axis=1)
    correlation = np.array([np.corrcoef(slam_speed, np.interp(middle + o, gyro.time_s, rates))[0, 1] for o in OFFSETS_S])
    offset = float(OFFSETS_S[np.argmax(correlation)])
    inside = (t0 + offset >= gyro.time_s[0]) & (t1 + offset <= gyro.time_s[-1])
    slam, t0, t1 = slam[inside], t0[inside], t1[inside]
    moving = np.degrees(slam.magnitude()) > MOVING_DEG

    slam_rates = slam.as_rotvec() / (t1 - t0)[:, None]
    gyro_rates = np.column_stack([np.interp(middle[inside] + offset, gyro.time_s, gyro.values[:, k]) for k in range(3)])

    def bias(M: np.ndarray) -> np.ndarray:
        """The constant rate (camera frame) that best explains the rest: a MEMS gyro's bias is
        about a degree a second, as large as this clip's slow turns."""
        return np.median(slam_rates - gyro_rates @ M.T, axis=0)

    def disagreement(M: np.ndarray) -> np.ndarray:
        rates = gyro.values @ M.T + bias(M)
        gyro_rot = relative(gyro_orientation(gyro.time_s, rates), t0 + offset, t1 + offset)
        return np.degrees((slam.inv() * gyro_rot).magnitude())

    errors = {k: disagreement(M) for k, M in enumerate(signed_permutations(proper=False))}
    ranked = sorted(errors, key=lambda k: np.median(errors[k][moving]))
    best, runner_up = ranked[0], ranked[1]
    identity = next(k for k, M in enumerate(signed_permutations(proper=False)) if np.array_equal(M, np.eye(3)))
    result = {
        "video": str(args.video), "frames": int(len(camera["status"])),
        "registered_fraction": float(np.mean(camera["status"] != LOST)),
        "solved_fraction": float(np.mean(camera["status"] == SOLVED)),
        "segments": int(len(set(camera["segment"].tolist()) - {-1})),
        **{k: summary[k] for k in ("keyframes", "map_attempts", "lost_spans", "camera") if k in summary},
        "span_frames": args.span, "pairs": int(len(t0)), "moving_pairs": int(moving.sum()),
        "gyro_time_offset_s": round(offset, 3), "speed_correlation": round(float(correlation.max()), 3),
        "speed_correlation_at_zero_offset": round(float(correlation[np.argmin(np.abs(OFFSETS_S))]), 3),
        "best_mapping_gyro_to_camera": signed_permutations(proper=False)[best].astype(int).tolist(),
        "best_bias_rad_s": np.round(bias(signed_permutations(proper=False)[best]), 4).tolist(),
        "best_moving_median_err_deg": float(np.median(errors[best][moving])),
        "best_moving_p90_err_deg": float(np.percentile(errors[best][moving], 90)),
        "best_all_median_err_deg": float(np.median(errors[best])),
        "runner_up_mapping": signed_permutations(proper=False)[runner_up].astype(int).tolist(),
        "runner_up_moving_median_err_deg": float(np.median(errors[runner_up][moving])),
        "reader_mapping_moving_median_err_deg": float(np.median(errors[identity][moving])),
        "moving_median_slam_rotation_deg": float(np.degrees(np.median(slam.magnitude()[moving]))),
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
