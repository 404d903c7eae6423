"""Build the extension zips, one per platform, each bundling the wheels ``extension-wheels.txt`` pins.

Blender's own builder (``blender_ext.py build --split-platforms``) puts into each platform's
zip the manifest's wheels that suit it. The checkout's manifest lists none, so a build of the
bare checkout stays small and quick (the tests use one); this script stages a copy of the
source with the wheels fetched and a manifest naming them, then runs Blender's builder on that
copy. Wheels come unmodified from the package index, for both Pythons Blender embeds, and are
cached outside the clone so a rebuild downloads nothing new.

    python scripts/build_extension.py [--platforms linux-x64 ...] [--output-dir dist]
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PINS = ROOT / "extension-wheels.txt"
CACHE = Path(os.environ.get("MEE_CACHE", Path.home() / ".cache" / "mee-for-blender")) / "extension-wheels"
#: The Pythons Blender embeds: 3.11 in Blender 4.2-5.0, 3.13 from 5.1 on.
PYTHONS = ("3.11", "3.13")
#: Blender's platform name -> the wheel platform tags that install there. Blender 5 needs
#: glibc 2.28; pycolmap's arm64 wheel needs macOS 14, so the macOS zip does too. pip widens a
#: macOS tag to the older releases itself, not a manylinux one, so those are listed.
PLATFORMS = {
    "linux-x64": tuple(f"manylinux_2_{minor}_x86_64" for minor in range(28, 16, -1))
    + ("manylinux2014_x86_64", "manylinux2010_x86_64", "manylinux1_x86_64"),
    "windows-x64": ("win_amd64",),
    "macos-arm64": ("macosx_14_0_arm64",),
}
#: What the staged copy leaves out besides the manifest's own exclusions: nothing a zip holds.
_NOT_STAGED = shutil.ignore_patterns(".git", ".venv", "build", "dist", "out", "tests", "node_modules", "__pycache__",
                                     ".pytest_cache", ".ruff_cache", "*.whl", "*.zip")


def fetch_wheels(platform: str, python: str, pins: Path = PINS) -> list[Path]:
    """The pinned wheels for one platform and Python, downloaded into the cache if missing."""
    folder = CACHE / platform / f"cp{python.replace('.', '')}"
    folder.mkdir(parents=True, exist_ok=True)
    abi = f"cp{python.replace('.', '')}"
    command = [sys.executable, "-m", "pip", "download", "--quiet", "--disable-pip-version-check", "--no-deps",
               "--only-binary=:all:", "--implementation", "cp", "--python-version", python,
               "--abi", abi, "--abi", "abi3", "--abi", "none", "--dest", str(folder), "-r", str(pins)]
    for tag in PLATFORMS[platform]:
        command += ["--platform", tag]
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"build_extension: pip could not fetch the wheels for {platform}, Python {python}:\n"
                         f"{done.stderr.strip()[-2000:]}\nCheck the pins in {pins.name} and the package index.")
    pinned = _pinned_versions(pins)
    wheels = [w for w in sorted(folder.glob("*.whl")) if pinned.get(_distribution(w.name.split("-")[0])) == w.name.split("-")[1]]
    missing = set(pinned) - {_distribution(w.name.split("-")[0]) for w in wheels}
    if missing:
        raise SystemExit(f"build_extension: no {platform} wheel for Python {python} of {', '.join(sorted(missing))}")
    return wheels


def _distribution(name: str) -> str:
    """A distribution name as wheel file names spell it (PEP 427: runs of -_. become _)."""
    return re.sub(r"[-_.]+", "_", name.split("==")[0]).lower()


def _pinned_versions(pins: Path) -> dict[str, str]:
    """Distribution (as wheel names spell it) -> the pinned version."""
    lines = [line.strip() for line in pins.read_text().splitlines() if line.strip() and not line.startswith("#")]
    return {_distribution(line): line.split("==")[1] for line in lines}


def staged_manifest(text: str, platforms: list[str], wheels: list[str]) -> str:
    """The manifest naming only ``platforms`` and listing ``wheels`` (file names in ./wheels)."""
    listed = "".join(f'  "./wheels/{name}",\n' for name in wheels)
    replacement = f"platforms = {platforms!r}\n\nwheels = [\n{listed}]".replace("'", '"')
    text, count = re.subn(r"^platforms = \[[^\]]*\]", replacement, text, count=1, flags=re.MULTILINE)
    if count != 1:
        raise SystemExit("build_extension: blender_manifest.toml has no 'platforms = [...]' line to extend")
    return text


def blender_builder() -> Path:
    """Blender's own extension tool, as the bpy module ships it."""
    import bpy

    return Path(bpy.utils.system_resource("SCRIPTS")) / "addons_core" / "bl_pkg" / "cli" / "blender_ext.py"


def build(platforms: list[str], output_dir: Path) -> list[Path]:
    """One zip per platform in ``output_dir``; returns their paths."""
    unknown = set(platforms) - set(PLATFORMS)
    if unknown:
        raise SystemExit(f"build_extension: unknown platform {sorted(unknown)}; choose from {', '.join(PLATFORMS)}")
    wheels = {w.name: w for platform in platforms for python in PYTHONS for w in fetch_wheels(platform, python)}
    output_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="mee-extension-") as scratch:
        stage = Path(scratch) / "mee_mocap"
        shutil.copytree(ROOT, stage, ignore=_NOT_STAGED, symlinks=False)
        (stage / "wheels").mkdir(exist_ok=True)
        for name, path in wheels.items():
            shutil.copy2(path, stage / "wheels" / name)
        manifest = stage / "blender_manifest.toml"
        manifest.write_text(staged_manifest(manifest.read_text(), platforms, sorted(wheels)))
        before = set(output_dir.glob("*.zip"))
        done = subprocess.run([sys.executable, str(blender_builder()), "build", "--source-dir", str(stage),
                               "--output-dir", str(output_dir), "--split-platforms"], capture_output=True, text=True)
        if done.returncode != 0:
            raise SystemExit(f"build_extension: Blender's builder failed:\n{done.stdout[-3000:]}{done.stderr[-3000:]}")
    built = sorted(set(output_dir.glob("*.zip")) - before) or sorted(output_dir.glob("*.zip"))
    return [z for z in built if any(p.replace("-", "_") in z.name for p in platforms)]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--platforms", nargs="+", default=list(PLATFORMS), choices=list(PLATFORMS))
    parser.add_argument("--output-dir", type=Path, default=ROOT / "dist")
    args = parser.parse_args(argv)
    for path in build(args.platforms, args.output_dir):
        print(f"{path}  {path.stat().st_size / 1e6:.1f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
