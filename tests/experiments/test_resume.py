"""SIGKILL mid-run loses nothing; `resume` finishes without losing or duplicating records."""

import json
import signal
import subprocess
import sys
import time

import pytest

from tests.experiments.helpers import REPO, cli_env, read_records, run_dirs, strip_wall


def _start(tmp_path, *args):
    return subprocess.Popen([sys.executable, "-m", "experiments.cli", "run", *args, "--out", "o"],
                            cwd=tmp_path, env=cli_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _wait_for_records(tmp_path, n, timeout=60.0):
    deadline = time.time() + timeout
    while time.time() < deadline:
        dirs = run_dirs(tmp_path / "o")
        if dirs and (dirs[0] / "metrics.jsonl").exists():
            text = (dirs[0] / "metrics.jsonl").read_text()
            if text.count("\n") >= n:
                return dirs[0]
        time.sleep(0.05)
    raise AssertionError("the run did not write records in time")


def _reference(cli, tmp_path, *sets):
    res = cli("run", "test_walk", *sets, "--out", "ref")
    assert res.returncode == 0, res.stderr
    (ref,) = run_dirs(tmp_path / "ref")
    return strip_wall(read_records(ref))


def _kill_mid_run(tmp_path, sets, after):
    proc = _start(tmp_path, "test_walk", *sets)
    run = _wait_for_records(tmp_path, after)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    return run


def test_kill_and_resume_from_checkpoint(cli, tmp_path):
    sets = ["--set", "steps=40", "--set", "sleep_s=0.05", "--seeds", "2"]
    run = _kill_mid_run(tmp_path, sets, after=10)
    text = (run / "metrics.jsonl").read_text()
    for line in text.splitlines():
        if line.strip():
            json.loads(line)  # every line written before the kill parses
    assert json.loads((run / "meta.json").read_text())["status"] != "done"
    assert not (run / "summary.json").exists()

    res = cli("resume", str(run))
    assert res.returncode == 0, res.stderr
    assert json.loads((run / "meta.json").read_text())["status"] == "done"
    fast = [s.replace("0.05", "0") for s in sets]
    assert strip_wall(read_records(run)) == _reference(cli, tmp_path, *fast)


def test_kill_and_resume_restarts_only_unfinished_seeds(cli, tmp_path):
    sets = ["--set", "steps=8", "--set", "sleep_s=0.05", "--set", "checkpoint=false",
            "--seeds", "3"]
    run = _kill_mid_run(tmp_path, sets, after=11)  # seed 0 done, seed 1 part-way
    before = read_records(run)
    seed0_before = [r for r in before if r["seed"] == 0]
    assert len(seed0_before) == 8 and (run / "seeds" / "0.json").exists()
    res = cli("resume", str(run))
    assert res.returncode == 0, res.stderr
    after = read_records(run)
    assert [r for r in after if r["seed"] == 0] == seed0_before  # untouched, wall fields too
    fast = [s.replace("0.05", "0") for s in sets]
    assert strip_wall(after) == _reference(cli, tmp_path, *fast)


def test_resume_with_a_bad_backend_is_bad_input_and_changes_nothing(cli, tmp_path):
    sets = ["--set", "steps=30", "--set", "sleep_s=0.05"]
    run = _kill_mid_run(tmp_path, sets, after=5)
    before = (run / "metrics.jsonl").read_text()
    for bad, expect in ((["--backend", "gpu"], "--backend must be one of local, ray"),
                        (["--workers", "0"], "--workers must be >= 1")):
        res = cli("resume", str(run), *bad)
        assert res.returncode == 2 and expect in res.stderr, res.stderr
        assert (run / "metrics.jsonl").read_text() == before
    assert cli("resume", str(run), "--backend", "local", "--workers", "1").returncode == 0
    fast = [s.replace("0.05", "0") for s in sets]
    assert strip_wall(read_records(run)) == _reference(cli, tmp_path, *fast)


def test_torn_last_line_is_dropped_on_resume(cli, tmp_path):
    sets = ["--set", "steps=30", "--set", "sleep_s=0.05"]
    run = _kill_mid_run(tmp_path, sets, after=5)
    with open(run / "metrics.jsonl", "a") as fh:
        fh.write('{"seed": 0, "step": 99')  # a record cut by the kill
    assert cli("resume", str(run)).returncode == 0
    fast = [s.replace("0.05", "0") for s in sets]
    assert strip_wall(read_records(run)) == _reference(cli, tmp_path, *fast)


def _wait_for_status(tmp_path, status, timeout=60.0):
    """The run directory once its meta.json says ``status`` (the CLI writes meta.json only
    after its signal handlers are in place)."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        dirs = run_dirs(tmp_path / "o")
        if dirs and (dirs[0] / "meta.json").exists():
            try:
                if json.loads((dirs[0] / "meta.json").read_text()).get("status") == status:
                    return dirs[0]
            except json.JSONDecodeError:  # pragma: no cover - meta.json is written atomically
                pass
        time.sleep(0.02)
    raise AssertionError(f"the run did not reach status {status!r} in time")


def _ignore_sigint():  # what a shell does to a background job: SIGINT arrives ignored
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@pytest.mark.parametrize("inherited", ["default", "ignored"])
def test_ctrl_c_marks_the_run_interrupted(tmp_path, inherited):
    proc = subprocess.Popen(
        [sys.executable, "-m", "experiments.cli", "run", "test_walk", "--set", "steps=400",
         "--set", "sleep_s=0.05", "--out", "o"], cwd=tmp_path, env=cli_env(),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=_ignore_sigint if inherited == "ignored" else None)
    run = _wait_for_status(tmp_path, "running")
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    assert "resume" in err
    assert json.loads((run / "meta.json").read_text())["status"] == "interrupted"


def test_resume_of_a_finished_run_changes_nothing(cli, tmp_path):
    cli("run", "test_walk", "--set", "steps=3", "--out", "o")
    (run,) = run_dirs(tmp_path / "o")
    before = (run / "metrics.jsonl").read_text()
    res = cli("resume", str(run))
    assert res.returncode == 0 and "nothing to resume" in res.stdout
    assert (run / "metrics.jsonl").read_text() == before


def test_resume_of_a_non_run_is_bad_input(cli, tmp_path):
    res = cli("resume", str(REPO / "docs"))
    assert res.returncode == 2 and "not a robosphere run directory" in res.stderr
