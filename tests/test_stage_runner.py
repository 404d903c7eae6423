"""The stage runner's promises: every stage's outputs appear together or not at all, a killed or
failed run leaves the take as it was, and writes never escape the take through a symlink."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mee_addon.artefacts import read_stage_record
from mee_addon.calibration.segment_ranges import save_overrides
from mee_addon.errors import InputError, OutputError
from mee_addon.stages import STAGES, run_stage
from mee_addon.stages.runner import journal_path, recover, staging_dir
from mee_addon.take import Take, TakeSpec, write_take

ROOT = Path(__file__).resolve().parents[1]
IMPORT_OUTPUTS = ("imu_left.npz", "imu_right.npz", "import.json", "stage_import.json")


def _take_with_media_outside(short_take, folder: Path) -> Path:
    """A take folder holding only take.json, naming the short take's media by absolute path."""
    source = Take(short_take["dir"])
    folder.mkdir(parents=True, exist_ok=True)
    write_take(folder, TakeSpec(video=str(source.video_path.resolve()), watch_left=str(source.watch_path("left").resolve()),
                                watch_right=str(source.watch_path("right").resolve()),
                                camera_start_wall_time=source.spec.camera_start_wall_time))
    return folder


def _contents(folder: Path, names) -> dict[str, bytes | None]:
    return {name: (folder / name).read_bytes() if (folder / name).exists() else None for name in names}


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith((".staging-", ".commit-")) or ".partial" in p.name)


@pytest.fixture(scope="module")
def imported(short_take, tmp_path_factory) -> Path:
    take = _take_with_media_outside(short_take, tmp_path_factory.mktemp("runner") / "take")
    run_stage(take, "import")
    return take


def test_each_stage_needs_only_take_json_and_what_earlier_stages_make():
    made = {"take.json"}
    for stage in STAGES.values():
        assert stage.outputs and stage.label and stage.description
        assert set(stage.inputs) <= made and set(stage.optional_inputs) <= made, stage.name
        made |= set(stage.outputs)


def test_a_stage_writes_its_outputs_and_a_record_with_its_warnings(imported):
    assert all((imported / name).is_file() for name in IMPORT_OUTPUTS)
    record = read_stage_record(imported, "import")
    assert record.outputs == ["imu_left.npz", "imu_right.npz", "import.json"]
    assert record.seconds > 0 and record.summary["video"]["frames"] > 0
    # The synthetic watches write two duplicated rows each; the readers repair and say so.
    assert sum("dropped 2 rows repeating" in w for w in record.warnings) == 2
    assert _leftovers(imported) == []


def test_unknown_stage_and_missing_inputs_are_named(imported, tmp_path):
    with pytest.raises(InputError, match="unknown stage 'dance'"):
        run_stage(imported, "dance")
    bare = _take_with_media_outside_copy(imported, tmp_path / "bare")
    with pytest.raises(InputError, match=r"has no calibrated.npz.*Run the 'calibrate' stage first"):
        run_stage(bare, "estimate")
    assert _leftovers(bare) == []


def _take_with_media_outside_copy(take: Path, folder: Path) -> Path:
    folder.mkdir()
    shutil.copy(take / "take.json", folder / "take.json")
    return folder


def test_a_failed_stage_leaves_every_artefact_as_it_was(imported, tmp_path):
    take = tmp_path / "take"
    shutil.copytree(imported, take)
    before = _contents(take, IMPORT_OUTPUTS)
    spec = Take(take).spec
    write_take(take, TakeSpec(video=spec.video, watch_left=spec.watch_left, watch_right=str(tmp_path / "missing.csv"),
                              camera_start_wall_time=spec.camera_start_wall_time))
    with pytest.raises(InputError, match="missing.csv"):
        run_stage(take, "import")
    assert _contents(take, IMPORT_OUTPUTS) == before
    assert _leftovers(take) == []


def test_an_interrupted_commit_is_finished_by_the_next_run(imported, tmp_path):
    """The state a kill between two renames leaves: journal written, one file moved, one not."""
    take = tmp_path / "take"
    shutil.copytree(imported, take)
    staging = staging_dir(take, "import")
    staging.mkdir()
    (staging / "import.json").write_text('{"new": true}')
    (take / "imu_left.npz").write_bytes(b"already moved")
    journal_path(take, "import").write_text(json.dumps({"files": ["imu_left.npz", "import.json"], "remove": []}))
    assert recover(take) == ["finished the interrupted commit of 'import'"]
    assert json.loads((take / "import.json").read_text()) == {"new": True}
    assert (take / "imu_left.npz").read_bytes() == b"already moved"
    assert _leftovers(take) == []


def test_a_stale_output_the_stage_no_longer_writes_is_removed(imported, tmp_path):
    take = tmp_path / "take"
    shutil.copytree(imported, take)
    (take / "calibration_camera.png").write_bytes(b"from a run that had a camera track")
    staging = staging_dir(take, "calibrate")
    (staging / "sub").mkdir(parents=True)  # what a killed calibrate run left, never committed
    run_stage(take, "import")
    assert (take / "calibration_camera.png").exists()  # not the import stage's to remove
    assert recover(take, "calibrate") == ["removed what an interrupted 'calibrate' run left"]
    assert _leftovers(take) == []


def _cli(*args: str, **kwargs) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "mee_addon", *args], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kwargs)


def test_killed_at_any_moment_the_take_holds_the_old_outputs_or_the_new_never_a_mix(imported, tmp_path):
    take = tmp_path / "take"
    shutil.copytree(imported, take)
    old = _contents(take, IMPORT_OUTPUTS)
    runs = []  # the faster of two, so a run slowed by a loaded machine does not push every kill past the commit
    for _ in range(2):
        start = time.perf_counter()
        assert _cli("run", str(take), "--stage", "import").wait() == 0
        runs.append(time.perf_counter() - start)
    whole_run = min(runs)
    new = _contents(take, IMPORT_OUTPUTS)
    assert new["import.json"] == old["import.json"]  # same inputs, same summary
    outcomes = set()
    for n in range(8):
        shutil.rmtree(take)
        shutil.copytree(imported, take)
        process = _cli("run", str(take), "--stage", "import")
        time.sleep(whole_run * (0.1 + 0.1 * n))
        process.send_signal(signal.SIGKILL)
        process.wait()
        now = _contents(take, IMPORT_OUTPUTS)
        recover(take, "import")
        after = _contents(take, IMPORT_OUTPUTS)
        # Whatever the kill interrupted, once recovered the take is one run's outputs, all of them.
        assert after["stage_import.json"] is not None and all(after[name] is not None for name in IMPORT_OUTPUTS)
        assert after["stage_import.json"] in (old["stage_import.json"], now["stage_import.json"])
        outcomes.add("old" if after["stage_import.json"] == old["stage_import.json"] else "new")
        assert _leftovers(take) == []
        run_stage(take, "import")  # and the next run works
    assert "old" in outcomes  # kills that came before the commit left the previous run's files


def test_a_symlinked_artefact_is_replaced_not_written_through(imported, tmp_path):
    take = tmp_path / "take"
    shutil.copytree(imported, take)
    outside = tmp_path / "precious.json"
    outside.write_text("do not touch")
    (take / "import.json").unlink()
    (take / "import.json").symlink_to(outside)
    run_stage(take, "import")
    assert outside.read_text() == "do not touch"
    assert not (take / "import.json").is_symlink() and json.loads((take / "import.json").read_text())["video"]


def test_a_symlinked_take_json_is_replaced_by_segment_overrides(imported, tmp_path):
    take = tmp_path / "take"
    shutil.copytree(imported, take)
    outside = tmp_path / "shared_take.json"
    shutil.move(take / "take.json", outside)
    original = outside.read_bytes()
    (take / "take.json").symlink_to(outside)
    save_overrides(take, ["tpose=6.0:9.0"])
    assert outside.read_bytes() == original
    assert not (take / "take.json").is_symlink() and Take(take).spec.segments == {"tpose": (6.0, 9.0)}


def test_a_device_named_as_a_watch_file_is_refused_at_once(imported, tmp_path):
    take = tmp_path / "take"
    shutil.copytree(imported, take)
    spec = Take(take).spec
    write_take(take, TakeSpec(video=spec.video, watch_left="/dev/zero", watch_right=spec.watch_right,
                              camera_start_wall_time=spec.camera_start_wall_time))
    start = time.perf_counter()
    with pytest.raises(InputError, match="/dev/zero: is a character device"):
        run_stage(take, "import")
    assert time.perf_counter() - start < 5


class _SmallDisk:
    """A real file system with little room: a tmpfs (needs root), else a file-size limit on the child."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        folder.mkdir()
        self.mounted = os.geteuid() == 0 and subprocess.run(
            ["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(folder)], capture_output=True).returncode == 0

    def fill(self, keep_free: int) -> None:
        if self.mounted:
            free = shutil.disk_usage(self.folder).free
            (self.folder / "filler").write_bytes(b"\0" * max(free - keep_free, 0))

    def preexec(self):
        if self.mounted:
            return None
        import resource

        def limit():
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG instead
            resource.setrlimit(resource.RLIMIT_FSIZE, (8192, 8192))
        return limit

    def remount_read_only(self) -> bool:
        return self.mounted and subprocess.run(["mount", "-o", "remount,ro", str(self.folder)], capture_output=True).returncode == 0

    def close(self) -> None:
        if self.mounted:
            subprocess.run(["umount", str(self.folder)], check=True)


def test_a_full_disk_is_an_output_error_and_the_previous_results_stay(imported, tmp_path):
    disk = _SmallDisk(tmp_path / "disk")
    try:
        take = disk.folder / "take"
        shutil.copytree(imported, take, ignore=shutil.ignore_patterns("filler"))
        before = _contents(take, IMPORT_OUTPUTS)
        disk.fill(keep_free=8192)
        process = _cli("run", str(take), "--stage", "import", preexec_fn=disk.preexec())
        out, err = process.communicate(timeout=120)
        assert process.returncode == 2, err
        assert "Traceback" not in err and "could not write" in err and "Free some disk space" in err
        assert _contents(take, IMPORT_OUTPUTS) == before
        assert _leftovers(take) == []
    finally:
        disk.close()


def test_a_read_only_take_folder_is_an_output_error_before_any_work(imported, tmp_path):
    disk = _SmallDisk(tmp_path / "disk")
    try:
        take = disk.folder / "take"
        shutil.copytree(imported, take)
        before = _contents(take, IMPORT_OUTPUTS)
        if disk.remount_read_only():
            with pytest.raises(OutputError, match="cannot write in the take folder"):
                run_stage(take, "import")
        else:  # no root: a folder without write permission says the same
            take.chmod(0o555)
            with pytest.raises(OutputError, match="cannot write in the take folder"):
                run_stage(take, "import")
            take.chmod(0o755)
        assert _contents(take, IMPORT_OUTPUTS) == before
    finally:
        disk.close()
