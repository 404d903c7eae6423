"""Engine work in a child process, so Blender's interface never freezes and a crash stays there.

A ``Job`` runs ``python -m mee_addon ... --progress json --json`` with an explicit
environment. The Python is Blender's own, with the extension folder and Blender's
site-packages (where the extension's wheels are installed) on ``PYTHONPATH``, unless the
preferences name another (*Engine Python*: one that has the capture pipeline's packages,
which Blender does not ship); that one gets only the extension folder, its own packages
being the point. A reader thread collects the JSON lines; the main thread polls (from a
``bpy.app.timers`` callback) and only then touches Blender data. In background mode
(``blender -b``) timers never fire, so stages there run to their end before the operator
returns: in-process with Blender's Python, or in the named one's child.
"""

from __future__ import annotations

import json
import os
import queue
import subprocess
import sys
import threading
from collections.abc import Callable
from pathlib import Path

import bpy

EXTENSION_DIR = Path(__file__).resolve().parents[1]
POLL_S = 0.2
ROOT_PACKAGE = __package__.rpartition(".")[0]


def engine_python() -> str | None:
    """The Python the preferences name for the engine's jobs, or None for Blender's own."""
    addon = bpy.context.preferences.addons.get(ROOT_PACKAGE)
    path = getattr(addon.preferences, "engine_python", "") if addon is not None and addon.preferences else ""
    return bpy.path.abspath(path) if path else None


def child_environment(own_python: bool = True) -> dict[str, str]:
    """The parent's environment with the engine importable. Blender's packages (and any
    PYTHONPATH Blender was started with) only reach Blender's own Python: another
    interpreter brings its own, and Blender's numpy need not match them."""
    env = dict(os.environ)
    if not own_python:
        env["PYTHONPATH"] = str(EXTENSION_DIR)
        return env
    paths = [str(EXTENSION_DIR)] + [p for p in sys.path if p.endswith("site-packages") and os.path.isdir(p)]
    env["PYTHONPATH"] = os.pathsep.join(paths + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env["PYTHONNOUSERSITE"] = "1"
    return env


def engine_command() -> tuple[list[str], dict[str, str]]:
    """How to start ``python -m mee_addon``: the interpreter and its environment."""
    python = engine_python()
    if python is None:
        return [sys.executable, "-m", "mee_addon"], child_environment()
    if not (os.path.isfile(python) and os.access(python, os.X_OK)):
        raise RuntimeError(f"the Engine Python '{python}' is not a program that can be run: choose a python "
                           "executable in Preferences > Add-ons > MEE Mocap, or clear it to use Blender's own")
    return [python, "-m", "mee_addon"], child_environment(own_python=False)


class Job:
    """One engine command running in a child process, with its progress and its outcome."""

    def __init__(self, argv: list[str], label: str) -> None:
        self.label = label
        self.progress = 0.0
        self.message = "starting"
        self.result: dict | None = None
        self.error: str | None = None
        self.cancelled = False
        self._lines: queue.Queue[str | None] = queue.Queue()
        self._stderr: list[str] = []
        command, env = engine_command()
        self._process = subprocess.Popen(
            [*command, *argv, "--progress", "json", "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
        )
        threading.Thread(target=self._read_stdout, daemon=True).start()
        threading.Thread(target=self._read_stderr, daemon=True).start()

    def _read_stdout(self) -> None:
        for line in self._process.stdout:
            self._lines.put(line)
        self._lines.put(None)

    def _read_stderr(self) -> None:
        for line in self._process.stderr:
            self._stderr.append(line)

    @property
    def done(self) -> bool:
        return self.result is not None or self.error is not None

    def poll(self) -> bool:
        """Take in what the child said; True once it has finished (result or error set)."""
        while True:
            try:
                line = self._lines.get_nowait()
            except queue.Empty:
                return self.done
            if line is None:
                self._finish()
                return True
            self._take(line)

    def _take(self, line: str) -> None:
        try:
            message = json.loads(line)
        except json.JSONDecodeError:
            return  # a library printing to stdout; not ours
        if not isinstance(message, dict):
            return
        if "progress" in message and set(message) <= {"progress", "message"}:
            self.progress, self.message = float(message["progress"]), str(message.get("message", ""))
        elif "error" in message:
            self.error = str(message["error"])
        else:
            self.result = message

    def _finish(self) -> None:
        code = self._process.wait()
        if self.cancelled:
            self.error = "cancelled"
        elif code != 0 and self.error is None:
            tail = "".join(self._stderr[-5:]).strip() or f"exit status {code}"
            self.error = f"{self.label} failed: {tail}"
        elif self.result is None and self.error is None:
            self.error = f"{self.label} finished without a result"

    def cancel(self) -> None:
        self.cancelled = True
        if self._process.poll() is None:
            self._process.terminate()

    def wait(self, timeout_s: float | None = None) -> None:
        """Block until the child ends (tests and background mode)."""
        self._process.wait(timeout=timeout_s)
        while not self.poll():
            pass


def run_stage_now(folder: Path, stage: str) -> str | None:
    """A stage run to its end, for ``blender -b``; its error message, or None if it succeeded."""
    if engine_python() is not None:
        try:
            job = Job(["run", str(folder), "--stage", stage], stage.title())
        except RuntimeError as exc:
            return str(exc)
        job.wait()
        return job.error
    from ..mee_addon.errors import InputError
    from ..mee_addon.stages import STAGES

    try:
        STAGES[stage](folder, lambda fraction, message: None)
    except InputError as exc:
        return str(exc)
    except ModuleNotFoundError as exc:
        from ..mee_addon.doctor import missing_package_message

        return missing_package_message(f"the '{stage}' stage", exc, "Blender's Python")
    return None


#: The job per take folder, so the panel can show it and a second start is refused.
RUNNING: dict[str, Job] = {}
#: The last job that ended per take folder, so the panel can show how it went.
FINISHED: dict[str, Job] = {}


def start(key: str, argv: list[str], label: str, on_done: Callable[[Job], None]) -> Job:
    """Start a job and poll it from a timer; ``on_done`` runs on the main thread if it succeeds."""
    if key in RUNNING and not RUNNING[key].done:
        raise RuntimeError(f"{RUNNING[key].label} is still running for this take")
    job = Job(argv, label)
    RUNNING[key] = job

    def tick() -> float | None:
        if not job.poll():
            _redraw()
            return POLL_S
        RUNNING.pop(key, None)
        FINISHED[key] = job
        if not job.error:
            on_done(job)
        _redraw()
        return None

    bpy.app.timers.register(tick, first_interval=POLL_S)
    return job


def _redraw() -> None:
    for window in getattr(bpy.context.window_manager, "windows", []):
        for area in window.screen.areas:
            if area.type == "VIEW_3D":
                area.tag_redraw()
