"""The command line of DESIGN.md section 3: the same in a shell and in ``blender -b --command mee``.

Each subcommand is a small function over the engine; errors a user can fix come out as one
line naming the file and the fix (exit status 2), never as a traceback. With ``--json``
the last line of stdout is one JSON object for scripts and benchmarks. With ``--progress
json`` stdout is for a parent process (Blender's jobs): progress, each stage warning, then
the result or the error, all as ``messages`` lines.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
from pathlib import Path

from .errors import InputError, OutputError
from .export_presets import PRESETS, ROOT_MOTION
from .messages import Error, Message, Result, StageWarning, send


def _reporter(args: argparse.Namespace, label: str):
    """Progress as a bar on a terminal, or as JSON lines for a parent process (Blender's jobs)."""
    from .progress import json_lines, silent, terminal_bar

    return {"bar": terminal_bar(label), "json": json_lines(label), "none": silent}[args.progress]


def _tell_parent(args: argparse.Namespace, message: Message) -> None:
    """A message on stdout when a parent process reads them (``--progress json``)."""
    if args.progress == "json":
        send(message)


def _doctor(args: argparse.Namespace) -> dict:
    from .doctor import diagnose

    return diagnose()


def _install_torch(args: argparse.Namespace) -> dict:
    from . import torch_install

    if args.plan:
        return torch_install.plan(args.source)
    if not args.target:
        raise InputError("--target", "is needed to install", "Name the folder PyTorch goes into, or pass --plan")
    return torch_install.install(args.target, args.source, progress=_reporter(args, "Install PyTorch"))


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
    from .synth.camera_effects import EFFECTS
    from .synth.session import synthesise

    return synthesise(args.bvh, args.out, seed=args.seed, report=_reporter(args, "synth"),
                      stabilisation=args.stabilisation, fps=args.fps, scene=args.scene, lens=args.lens,
                      effects=EFFECTS[args.effects])


def _run(args: argparse.Namespace) -> dict:
    from .stages import STAGES, run_stage, stage_warnings
    from .stages.status import stages_to_run

    if args.outdated and args.stage:
        raise InputError(None, "--outdated and --stage both choose the stages", "Give one of them")
    names = stages_to_run(args.take) if args.outdated else args.stage or list(STAGES)
    unknown = [n for n in names if n not in STAGES]
    if unknown:
        raise InputError(None, f"unknown stages {unknown}", f"Choose from {list(STAGES)}")
    take = Path(args.take)
    if args.segment or args.swap_watches is not None:
        from .calibration.segment_ranges import save_overrides

        save_overrides(take, args.segment, args.swap_watches)
    results = {}
    for name in (n for n in STAGES if n in names):
        results[name] = run_stage(take, name, _reporter(args, name))
        for warning in stage_warnings(take, name):
            print(f"warning ({name}): {warning}", file=sys.stderr)
            _tell_parent(args, StageWarning(name, warning))
    return results


def _status(args: argparse.Namespace) -> dict:
    from .stages.status import stage_states, stages_to_run
    from .take import Take

    Take(args.take)  # a folder that is no take is refused here, with its name
    return {"stages": [state.__dict__ for state in stage_states(args.take)], "run_all": stages_to_run(args.take)}


def _eval(args: argparse.Namespace) -> dict:
    from .evaluation import evaluate_take

    return evaluate_take(args.take, args.motion)


def _export(args: argparse.Namespace) -> dict:
    from .extension import blender_layer

    out = blender_layer("export").export_source(args.source, args.out, args.format, args.preset, args.root_motion)
    return {"source": str(args.source), "format": args.format, "preset": args.preset, "out": str(out)}


def _demo(args: argparse.Namespace) -> dict:
    from .data import DEMO_BVH
    from .extension import blender_layer

    return blender_layer("demo").run_demo(args.bvh or DEMO_BVH, args.out, _reporter(args, "demo"))


def _bench(args: argparse.Namespace) -> dict:
    from .bench import run_benchmarks

    return run_benchmarks(args.only, repeat=args.repeat)


def _train(args: argparse.Namespace) -> dict:
    from .estimation.train import train_from_archive

    return train_from_archive(args.out, args.minutes, seed=args.seed, steps=args.steps, dual=not args.no_dual,
                              two_stage=not args.single_stage, integrated=args.integrated, slam_head=args.slam_head, archive=args.data, threads=args.threads,
                              augment=None if args.augment is None else {p for p in args.augment.split(",") if p},
                              unseen_styles=None if args.unseen_styles is None else tuple(s for s in args.unseen_styles.split(",") if s),
                              **{k: v for k, v in (("dropout", args.dropout), ("weight_decay", args.weight_decay),
                                                   ("velocity_weight", args.velocity_weight),
                                                   ("input_dropout", args.input_dropout),
                                                   ("pose_jitter", args.pose_jitter),
                                                   ("protocol_sessions", args.protocol_sessions),
                                                   ("width", args.width)) if v is not None})


def _readout_ms(text: str) -> float:
    """A rolling-shutter readout in milliseconds, as take.json's ``camera_readout_ms`` allows."""
    from .take import MAX_READOUT_MS

    try:
        value = float(text)
    except ValueError:
        value = -1.0
    if not 0.0 <= value <= MAX_READOUT_MS:
        raise argparse.ArgumentTypeError(f"{text!r} is not a readout from 0 to {MAX_READOUT_MS:g} ms")
    return value


def _count(text: str) -> int:
    """A command-line count: a whole number, 0 or more (argparse says which argument was wrong)."""
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not a count (a whole number, 0 or more)")
    return value


def _share(text: str) -> float:
    """A command-line share of values, 0 up to but not including 1 (argparse names the argument)."""
    try:
        value = float(text)
    except ValueError:
        value = -1.0
    if not 0.0 <= value < 1.0:
        raise argparse.ArgumentTypeError(f"{text!r} is not a share (a number from 0 up to but not including 1)")
    return value


def _width(text: str) -> int:
    """A model width: a positive multiple of the attention heads, so each head gets a whole share."""
    from .estimation.model import ModelConfig

    heads = ModelConfig.heads
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value <= 0 or value % heads:
        raise argparse.ArgumentTypeError(f"{text!r} is not a width: it must be a positive multiple of {heads}")
    return value


def _training_arguments(p: argparse.ArgumentParser, minutes: float, steps: int) -> None:
    """What both trainings take: where to write, the schedule, the seed, the data, the threads."""
    p.add_argument("--out", required=True, help="checkpoint to write (.safetensors), the best on validation")
    p.add_argument("--minutes", type=float, default=minutes, help=f"wall-time cap; the schedule shortens to fit (default {minutes:g})")
    p.add_argument("--steps", type=int, default=steps, help=f"optimiser steps of the schedule (default {steps})")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--data", default=None, help="the Bandai Namco archive (default: ../shared/data/bandai-namco-motion.tar.xz)")
    p.add_argument("--threads", type=int, default=2, help="torch threads (default 2)")


def _train_manifold(args: argparse.Namespace) -> dict:
    from .optimisation.manifold_train import train_manifold_from_archive

    return train_manifold_from_archive(args.out, args.minutes, seed=args.seed, steps=args.steps, archive=args.data,
                                       threads=args.threads)


def _eval_bvh(args: argparse.Namespace) -> dict:
    from .estimation.evaluate import evaluate_bvh

    return evaluate_bvh(args.bvh, head=args.head, weights=args.weights)


def _slam(args: argparse.Namespace) -> dict:
    from .tracking.lens_choice import parse_intrinsics, read_lens_file
    from .tracking.solve import SolveOptions, solve_video

    if args.intrinsics and args.lens:
        raise InputError(None, "--intrinsics and --lens both give the lens", "Give one of them")
    known = parse_intrinsics(args.intrinsics) if args.intrinsics else read_lens_file(args.lens) if args.lens else None
    readout = None if args.readout_ms is None else args.readout_ms / 1000.0
    summary = solve_video(args.video, args.out, known, SolveOptions(threads=args.threads, readout_s=readout),
                          _reporter(args, "slam"))
    return {"video": str(args.video), "out": str(args.out), **summary}


def _board(args: argparse.Namespace) -> dict:
    from . import charuco_board

    return charuco_board.write_printable(args.out, args.dpi)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="mee_addon", description="MEE: full-body motion from two watches and a head camera.")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("doctor", help="which of the engine's jobs this Python can run, and what to install for the rest")
    p.set_defaults(run=_doctor)

    p = sub.add_parser("install-torch", help="install PyTorch's CPU build (for the estimate and optimise stages) into a folder")
    p.add_argument("--target", help="the folder to install into; what is there is replaced only when the install succeeds")
    p.add_argument("--source", default=None,
                   help="an index URL, a folder of wheels, or 'pip' for pip's own configuration (default: $MEE_TORCH_INDEX, "
                        "else PyTorch's CPU index)")
    p.add_argument("--plan", action="store_true", help="only say what would be downloaded and its size")
    p.set_defaults(run=_install_torch)

    p = sub.add_parser("inspect", help="what the readers find in a BVH, watch CSV or video file")
    p.add_argument("file")
    p.set_defaults(run=_inspect)

    p = sub.add_parser("synth", help="a full synthetic capture session (watch CSVs, head video, ground truth) from a BVH clip")
    p.add_argument("--bvh", required=True, help="the clip the performer performs after the calibration protocol")
    p.add_argument("--out", required=True, help="the take folder to write (replaced if it is a take)")
    p.add_argument("--seed", type=int, default=0, help="random seed: room, mounting, clocks, noise (default 0)")
    p.add_argument("--stabilisation", default="off",
                   help="electronic stabilisation of the head video: off (default, no telemetry); hypersmooth-off (a GoPro with "
                   "HyperSmooth off: IORI, CORI, GRAV); hypersmooth (stabilised, with the IORI, CORI and GRAV a GoPro "
                   "writes); unrecorded (stabilised, but no IORI, as in a re-encoded file)")
    p.add_argument("--fps", type=float, default=30.0, help="the head camera's frame rate (default 30; GoPros also film at 60)")
    p.add_argument("--scene", choices=("room", "street"), default="room",
                   help="where the take is filmed: a furnished room (default) or outdoors along a street")
    p.add_argument("--lens", choices=("wide", "linear", "pinhole"), default="pinhole",
                   help="the head camera's lens: GoPro Wide (about 118 degrees, fisheye), GoPro Linear (87 degrees) "
                   "or a distortion-free pinhole (default)")
    p.add_argument("--effects", choices=("none", "gopro"), default="none",
                   help="what the camera does to the picture besides its lens: none (default), or a GoPro's rolling "
                   "shutter, motion blur, auto-exposure, sensor noise and compression")
    p.set_defaults(run=_synth)

    p = sub.add_parser("run", help="run the pipeline on a take folder: every stage, or those named")
    p.add_argument("take")
    p.add_argument("--stage", nargs="*", default=None, help="stage names, run in pipeline order (default: all)")
    p.add_argument("--outdated", action="store_true",
                   help="run from the first stage that is not up to date to the end (what Run All does)")
    p.add_argument("--segment", action="append", default=[], metavar="NAME=START:END",
                   help="set a calibration segment by hand, in video seconds (NAME=auto: detect it again); kept in take.json")
    p.add_argument("--swap-watches", action=argparse.BooleanOptionalAction, default=None,
                   help="the watch files are on the other wrists than their names say; kept in take.json")
    p.set_defaults(run=_run)

    p = sub.add_parser("status", help="each stage of a take: done, out of date (and what changed), not run, or waiting")
    p.add_argument("take")
    p.set_defaults(run=_status)

    p = sub.add_parser("eval", help="metrics of a take that has gt.npz (cm, cm/s, degrees, milliseconds)")
    p.add_argument("take")
    p.add_argument("--motion", choices=["est", "opt"], default="est", help="which motion to score (default est)")
    p.set_defaults(run=_eval)

    p = sub.add_parser("export", help="a BVH clip or a take's motion as FBX, glTF binary, USD or BVH (needs bpy)")
    p.add_argument("source", help="a .bvh file or a take folder")
    p.add_argument("--format", choices=["fbx", "glb", "usd", "bvh"], required=True)
    p.add_argument("--out", required=True, help="output file")
    p.add_argument("--preset", choices=sorted(PRESETS), default=None,
                   help="the target tool's axes, units, leaf bones and root motion (default: Blender's conventions)")
    p.add_argument("--root-motion", choices=ROOT_MOTION, default=None,
                   help="the travel on the hips (pelvis), removed (in_place) or on a root bone (root_bone); default: the preset's")
    p.set_defaults(run=_export)

    p = sub.add_parser("demo", help="a synthetic take of the bundled clip, imported, with its performer: .blend, .fbx, .glb, .usd (needs bpy)")
    p.add_argument("--out", default="out", help="output folder (default: out)")
    p.add_argument("--bvh", default=None, help="another BVH clip instead of the bundled one")
    p.set_defaults(run=_demo)

    p = sub.add_parser("bench", help="speed figures, medians of repeated runs")
    p.add_argument("--only", nargs="*", default=None, help="benchmark names to run (default: all)")
    p.add_argument("--repeat", type=int, default=5, help="runs of each fast measurement (default 5)")
    p.set_defaults(run=_bench)

    p = sub.add_parser("train", help="train the motion estimator F_est on the Bandai Namco clips (CPU, about an hour)")
    _training_arguments(p, minutes=62.0, steps=5000)
    p.add_argument("--no-dual", action="store_true", help="ablation: heading-normalised input only")
    p.add_argument("--single-stage", action="store_true", help="ablation: no end-effector stage")
    p.add_argument("--integrated", action="store_true", help="also give the network each wrist's path over the window, "
                   "its acceleration integrated twice and detrended")
    p.add_argument("--slam-head", action="store_true", help="train on a head that errs as camera tracking's does "
                   "(noise, drift within a window, a height off), not only on the ideal head's 5 mm of noise")
    p.add_argument("--augment", default=None, metavar="PARTS",
                   help="ablation: only these augmentations, comma-separated from mirror, body, speed, watch, balance "
                        "('' for the first recipe's; default all)")
    p.add_argument("--dropout", type=_share, default=None, help="dropout in the transformer layers while training (default 0.1; "
                   "the first recipe's 0)")
    p.add_argument("--input-dropout", type=_share, default=None, help="share of input values hidden while training, "
                   "each frame's each feature on its own (default 0)")
    p.add_argument("--pose-jitter", type=_share, default=None, help="share of windows whose upper body is turned a little "
                   "from the recorded pose, a style of its own (default 0)")
    p.add_argument("--weight-decay", type=float, default=None, help="AdamW's weight decay (default 0.05; the first recipe's 1e-4)")
    p.add_argument("--velocity-weight", type=float, default=None, help="the joint-velocity loss's weight (default 2; the first "
                   "recipe's 0.5)")
    p.add_argument("--unseen-styles", default=None, metavar="STYLES",
                   help="dataset 1's styles to hold out whole and choose the model by, comma-separated "
                        "(default happy,chimpira,musical)")
    p.add_argument("--protocol-sessions", type=_count, default=None, metavar="N",
                   help="calibration-protocol sessions added to the training clips (default 20; 0 for none, as "
                        "every model before run E, weights README)")
    p.add_argument("--width", type=_width, default=None, metavar="N",
                   help="the transformers' width, feed-forward twice it (default 128; a multiple of the 4 heads)")
    p.set_defaults(run=_train)

    p = sub.add_parser("train-manifold", help="train F_opt's motion manifold (the autoencoder) on F_est's training clips (CPU, under an hour)")
    _training_arguments(p, minutes=55.0, steps=4000)
    p.set_defaults(run=_train_manifold)

    p = sub.add_parser("eval-bvh", help="synthesise a clip's sensor inputs, estimate the motion, score it against the clip")
    p.add_argument("--bvh", required=True)
    p.add_argument("--head", choices=["gt", "slam"], default="gt", help="head poses: the clip's own (gt) or from SLAM")
    p.add_argument("--weights", default=None, help="F_est checkpoint (default: the bundled weights)")
    p.set_defaults(run=_eval_bvh)

    p = sub.add_parser("slam", help="camera trajectory of any video: camera.npz (a pose every frame) and points.ply")
    p.add_argument("--video", required=True, help="the head camera's MP4/MOV")
    p.add_argument("--out", required=True, help="folder for camera.npz and points.ply")
    p.add_argument("--intrinsics", default=None, metavar="[MODEL:]FX,FY,CX,CY[,DIST...]",
                   help="the lens in pixels of the video: fx,fy,cx,cy (a pinhole), or opencv:fx,fy,cx,cy,k1,k2,p1,p2,k3 "
                   "or fisheye:fx,fy,cx,cy,k1,k2,k3,k4 (default: from the ChArUco board, the GoPro lens table (its focal length refined by up to 5 %% where that "
                   "maps the keyframes better), or estimated)")
    p.add_argument("--lens", default=None, metavar="FILE.json",
                   help="the lens as JSON: model, fx, fy, cx, cy, dist (and width, height if not the video's)")
    p.add_argument("--readout-ms", type=_readout_ms, default=None, metavar="MS",
                   help="the rolling shutter's readout, top row to bottom, 0 for a global shutter (default: read off the "
                   "map with the camera's gyro, where the file has one)")
    p.add_argument("--threads", type=int, default=None, help="CPU threads (default: all cores)")
    p.set_defaults(run=_slam)

    p = sub.add_parser("board", help="the calibration board's ChArUco pattern as a PNG to print (docs/charuco-board.md)")
    p.add_argument("--out", required=True, help="the PNG to write, e.g. board.png")
    p.add_argument("--dpi", type=int, default=300, help="printer resolution the PNG is made for (default 300)")
    p.set_defaults(run=_board)

    for p in sub.choices.values():
        p.add_argument("--json", action="store_true", help="print one JSON object as the last line of stdout")
        p.add_argument("--progress", choices=["bar", "json", "none"], default="bar",
                       help="how long work reports progress: a bar on a terminal (default), JSON lines, or nothing")
    return parser


def _exit_on_terminate() -> None:
    """Turn SIGTERM (a cancelled job) into SystemExit, so partial outputs are cleaned up."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, lambda signum, frame: sys.exit(128 + signum))


def _fail(args: argparse.Namespace, message: str) -> int:
    print(f"error: {message}", file=sys.stderr)
    if args.progress == "json":
        send(Error(message))
    elif args.json:
        print(json.dumps({"error": message}))
    return 2


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    _exit_on_terminate()
    try:
        result = args.run(args)
    except (InputError, OutputError) as exc:
        return _fail(args, str(exc))
    except ModuleNotFoundError as exc:
        # Blender's own Python lacks what the stages need (scipy, torch, pycolmap): say where to get it.
        from .doctor import missing_package_message

        return _fail(args, missing_package_message(f"'{args.command}'", exc))
    if args.progress == "json":
        send(Result(result))
    elif args.json:
        print(json.dumps(result))
    else:
        for key, value in result.items():
            print(f"{key}: {value}")
    return 0
