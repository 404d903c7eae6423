"""Shared paths and clips for the tests."""

from __future__ import annotations

import contextlib
from pathlib import Path

import pytest

from mee_addon.bvh import read_bvh
from mee_addon.data import DEMO_BVH

ROOT = Path(__file__).resolve().parents[1]
BANDAI_DIR = Path(__file__).resolve().parent / "data" / "bandai"
BANDAI_CLIPS = [DEMO_BVH, *sorted(BANDAI_DIR.glob("*.bvh"))]


@pytest.fixture(scope="session")
def engine_python() -> str:
    """The Python that runs the capture stages for an extension under test: this one, or in
    the other Blender legs (4.2, 4.5, 5.2: their environments have no torch) the project's own
    environment, as a user's *Engine Python* would be."""
    import os
    import sys

    return os.environ.get("MEE_TEST_ENGINE_PYTHON", sys.executable)


@pytest.fixture(scope="session")
def torch_wheels() -> Path:
    """PyTorch's CPU wheels, as *Install PyTorch (CPU)* installs them, kept in the cache. On
    this machine pip takes torch's CPU build from local disk (for Python 3.11 only, DESIGN.md
    section 5) and the rest from the package index."""
    import os
    import subprocess
    import sys

    from mee_addon.torch_install import PINS

    cache = Path(os.environ.get("MEE_CACHE", Path.home() / ".cache" / "mee-for-blender"))
    folder = cache / "torch-wheels" / f"cp{sys.version_info[0]}{sys.version_info[1]}"
    folder.mkdir(parents=True, exist_ok=True)
    with _exclusive(folder.with_suffix(".lock")):  # one download at a time into the cache
        done = subprocess.run([sys.executable, "-m", "pip", "download", "--quiet", "--disable-pip-version-check", "--no-deps",
                               "--only-binary=:all:", "--dest", str(folder), *PINS], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    return folder


@pytest.fixture()
def operators_engine(engine_python, monkeypatch):
    """Operators that run stages in background Blender run them in the Engine Python where
    this Python lacks the stages' packages (the other Blender legs), as they would for a user."""
    import sys

    if engine_python != sys.executable:
        monkeypatch.setenv("MEE_ENGINE_PYTHON", engine_python)
    return engine_python


@pytest.fixture(scope="session")
def demo_clip():
    return read_bvh(DEMO_BVH)


@pytest.fixture(scope="session")
def demo_keyframes():
    """Renders the demo clip (30 fps) into a folder and picks its keyframes at 640 x 360, into
    ``folder / "images"``: what tests of the keyframe map build on."""
    from mee_addon.synth.demo_clip import render_demo_clip
    from mee_addon.tracking.keyframes import Keyframes, select_keyframes

    def render(folder: Path, seconds: float, seed: int) -> Keyframes:
        render_demo_clip(folder / "clip.mp4", seconds, seed=seed)
        (folder / "images").mkdir()
        return select_keyframes(folder / "clip.mp4", (640, 360), folder / "images", int(round(seconds * 30)), 30.0)

    return render


@pytest.fixture(scope="session")
def demo_motion_set():
    """The demo clip as F_est's training data: one clip of arrays, as ``estimation.dataset`` caches them."""
    import numpy as np

    from mee_addon.estimation import dataset
    from mee_addon.retarget import retarget

    motion = retarget(read_bvh(DEMO_BVH))
    arrays = dataset.clip_arrays(motion)
    return dataset.MotionSet(["demo"], np.array([0, motion.num_frames]), motion.skeleton.offsets[None].astype(np.float32),
                             arrays["root"], arrays["quats"], arrays["wrist_acc"], arrays["contacts"]), motion


@pytest.fixture(scope="session")
def blender():
    """The extension's Blender layer, loaded from this checkout into the bpy module."""
    from mee_addon.extension import blender_layer

    return blender_layer


CLIP_SECONDS = 2.0


def _in_engine(engine_python: str, *argv: str) -> dict:
    """The engine's command line run in the Engine Python; its JSON result."""
    import json
    import subprocess

    done = subprocess.run([engine_python, "-m", "mee_addon", *argv, "--json"], cwd=ROOT, capture_output=True, text=True,
                          timeout=1200)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def _own_engine(engine_python: str) -> bool:
    import sys

    return engine_python == sys.executable


def _built_once(tmp_path_factory, name: str, build) -> tuple[Path, object]:
    """A folder filled by ``build(folder)`` once per test run, and what ``build`` returned.

    Under pytest-xdist every worker has a session of its own, so a session fixture would
    render its take once per worker, minutes each. The first worker to need it builds it in
    the run's shared temporary folder while the others wait on a lock, then all read it.
    ``build`` returns something JSON can hold.
    """
    import json
    import os
    import shutil

    if "PYTEST_XDIST_WORKER" not in os.environ:
        folder = tmp_path_factory.mktemp(name)
        return folder, build(folder)
    shared = tmp_path_factory.getbasetemp().parent / name  # the run's folder, above each worker's
    done = shared.with_suffix(".json")
    with _exclusive(shared.with_suffix(".lock")):
        if not done.exists():
            shutil.rmtree(shared, ignore_errors=True)  # what a failed attempt left
            shared.mkdir()
            done.write_text(json.dumps({"result": build(shared)}))
    return shared, json.loads(done.read_text())["result"]


@contextlib.contextmanager
def _exclusive(lock: Path):
    """Held by one test process at a time (workers of one run, or runs side by side)."""
    import fcntl

    with open(lock, "w") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


@pytest.fixture(scope="session")
def short_take(tmp_path_factory, engine_python):
    """One synthetic take shared by the test modules: the protocol plus two seconds of walk."""
    import numpy as np

    from mee_addon.bvh import write_bvh
    from mee_addon.retarget import retarget

    def build(folder: Path) -> dict:
        clip = retarget(read_bvh(DEMO_BVH)).slice(0, int(CLIP_SECONDS * 30))
        write_bvh(folder / "short.bvh", clip)
        if not _own_engine(engine_python):
            return _in_engine(engine_python, "synth", "--bvh", str(folder / "short.bvh"), "--out", str(folder / "take"),
                              "--seed", "3")
        from mee_addon.synth.session import synthesise

        return synthesise(folder / "short.bvh", folder / "take", seed=3)

    folder, summary = _built_once(tmp_path_factory, "synth", build)
    gt = dict(np.load(folder / "take" / "gt.npz"))
    return {"dir": folder / "take", "summary": summary, "gt": gt}


@pytest.fixture(scope="session")
def take_at_60(short_take, tmp_path_factory, engine_python):
    """The short take filmed at 60 fps, as GoPros often are, through every stage."""
    bvh = str(short_take["dir"].parent / "short.bvh")

    def build(folder: Path) -> None:
        take = folder / "take"
        if not _own_engine(engine_python):
            _in_engine(engine_python, "synth", "--bvh", bvh, "--out", str(take), "--seed", "3", "--fps", "60")
            _in_engine(engine_python, "run", str(take))
            return
        from mee_addon.stages import STAGES, run_stage
        from mee_addon.synth.session import synthesise

        synthesise(bvh, take, seed=3, fps=60.0)
        for stage in STAGES:
            run_stage(take, stage, lambda fraction, message: None)

    folder, _ = _built_once(tmp_path_factory, "fps60", build)
    return folder / "take"


@pytest.fixture(scope="session")
def extension(blender):
    """The checkout registered in the bpy module as Blender would, unregistered at the end."""
    import importlib

    from mee_addon.extension import CHECKOUT_PACKAGE

    blender("performer")  # loads the checkout as a package
    package = importlib.import_module(CHECKOUT_PACKAGE)
    package.register()
    yield package
    package.unregister()
