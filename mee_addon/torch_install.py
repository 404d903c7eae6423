"""PyTorch's CPU build, installed on demand into a folder of the extension's own.

The estimate and optimise stages need torch, which no extension zip can carry: 200-800 MB a
platform, and the Linux build on PyPI pulls in CUDA (about 3 GB). So the preferences offer one
click that runs pip in the Python that will import it (Blender's own) against PyTorch's CPU
index. pip writes into a scratch folder beside the target and the result is swapped in only
once pip has finished, so a cancelled or failed install leaves the previous one (or none)
exactly as it was. ``MEE_TORCH_INDEX`` points elsewhere: a studio's mirror, ``pip`` for pip's
own configuration, or a folder of wheels for machines with no internet.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import urllib.request
from collections.abc import Callable
from pathlib import Path
from urllib.parse import unquote, urlparse

from .errors import InputError

#: What gets installed, each pinned and installed without pip's dependency resolution: torch
#: declares numpy, whose copy would shadow the numpy Blender is built against (torch runs with
#: Blender's), and setuptools, which only building C++ extensions needs. roma is on PyPI only.
PINS = ("torch==2.13.0", "roma==1.8.0", "filelock==4.6.1", "typing_extensions==4.16.0", "sympy==1.14.0", "mpmath==1.3.0",
        "networkx==3.6.1", "jinja2==3.1.6", "markupsafe==3.0.4", "fsspec==2026.9.0")
CPU_INDEX = "https://download.pytorch.org/whl/cpu"
PYPI = "https://pypi.org/simple"
INDEX_VARIABLE = "MEE_TORCH_INDEX"
#: pip's own progress in bytes (``--progress-bar raw``) came with pip 24.1.
_RAW_PROGRESS_PIP = (24, 1)


def chosen_source(source: str | None = None) -> str:
    """Where the wheels come from: ``source``, else ``MEE_TORCH_INDEX``, else PyTorch's CPU index."""
    return source or os.environ.get(INDEX_VARIABLE) or CPU_INDEX


def source_arguments(source: str | None = None) -> list[str]:
    """pip's arguments for ``chosen_source`` (an index also gets PyPI, for roma)."""
    source = chosen_source(source)
    if source == "pip":
        return []
    if os.path.isdir(source):
        return ["--no-index", "--find-links", source]
    return ["--index-url", source, "--extra-index-url", PYPI]


def _pip(python: str, *args: str) -> list[str]:
    return [python, "-m", "pip", "install", "--disable-pip-version-check", "--no-input", "--only-binary=:all:",
            "--no-deps", "--ignore-installed", *args, *PINS]


def plan(source: str | None = None, python: str = sys.executable) -> dict:
    """What an install would fetch, without fetching it: each package with its version and
    size, and the download in all (bytes; None where a server does not say)."""
    done = subprocess.run(_pip(python, "--dry-run", "--quiet", "--report", "-", *source_arguments(source)),
                          capture_output=True, text=True)
    if done.returncode != 0:
        raise InputError(chosen_source(source), "pip could not find PyTorch there: "
                         + _last_lines(done.stderr), "Check the internet connection, or set MEE_TORCH_INDEX to a "
                         "folder of wheels or a mirror")
    packages = [{"name": item["metadata"]["name"], "version": item["metadata"]["version"],
                 "bytes": _size(item["download_info"]["url"])} for item in json.loads(done.stdout)["install"]]
    sizes = [p["bytes"] for p in packages]
    return {"packages": packages, "download_bytes": None if None in sizes else sum(sizes)}


def _size(url: str) -> int | None:
    """A wheel's size: from the disk, or what the server's HEAD answer says."""
    parsed = urlparse(url)
    if parsed.scheme == "file":
        return os.path.getsize(unquote(parsed.path))
    try:
        with urllib.request.urlopen(urllib.request.Request(url, method="HEAD"), timeout=30) as answer:
            length = answer.headers.get("Content-Length")
    except OSError:
        return None
    return int(length) if length else None


def _last_lines(text: str, count: int = 3) -> str:
    return " ".join(line.strip() for line in text.strip().splitlines()[-count:])


def install(target: str | os.PathLike, source: str | None = None, python: str = sys.executable,
            progress: Callable[[float, str], None] = lambda fraction, message: None) -> dict:
    """Install ``PINS`` into ``target`` (replacing what is there only on success); returns
    what was installed. ``progress`` hears pip's downloads and the install's steps."""
    target = Path(target)
    scratch = target.with_name(target.name + ".partial")
    shutil.rmtree(scratch, ignore_errors=True)
    raw = _pip_version(python) >= _RAW_PROGRESS_PIP
    command = _pip(python, "--target", str(scratch), "--progress-bar", "raw" if raw else "off", *source_arguments(source))
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1)
    lines: list[str] = []
    fetched = 0
    try:
        for line in process.stdout:
            lines.append(line)
            fetched += bool(_FETCHED.match(line))
            _report(line, fetched, progress)
        if process.wait() != 0:
            raise InputError(chosen_source(source), "pip could not install PyTorch: " + _last_lines("".join(lines)),
                             "Check the internet connection and the free disk space, then press Install again")
        progress(0.97, "putting it in place")
        _swap_in(scratch, target)
    finally:
        if process.poll() is None:
            process.terminate()
            process.wait()
        shutil.rmtree(scratch, ignore_errors=True)
    installed = re.findall(r"Successfully installed (.*)", "".join(lines))
    return {"target": str(target), "installed": installed[-1].split() if installed else []}


def _pip_version(python: str) -> tuple[int, ...]:
    done = subprocess.run([python, "-m", "pip", "--version"], capture_output=True, text=True)
    found = re.match(r"pip (\d+)\.(\d+)", done.stdout)
    return (int(found[1]), int(found[2])) if found else (0, 0)


_FETCHED = re.compile(r"\s*(?:Downloading|Processing) (\S+)")


def _report(line: str, fetched: int, progress: Callable[[float, str], None]) -> None:
    """pip's output line as progress: fetching fills 0-0.8 of the bar (by bytes where pip
    says them, else closer to 0.8 with each package), unpacking the rest."""
    if found := re.match(r"Progress (\d+) of (\d+)", line):
        done, total = int(found[1]), int(found[2])
        progress(0.8 * done / max(total, 1), f"downloading {done / 1e6:.0f} of {total / 1e6:.0f} MB")
    elif found := _FETCHED.match(line):
        progress(0.8 * (1.0 - 0.7**fetched), f"fetching {Path(unquote(found[1])).name}")
    elif line.startswith("Installing collected packages"):
        progress(0.85, "unpacking")


def _swap_in(scratch: Path, target: Path) -> None:
    """``scratch`` becomes ``target``; the old target is removed only after the rename."""
    old = target.with_name(target.name + ".old")
    shutil.rmtree(old, ignore_errors=True)
    if target.exists():
        target.rename(old)
    scratch.rename(target)
    shutil.rmtree(old, ignore_errors=True)


def installed_version(target: str | os.PathLike) -> str | None:
    """The torch version installed in ``target``, from its metadata (importing torch takes seconds)."""
    found = sorted(Path(target).glob("torch-*.dist-info"))
    return found[-1].name[len("torch-"):-len(".dist-info")] if found else None
