"""A Ray run killed mid-way and resumed gives the same records as an uninterrupted local run.

One test, kept cheap (two seeds of the test-only random walk, about 20 s of which most is
Ray starting twice): the driver and the local Ray it started are killed with SIGKILL once
seed 0 is finished and seed 1 has a checkpoint, so seed 1's records exist only in the partial
file its dead Ray task streamed them to when ``robosphere resume`` runs; the resumed seed
continues from its checkpoint, keeping the records written before the kill.
"""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from tests.experiments.helpers import cli_env, read_records, run_dirs, strip_wall

pytest.importorskip("ray")


def _wait(pred, timeout, what):
    deadline = time.time() + timeout
    while time.time() < deadline:
        if pred():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def _wait_until_unchanged(path, quiet_s, timeout):
    """Wait until ``path`` has not changed for ``quiet_s``: a Ray worker orphaned by the kill
    writes its checkpoint for a moment longer before it notices that its raylet is gone."""
    deadline = time.time() + timeout
    last, since = None, time.time()
    while time.time() < deadline:
        m = path.stat().st_mtime_ns if path.exists() else None
        if m != last:
            last, since = m, time.time()
        elif time.time() - since >= quiet_s:
            return
        time.sleep(0.05)
    raise AssertionError(f"{path} kept changing")


def test_a_killed_ray_run_resumes_to_the_same_records(cli, tmp_path):
    sets = ["--set", "steps=20", "--set", "sleep_s=0.1", "--seeds", "2"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "experiments.cli", "run", "test_walk", *sets, "--backend", "ray",
         "--workers", "1", "--out", "o"], cwd=tmp_path, env=cli_env(), start_new_session=True,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        def mid_way():
            if proc.poll() is not None:
                raise AssertionError(f"the run ended early: {proc.communicate()}")
            dirs = run_dirs(tmp_path / "o")
            return bool(dirs) and (dirs[0] / "seeds" / "0.json").exists() and \
                (dirs[0] / "checkpoints" / "1" / "state.json").exists()
        _wait(mid_way, 120, "seed 0 to finish and seed 1 to checkpoint")
    finally:
        t_kill = time.time()
        os.killpg(proc.pid, signal.SIGKILL)  # the driver and the Ray processes it started
        proc.communicate(timeout=30)
    (run,) = run_dirs(tmp_path / "o")
    _wait_until_unchanged(run / "checkpoints" / "1" / "state.json", 1.0, 60)
    assert json.loads((run / "meta.json").read_text())["status"] == "running"
    assert {r["seed"] for r in read_records(run)} == {0}  # seed 1's are still partial
    partial = [json.loads(x) for x in (run / "partial" / "1.jsonl").read_text().splitlines()
               if x.strip().endswith("}")]
    assert partial and {r["seed"] for r in partial} == {1}

    res = cli("resume", str(run), timeout=180)
    assert res.returncode == 0, res.stderr
    assert json.loads((run / "meta.json").read_text())["status"] == "done"
    assert not list((run / "partial").glob("*.jsonl"))
    before = [r for r in read_records(run) if r["seed"] == 1 and r["wall_t"] < t_kill]
    assert before, "seed 1 restarted from scratch instead of from its checkpoint"
    assert [r["step"] for r in before] == list(range(1, len(before) + 1))

    ref = cli("run", "test_walk", *[s.replace("0.1", "0") for s in sets], "--out", "ref")
    assert ref.returncode == 0, ref.stderr
    (ref_run,) = run_dirs(tmp_path / "ref")
    assert strip_wall(read_records(run)) == strip_wall(read_records(ref_run))
