"""``python -m mee_addon bench``: speed figures, each a median of repeated runs in one process.

Every figure that compares two ways of doing a thing measures both in the same run, so a
busy machine slows both and the ratio stays meaningful.
"""

from __future__ import annotations

import platform
from collections.abc import Callable
from pathlib import Path

from .data import looped_demo_motion
from .errors import InputError


def keyframes(repeat: int) -> dict:
    """60 s at 30 fps of all 24 bones as keyframes: the bulk writer against keyframe_insert."""
    from .extension import blender_layer

    motion = looped_demo_motion(60.0)
    return blender_layer("keyframe_bench").measure(motion, repeat=repeat)


def synth(repeat: int) -> dict:
    """A 60 s synthetic take (the protocol, then the bundled walk looped) written from scratch."""
    import statistics
    import tempfile
    import time

    from .bvh import write_bvh
    from .synth.protocol import PERFORMANCE_START_S
    from .synth.session import synthesise

    take_s = 60.0
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        write_bvh(Path(tmp) / "clip.bvh", looped_demo_motion(take_s - PERFORMANCE_START_S))
        for n in range(max(1, min(repeat, 3))):  # each run takes tens of seconds
            start = time.perf_counter()
            summary = synthesise(Path(tmp) / "clip.bvh", Path(tmp) / f"take{n}", seed=n)
            runs.append(time.perf_counter() - start)
    wall = statistics.median(runs)
    return {"take_s": round(summary["duration_s"], 2), "frames": summary["frames"], "wall_s": round(wall, 2),
            "realtime_factor": round(summary["duration_s"] / wall, 2), "runs": len(runs)}


def slam(repeat: int) -> dict:
    """Camera tracking of a 5 s synthetic clip against a plain pycolmap run on the same frames."""
    from .tracking.benchmark import compare_with_plain_pycolmap

    return compare_with_plain_pycolmap(repeat)


def slam_street(repeat: int) -> dict:
    """Camera tracking of 10 s walking along the synthetic street through a GoPro Wide lens and its effects."""
    from .tracking.benchmark import street_tracking_speed

    return street_tracking_speed(repeat)


def slam60(repeat: int) -> dict:
    """Camera tracking of a 5 s clip filmed at 60 fps: PnP on every other frame against every frame."""
    from .tracking.benchmark import compare_registration_strides

    return compare_registration_strides(repeat)


def inference(repeat: int) -> dict:
    """F_est over two minutes of motion (3600 frames) on 2 threads, as one take, and the motion made
    from it (the limbs' reach, the feet held): frames a second, and of the estimate alone."""
    from .estimation.infer import measure_speed

    return measure_speed(looped_demo_motion(120.0), repeat)


def optimise(repeat: int) -> dict:
    """F_opt over a minute of motion (1800 frames) with keypoints of both hands in every frame, 2 threads."""
    from .optimisation.benchmark import measure_speed

    return measure_speed(looped_demo_motion(60.0), repeat)


BENCHMARKS: dict[str, Callable[[int], dict]] = {"keyframes": keyframes, "synth": synth, "slam": slam,
                                               "slam_street": slam_street, "slam60": slam60, "inference": inference,
                                               "optimise": optimise}


def run_benchmarks(only: list[str] | None = None, repeat: int = 5) -> dict:
    names = only or list(BENCHMARKS)
    unknown = [n for n in names if n not in BENCHMARKS]
    if unknown:
        raise InputError(None, f"unknown benchmarks {unknown}", f"Choose from {list(BENCHMARKS)}")
    result = {"machine": {"python": platform.python_version(), "processor": platform.machine()}}
    for name in names:
        result[name] = BENCHMARKS[name](repeat)
    return result
