"""Engine work in a child process, so Blender's interface never freezes and a crash stays there.

A ``Job`` runs ``python -m mee_addon ... --progress json --json`` with an explicit
environment. The Python is Blender's own, with the extension folder and Blender's
site-packages (where the extension's wheels are installed) on ``PYTHONPATH``, unless the
preferences name another (*Engine Python*: one that has the capture pipeline's packages,
which Blender does not ship); that one gets only the extension folder, its own packages
being the point. The child speaks ``mee_addon.messages`` (progress, stage warnings, then a
result or an error); a reader thread decodes them, and the main thread polls (from a
``bpy.app.timers`` callback) and only then touches Blender data. Which job each take has
running or has finished is ``job_state``'s, for the panels to read. In background mode
(``blender -b``) timers never fire, so stages there run to their end before the operator
returns: in-process with Blender's Python, or in the named one's child.
"""

from __future__ import annotations

import os
import queue
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import bpy

from .. import job_state
from ..mee_addon.messages import Error, Message, Progress, Result, StageWarning, decode
from . import torch_location

EXTENSION_DIR = Path(__file__).resolve().parents[1]
POLL_S = 0.2
ROOT_PACKAGE = __package__.rpartition(".")[0]


#: Names the Engine Python where no preferences are saved: ``MEE_ENGINE_PYTHON=... blender -b ...`` on a farm.
ENGINE_PYTHON_VARIABLE = "MEE_ENGINE_PYTHON"


def engine_python() -> str | None:
    """The Python the preferences name for the engine's jobs (else the environment's
    MEE_ENGINE_PYTHON), or None for Blender's own."""
    addon = bpy.context.preferences.addons.get(ROOT_PACKAGE)
    path = getattr(addon.preferences, "engine_python", "") if addon is not None and addon.preferences else ""
    path = path or os.environ.get(ENGINE_PYTHON_VARIABLE, "")
    return bpy.path.abspath(path) if path else None


def child_environment(own_python: bool = True) -> dict[str, str]:
    """The parent's environment with the engine importable. Blender's packages (and any
    PYTHONPATH Blender was started with) only reach Blender's own Python: another
    interpreter brings its own, and Blender's numpy need not match them. The wheels unpacked
    where Blender skipped them and PyTorch installed from the preferences come last, so
    Blender's own numpy is the one found."""
    env = dict(os.environ)
    if not own_python:
        env["PYTHONPATH"] = str(EXTENSION_DIR)
        return env
    paths = [str(EXTENSION_DIR)] + [p for p in sys.path if p.endswith("site-packages") and os.path.isdir(p)]
    paths += [str(f) for f in (torch_location.unpacked_wheels_folder(), torch_location.installed_folder()) if f]
    env["PYTHONPATH"] = os.pathsep.join(paths + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env["PYTHONNOUSERSITE"] = "1"
    return env


def engine_command(own_python: bool = False) -> tuple[list[str], dict[str, str]]:
    """How to start ``python -m mee_addon``: the interpreter and its environment; Blender's
    own with ``own_python`` (installing into Blender's Python), else the preferences' choice."""
    python = None if own_python else engine_python()
    if python is None:
        return [sys.executable, "-m", "mee_addon"], child_environment()
    if not (os.path.isfile(python) and os.access(python, os.X_OK)):
        raise RuntimeError(f"the Engine Python '{python}' is not a program that can be run: choose a python "
                           "executable in Preferences > Add-ons > MEE Mocap, or clear it to use Blender's own")
    return [python, "-m", "mee_addon"], child_environment(own_python=False)


class Job:
    """One engine command running in a child process, with its progress and its outcome.

    Two reader threads drain the child's stdout (decoded into ``messages``) and stderr, so
    neither pipe fills and blocks the child; ``poll`` takes in what has arrived without
    waiting, ``wait`` blocks on the same queue.
    """

    def __init__(self, argv: list[str], label: str, own_python: bool = False) -> None:
        self.label = label
        self.progress = 0.0
        self.message = "starting"
        self.stage: str | None = None
        self.warnings: list[StageWarning] = []
        self.result: dict | None = None
        self.error: str | None = None
        self.cancelled = False
        self._ended = False
        self._messages: queue.Queue[Message | None] = queue.Queue()
        self._stderr: list[str] = []
        command, env = engine_command(own_python)
        self._process = subprocess.Popen(
            [*command, *argv, "--progress", "json", "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
        )
        self._stderr_reader = threading.Thread(target=self._read_stderr, daemon=True)
        self._stderr_reader.start()
        threading.Thread(target=self._read_stdout, daemon=True).start()

    def _read_stdout(self) -> None:
        for line in self._process.stdout:
            message = decode(line)
            if message is not None:  # anything else is a library printing, not ours
                self._messages.put(message)
        self._messages.put(None)

    def _read_stderr(self) -> None:
        for line in self._process.stderr:
            self._stderr.append(line)

    @property
    def done(self) -> bool:
        """The child has ended and ``result`` or ``error`` says how."""
        return self._ended

    def poll(self) -> bool:
        """Take in what the child said, without waiting; True once it has ended."""
        while not self.done:
            try:
                message = self._messages.get_nowait()
            except queue.Empty:
                return False
            self._take(message)
        return True

    def wait(self, timeout_s: float | None = None) -> None:
        """Block until the child has finished (tests and background mode), sleeping on the
        reader's queue; TimeoutError if it has not within ``timeout_s``."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while not self.done:
            remaining = None if deadline is None else max(deadline - time.monotonic(), 0.0)
            try:
                message = self._messages.get(timeout=remaining)
            except queue.Empty:
                raise TimeoutError(f"{self.label} did not finish within {timeout_s} s") from None
            self._take(message)

    def _take(self, message: Message | None) -> None:
        match message:
            case None:
                self._finish()
            case Progress(fraction, text, stage):
                self.progress, self.message, self.stage = fraction, text, stage
            case StageWarning():
                self.warnings.append(message)
            case Result(value):
                self.result = value
            case Error(text):
                self.error = text

    def _finish(self) -> None:
        """The child closed its stdout: its exit status and stderr say how it ended, and a
        cancelled job's error is "cancelled" whatever the child managed to say."""
        code = self._process.wait()
        self._stderr_reader.join()
        if self.cancelled:
            self.error = "cancelled"
        elif code != 0 and self.error is None:
            tail = "".join(self._stderr[-5:]).strip() or f"exit status {code}"
            self.error = f"{self.label} failed: {tail}"
        elif self.result is None and self.error is None:
            self.error = f"{self.label} finished without a result"
        self._ended = True

    def cancel(self) -> None:
        self.cancelled = True
        if self._process.poll() is None:
            self._process.terminate()


def answer(argv: list[str], label: str, timeout_s: float | None = None, own_python: bool = False) -> dict:
    """A short engine command run to its end (a check, a plan, ``blender -b``): its result, or
    RuntimeError with the reason when it cannot start, does not finish in time, or fails."""
    job = Job(argv, label, own_python)
    try:
        job.wait(timeout_s=timeout_s)
    except TimeoutError as exc:
        job.cancel()
        raise RuntimeError(str(exc)) from None
    if job.error:
        raise RuntimeError(job.error)
    return job.result


def run_stage_now(folder: Path, stage: str) -> str | None:
    """A stage run to its end, for ``blender -b``; its error message, or None if it succeeded.

    In Blender's own Python the stage runs in this process through ``run_stage``; with an
    Engine Python it runs in that Python's child, waited on."""
    from ..mee_addon.stages import STAGES, run_stage

    if engine_python() is not None:
        try:
            job = Job(["run", str(folder), "--stage", stage], STAGES[stage].label)
        except RuntimeError as exc:
            return str(exc)
        job.wait()
        return job.error
    from ..mee_addon.errors import InputError, OutputError

    try:
        run_stage(folder, stage)
    except (InputError, OutputError) as exc:
        return str(exc)
    except ModuleNotFoundError as exc:
        from ..mee_addon.doctor import missing_package_message

        return missing_package_message(f"the '{stage}' stage", exc, "Blender's Python")
    return None


def start(key: str, argv: list[str], label: str, on_done: Callable[[Job], None], own_python: bool = False) -> Job:
    """Start a job for the take ``key`` (or other work, such as installing PyTorch) and poll it
    from a timer; ``on_done`` runs on the main thread if it succeeds. RuntimeError while
    ``key`` has a job running."""
    job = job_state.begin(key, lambda: Job(argv, label, own_python))

    def tick() -> float | None:
        if not job.poll():
            _redraw()
            return POLL_S
        job_state.end(key, job)
        if not job.error:
            on_done(job)
        _redraw()
        return None

    bpy.app.timers.register(tick, first_interval=POLL_S)
    return job


def _redraw() -> None:
    for window in getattr(bpy.context.window_manager, "windows", []):
        for area in window.screen.areas:
            if area.type in {"VIEW_3D", "PREFERENCES"}:
                area.tag_redraw()
