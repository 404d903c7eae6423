"""Which stages are up to date: what Run All resumes from, and the ``status`` command."""

import json
import os
import shutil
import subprocess
import sys

from conftest import ROOT

from mee_addon.stages import run_stage
from mee_addon.stages.status import stage_state, stage_states, stages_to_run


def _states(take):
    return {s.stage: s.state for s in stage_states(take)}


def test_a_stage_is_out_of_date_once_a_file_it_read_changes(short_take, tmp_path):
    take = tmp_path / "take"
    shutil.copytree(short_take["dir"], take)
    assert _states(take)["import"] == "not_run" and stage_state(take, "calibrate").state == "waiting"
    assert "needs import.json: run the 'import' stage first" in stage_state(take, "calibrate").reason
    run_stage(take, "import")
    states = _states(take)
    assert states["import"] == "done" and states["slam"] == "not_run" and states["calibrate"] == "not_run"
    assert states["estimate"] == "waiting"
    assert stages_to_run(take) == ["slam", "calibrate", "estimate", "keypoints", "optimise"]
    imported = stage_state(take, "import")
    assert imported.reason.startswith("done in ")
    # What it found, as the panel says it under the button, and the user's files it read.
    assert imported.result == f"{short_take['summary']['duration_s']:.1f} s of video at 30.00 fps, left and right watches"
    assert {"take.json", "head.mp4", "watch_left.csv", "watch_right.csv"} <= set(imported.reads)
    assert stage_state(take, "slam").reads == ("take.json",) and stage_state(take, "slam").result == ""
    assert stage_state(take, "calibrate").reads[:2] == ("take.json", "import.json")
    # The user's own file changes: the stage that read it is out of date, and Run All starts there.
    watch = next(take.glob("*left*.csv"))
    later = watch.stat().st_mtime + 10
    os.utime(watch, (later, later))
    assert stage_state(take, "import").state == "out_of_date"
    assert stage_state(take, "import").reason == f"{watch.name} changed since it ran"
    assert stages_to_run(take)[0] == "import"


def test_status_command_and_run_outdated(short_take, tmp_path):
    take = tmp_path / "take"
    shutil.copytree(short_take["dir"], take)
    run_stage(take, "import")
    done = subprocess.run([sys.executable, "-m", "mee_addon", "status", str(take), "--json"], cwd=ROOT,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert [s["state"] for s in report["stages"]][:3] == ["done", "not_run", "not_run"]
    assert report["run_all"][0] == "slam"
    both = subprocess.run([sys.executable, "-m", "mee_addon", "run", str(take), "--outdated", "--stage", "import"],
                          cwd=ROOT, capture_output=True, text=True)
    assert both.returncode != 0 and "--outdated and --stage both choose the stages" in both.stderr
    assert "Traceback" not in both.stderr
    nothing = subprocess.run([sys.executable, "-m", "mee_addon", "status", str(tmp_path / "no-take")], cwd=ROOT,
                             capture_output=True, text=True)
    assert nothing.returncode != 0 and "no-take" in nothing.stderr and "Traceback" not in nothing.stderr
