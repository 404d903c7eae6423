"""Blender's jobs: the engine in a child process, heard through ``mee_addon.messages``, waited on without spinning."""

import json
import os
import shutil
import subprocess
import sys
import time

import pytest
from conftest import DEMO_BVH, ROOT

from mee_addon.messages import Error, Progress, Result, StageWarning, decode, encode


@pytest.fixture(scope="module")
def jobs(extension):
    return extension.operators.jobs


@pytest.fixture(scope="module")
def job_state(extension):
    return extension.job_state


@pytest.fixture
def take(short_take, tmp_path):
    """A copy of the short take whose left watch file ends in a cut-off row, which import warns about."""
    folder = tmp_path / "take"
    shutil.copytree(short_take["dir"], folder)
    with open(folder / "watch_left.csv", "a", encoding="utf-8") as csv:
        csv.write("1.0,2\n")
    return folder


def _cli(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "mee_addon", *argv], cwd=ROOT, capture_output=True, text=True, timeout=120)


def _fake_engine(monkeypatch, jobs, script: str) -> None:
    """Jobs start ``python -c script`` instead of the engine, to stage what a child says and when."""
    monkeypatch.setattr(jobs, "engine_command", lambda own_python=False: ([sys.executable, "-c", script], dict(os.environ)))


def test_the_cli_speaks_messages_to_a_parent_and_plain_json_to_scripts(take):
    heard = [decode(line) for line in _cli("run", str(take), "--stage", "import", "--progress", "json", "--json").stdout.splitlines()]
    plain = _cli("run", str(take), "--stage", "import", "--json")
    assert plain.returncode == 0 and "warning (import): left watch" in plain.stderr  # the stderr line stays
    assert None not in heard and isinstance(heard[0], Progress) and heard[0].stage == "import"
    assert any("cut off" in m.text for m in heard if isinstance(m, StageWarning))
    assert heard[-1] == Result(json.loads(plain.stdout.splitlines()[-1]))


def test_a_job_hears_progress_warnings_and_the_result_the_cli_prints(jobs, take):
    printed = json.loads(_cli("run", str(take), "--stage", "import", "--json").stdout.splitlines()[-1])
    job = jobs.Job(["run", str(take), "--stage", "import"], "Import")
    job.wait(timeout_s=120)
    assert job.error is None and job.done
    assert (job.progress, job.stage) == (1.0, "import")
    assert job.result == printed
    assert all(w.stage == "import" for w in job.warnings)
    assert any("line" in w.text and "cut off" in w.text for w in job.warnings)


def test_a_broken_take_gives_the_engine_message_not_a_traceback(jobs, take):
    spec = json.loads((take / "take.json").read_text())
    (take / "take.json").write_text(json.dumps({**spec, "video": "missing.mp4"}))
    printed = _cli("run", str(take), "--stage", "import", "--json")
    assert printed.returncode == 2
    message = json.loads(printed.stdout.splitlines()[-1])["error"]
    job = jobs.Job(["run", str(take), "--stage", "import"], "Import")
    job.wait(timeout_s=120)
    assert job.result is None and job.error == message
    assert "missing.mp4" in job.error and "Traceback" not in job.error


def test_a_job_runs_any_engine_command(jobs):
    job = jobs.Job(["inspect", str(DEMO_BVH)], "Inspect")
    job.wait(timeout_s=60)
    assert job.error is None
    assert job.result["frames"] == 165 and job.result["kind"] == "bvh"


def test_a_folder_that_is_no_take_is_named_in_the_error(jobs, tmp_path):
    job = jobs.Job(["run", str(tmp_path)], "Run")
    job.wait(timeout_s=60)
    assert job.result is None
    assert "not a take folder" in job.error and str(tmp_path) in job.error


def test_wait_sleeps_until_the_child_ends(jobs, monkeypatch):
    _fake_engine(monkeypatch, jobs, f"import time; time.sleep(1.0); print({encode(Result({'slept': 1}))!r})")
    job = jobs.Job([], "Sleep")
    cpu, wall = time.process_time(), time.monotonic()
    job.wait(timeout_s=30)
    cpu, wall = time.process_time() - cpu, time.monotonic() - wall
    assert job.result == {"slept": 1}
    assert 0.9 < wall < 5.0 and cpu < 0.2


def test_wait_gives_up_at_its_timeout_and_a_cancel_ends_the_child(jobs, monkeypatch):
    _fake_engine(monkeypatch, jobs, "import time; time.sleep(30)")
    job = jobs.Job([], "Sleep")
    start = time.monotonic()
    with pytest.raises(TimeoutError, match="Sleep did not finish"):
        job.wait(timeout_s=0.3)
    assert 0.3 <= time.monotonic() - start < 2.0 and not job.done
    job.cancel()
    job.wait(timeout_s=10)
    assert job.error == "cancelled"


def test_what_is_not_a_message_is_ignored_and_a_silent_child_is_an_error(jobs, monkeypatch):
    lines = ["Reconstruction: 12 images", json.dumps({"frames": 1}), encode(Progress(0.5, "half")),
             encode(StageWarning("slam", "few points")), encode(Result({"ok": True}))]
    _fake_engine(monkeypatch, jobs, f"print({chr(10).join(lines)!r})")
    job = jobs.Job([], "Chatty")
    job.wait(timeout_s=30)
    assert job.result == {"ok": True} and (job.progress, job.message) == (0.5, "half")
    assert [(w.stage, w.text) for w in job.warnings] == [("slam", "few points")]

    _fake_engine(monkeypatch, jobs, "print('nothing of ours')")
    job = jobs.Job([], "Quiet")
    job.wait(timeout_s=30)
    assert job.result is None and job.error == "Quiet finished without a result"


def test_a_crash_reports_the_end_of_stderr_and_an_error_message_wins_over_it(jobs, monkeypatch):
    _fake_engine(monkeypatch, jobs, "import sys; sys.stderr.write('segfault in libfoo\\n'); sys.exit(139)")
    job = jobs.Job([], "Crash")
    job.wait(timeout_s=30)
    assert job.error == "Crash failed: segfault in libfoo"

    _fake_engine(monkeypatch, jobs, f"import sys; print({encode(Error('take.json: bad'))!r}); sys.exit(2)")
    job = jobs.Job([], "Fail")
    job.wait(timeout_s=30)
    assert job.error == "take.json: bad"


def test_cancelled_job_leaves_nothing_behind(jobs, tmp_path):
    out = tmp_path / "cancelled_take"
    job = jobs.Job(["synth", "--bvh", str(DEMO_BVH), "--out", str(out)], "Synthesise")
    while job.progress == 0.0 and not job.poll():
        time.sleep(0.05)  # until it is rendering
    job.cancel()
    job.wait(timeout_s=60)
    assert job.error == "cancelled"
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_job_state_refuses_a_second_job_for_a_take_and_keeps_the_last_one(jobs, job_state, monkeypatch):
    _fake_engine(monkeypatch, jobs, f"import time; time.sleep(0.5); print({encode(Result({}))!r})")
    first = job_state.begin("take-a", lambda: jobs.Job([], "First"))
    with pytest.raises(RuntimeError, match="First is still running"):
        job_state.begin("take-a", lambda: pytest.fail("a second job was started"))
    assert job_state.running("take-a") is first and job_state.running("take-b") is None
    first.wait(timeout_s=30)
    job_state.end("take-a", first)
    assert job_state.running("take-a") is None and job_state.finished("take-a") is first


def test_background_stages_run_through_run_stage(jobs, take):
    assert jobs.run_stage_now(take, "import") is None
    assert (take / "import.json").exists()
    (take / "head.mp4").unlink()
    assert "head.mp4" in jobs.run_stage_now(take, "import")
