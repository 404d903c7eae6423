"""The command line of DESIGN.md section 3: the same in a shell and in ``blender -b --command mee``.

Each subcommand is a small function over the engine; errors a user can fix come out as one
line naming the file and the fix (exit status 2), never as a traceback. With ``--json``
the last line of stdout is one JSON object for scripts and benchmarks.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
from pathlib import Path

from .errors import InputError, OutputError


def _reporter(args: argparse.Namespace, label: str):
    """Progress as a bar on a terminal, or as JSON lines for a parent process (Blender's jobs)."""
    from .progress import json_lines, silent, terminal_bar

    return {"bar": terminal_bar(label), "json": json_lines(), "none": silent}[args.progress]


def _inspect(args: argparse.Namespace) -> dict:
    path = Path(args.file)
    suffix = path.suffix.lower()
    if suffix == ".bvh":
        from .bvh import read_bvh

        clip = read_bvh(path)
        return {"file": str(path), "kind": "bvh", "joints": list(clip.names), "frames": clip.num_frames, "fps": clip.fps}
    if suffix == ".csv":
        from .capture.watch_csv import inspect_watch_csv

        return {"file": str(path), "kind": "watch_csv", **inspect_watch_csv(path)}
    from .capture.video import inspect_video

    return {"file": str(path), "kind": "video", **inspect_video(path)}


def _synth(args: argparse.Namespace) -> dict:
    from .synth.session import synthesise

    return synthesise(args.bvh, args.out, seed=args.seed, report=_reporter(args, "synth"))


def _run(args: argparse.Namespace) -> dict:
    from .stages import STAGES

    names = args.stage or list(STAGES)
    unknown = [n for n in names if n not in STAGES]
    if unknown:
        raise InputError(None, f"unknown stages {unknown}", f"Choose from {list(STAGES)}")
    take = Path(args.take)
    return {name: STAGES[name](take, _reporter(args, name)) for name in STAGES if name in names}


def _eval(args: argparse.Namespace) -> dict:
    from .evaluation import evaluate_take

    return evaluate_take(args.take, args.motion)


def _export(args: argparse.Namespace) -> dict:
    from .extension import blender_layer

    out = blender_layer("export").export_source(args.source, args.out, args.format)
    return {"source": str(args.source), "format": args.format, "out": str(out)}


def _demo(args: argparse.Namespace) -> dict:
    from .bench import DEMO_BVH
    from .extension import blender_layer
    return blender_layer("demo").run_demo(args.bvh or DEMO_BVH, args.out, _reporter(args, "demo"))


def _bench(args: argparse.Namespace) -> dict:
    from .bench import run_benchmarks

    return run_benchmarks(args.only, repeat=args.repeat)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="mee_addon", description="MEE: full-body motion from two watches and a head camera.")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("inspect", help="what the readers find in a BVH, watch CSV or video file")
    p.add_argument("file")
    p.set_defaults(run=_inspect)

    p = sub.add_parser("synth", help="a full synthetic capture session (watch CSVs, head video, ground truth) from a BVH clip")
    p.add_argument("--bvh", required=True, help="the clip the performer performs after the calibration protocol")
    p.add_argument("--out", required=True, help="the take folder to write (replaced if it is a take)")
    p.add_argument("--seed", type=int, default=0, help="random seed: room, mounting, clocks, noise (default 0)")
    p.set_defaults(run=_synth)

    p = sub.add_parser("run", help="run the pipeline on a take folder: every stage, or those named")
    p.add_argument("take")
    p.add_argument("--stage", nargs="*", default=None, help="stage names, run in pipeline order (default: all)")
    p.set_defaults(run=_run)

    p = sub.add_parser("eval", help="metrics of a take that has gt.npz (cm, cm/s, degrees, milliseconds)")
    p.add_argument("take")
    p.add_argument("--motion", choices=["est", "opt"], default="est", help="which motion to score (default est)")
    p.set_defaults(run=_eval)

    p = sub.add_parser("export", help="a BVH clip or a take's motion as FBX, glTF binary or USD (needs bpy)")
    p.add_argument("source", help="a .bvh file or a take folder")
    p.add_argument("--format", choices=["fbx", "glb", "usd"], required=True)
    p.add_argument("--out", required=True, help="output file")
    p.set_defaults(run=_export)

    p = sub.add_parser("demo", help="the bundled clip as an animated performer: .blend, .fbx, .glb, .usd (needs bpy)")
    p.add_argument("--out", default="out", help="output folder (default: out)")
    p.add_argument("--bvh", default=None, help="another BVH clip instead of the bundled one")
    p.set_defaults(run=_demo)

    p = sub.add_parser("bench", help="speed figures, medians of repeated runs")
    p.add_argument("--only", nargs="*", default=None, help="benchmark names to run (default: all)")
    p.add_argument("--repeat", type=int, default=5, help="runs of each fast measurement (default 5)")
    p.set_defaults(run=_bench)

    for p in sub.choices.values():
        p.add_argument("--json", action="store_true", help="print one JSON object as the last line of stdout")
        p.add_argument("--progress", choices=["bar", "json", "none"], default="bar",
                       help="how long work reports progress: a bar on a terminal (default), JSON lines, or nothing")
    return parser


def _exit_on_terminate() -> None:
    """Turn SIGTERM (a cancelled job) into SystemExit, so partial outputs are cleaned up."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, lambda signum, frame: sys.exit(128 + signum))


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    _exit_on_terminate()
    try:
        result = args.run(args)
    except (InputError, OutputError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        if args.json:
            print(json.dumps({"error": str(exc)}))
        return 2
    if args.json:
        print(json.dumps(result))
    else:
        for key, value in result.items():
            print(f"{key}: {value}")
    return 0
