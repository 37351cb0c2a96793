"""The ``ecosystem`` experiment kind through the runner: contract fields, bad input, and
resume after SIGKILL continuing the same trajectory as an uninterrupted run."""

import json
import signal
import subprocess
import sys
import time
import tomllib

import pytest

from experiments.config import ConfigError, validate
from experiments.runner import resume, start
from experiments.runlog import SeedLog
from tests.experiments.helpers import cli_env, read_records, run_dirs, strip_wall

TINY_TOML = """# tiny ecosystem for the tests
kind = "ecosystem"
seeds = [0]
ticks = {ticks}
record_every = 20
checkpoint_every = 60
initial_population = 3
max_modules = 4
max_depth = 2
max_age = 4.0

[arena]
size = 2.0
obstacles = 1

[sources]
count = 2

[school]
generations = 1
offspring = 2
seconds = 0.3

[viability]
seconds = 0.4

[mating]
min_age = 0.5
min_energy = 10.0
cooldown = 1.0
range = 2.5
choosiness = 0.0

[faults]
rate = 1.0
window = 0.5
generations = 1

[bank]
head = 5
joint = 12
brick = 6
"""

PERIODIC = {"tick", "population", "births", "deaths", "miscarriages", "bank_modules",
            "world_modules", "mean_energy", "mean_speed", "diversity"}
SUMMARY = {"ticks", "births", "deaths", "miscarriages", "final_population", "repairs"}


def _cfg(**over):
    data = tomllib.loads(TINY_TOML.format(ticks=120))
    data.update(over)
    return validate(data, "test")


def test_records_and_summary_carry_the_contract_fields():
    kind, cfg = _cfg()
    log = SeedLog(None, 0)
    summary = kind.run(cfg, 0, log)
    assert SUMMARY <= set(summary) and summary["ticks"] == 120
    periodic = [r for r in log.records if "event" not in r]
    assert all(PERIODIC <= set(r) for r in periodic)
    assert [r["tick"] for r in periodic] == list(range(0, 121, 20))
    events = [r for r in log.records if "event" in r]
    assert {"birth", "death", "school"} <= {e["event"] for e in events}
    for e in events:
        if e["event"] in ("birth", "death", "fault", "repair"):
            assert isinstance(e["id"], int)
        if e["event"] == "mating":
            assert len(e["ids"]) == 2
    last = periodic[-1]
    assert last["bank_modules"] + last["world_modules"] == 5 + 12 + 6
    assert summary["births"] == last["births"] and summary["deaths"] == last["deaths"]


def test_bad_config_values_are_refused_with_the_reason():
    with pytest.raises(ConfigError, match="heads"):
        _cfg(initial_population=9)
    with pytest.raises(ConfigError, match="inheritance"):
        _cfg(mating={"inheritance": "magic"})
    with pytest.raises(ConfigError, match="ticks"):
        _cfg(ticks=0)


def _reference(tmp_path, text: str):
    """Write ``text`` to ``tmp_path/eco.toml`` and run it uninterrupted into ``tmp_path/ref``."""
    (tmp_path / "eco.toml").write_text(text)
    kind, cfg = validate(tomllib.loads(text), "eco.toml")
    return start(kind, cfg, "eco", run_path=tmp_path / "ref")


def _kill_when(tmp_path, ready, what: str):
    """Run ``eco.toml`` in ``tmp_path`` through the CLI in a subprocess, SIGKILL it as soon as
    ``ready(run_dir)`` holds (within 240 s), and return the killed run's directory."""
    proc = subprocess.Popen([sys.executable, "-m", "experiments.cli", "run", "eco.toml",
                             "--out", "o"], cwd=tmp_path, env=cli_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 240
    run = None
    while time.time() < deadline and proc.poll() is None:
        dirs = run_dirs(tmp_path / "o")
        if dirs and ready(dirs[0]):
            run = dirs[0]
            break
        time.sleep(0.01)
    assert run is not None, f"no {what} was written before the run ended"
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    return run


def _summary(run) -> dict:
    """A run's summary.json without its wall-clock fields."""
    return {k: v for k, v in json.loads((run / "summary.json").read_text()).items() if "wall" not in k}


def test_resume_after_kill_continues_the_uninterrupted_trajectory(tmp_path):
    ref_dir = _reference(tmp_path, TINY_TOML.format(ticks=240))

    run = _kill_when(tmp_path, lambda d: (d / "checkpoints" / "0" / "state.json").exists(), "checkpoint")
    n_before = len(read_records(run))

    _, seeds = resume(run)
    assert seeds == [0]
    got, want = strip_wall(read_records(run)), strip_wall(read_records(ref_dir))
    assert len(want) > n_before          # the resumed part is not empty
    assert got == want
    assert _summary(run) == _summary(ref_dir)


def test_control_arm_resumed_mid_way_continues_the_uninterrupted_trajectory(tmp_path):
    ref_dir = _reference(tmp_path, TINY_TOML.format(ticks=180).replace('seeds = [0]', 'seeds = [0]\ncontrol = true'))
    want = strip_wall(read_records(ref_dir))
    assert {r.get("arm") for r in want} == {"evolution", "control"}

    def control_checkpoint(d):
        try:
            return json.loads((d / "checkpoints" / "0" / "state.json").read_text())["state"]["_arm"] == "control"
        except (OSError, ValueError, KeyError):
            return False
    run = _kill_when(tmp_path, control_checkpoint, "control-arm checkpoint")
    resume(run)
    assert strip_wall(read_records(run)) == want
    assert _summary(run) == _summary(ref_dir)


def test_control_arm_runs_at_the_evolution_arms_birth_rate():
    kind, cfg = _cfg(control=True, ticks=150)
    log = SeedLog(None, 0)
    summary = kind.run(cfg, 0, log)
    births = [r for r in log.records if r.get("event") == "birth" and r["parents"]]
    evo = [b for b in births if b["arm"] == "evolution"]
    assert summary["births"] == len(evo) > 0
    sim_s = 150 / 30
    assert summary["control_birth_rate"] == pytest.approx(len(evo) / sim_s)
    matings = [r for r in log.records if r.get("event") == "mating" and r["arm"] == "control"]
    assert matings and all(m["random"] for m in matings)
    # the control's deaths are of age or recycling, never of hunger
    assert all(r["cause"] in ("age", "culled") for r in log.records
               if r.get("event") == "death" and r["arm"] == "control")
    assert {"newborn_speed_gain", "control_newborn_speed_gain", "sim_s"} <= set(summary)
    assert all("newborn_speed" in b for b in births)
    arenas = [r for r in log.records if r.get("event") == "arena"]
    assert [a["arm"] for a in arenas] == ["evolution", "control"]
    assert 0 < arenas[0]["feeding_fraction"] <= 1


def test_newborn_speed_gain_by_hand():
    from experiments.kinds.ecosystem import speed_gain
    births = [(0.0, 1.0), (10.0, 2.0), (50.0, 9.0), (90.0, 3.0), (95.0, 5.0)]
    # first quarter (t < 25): mean 1.5; last quarter (t >= 75): mean 4.0
    assert speed_gain(births, 100.0) == pytest.approx(4.0 / 1.5)
    assert speed_gain(births[:3], 100.0) is None          # nothing in the last quarter
    assert speed_gain([(0.0, 0.0), (80.0, 1.0)], 100.0) is None


def test_aggregate_intervals_by_hand():
    from experiments.kinds.ecosystem import aggregate
    kind, cfg = _cfg(control=True)
    per_seed = {0: {"newborn_speed_gain": 1.2, "control_newborn_speed_gain": 1.0},
                1: {"newborn_speed_gain": 1.4, "control_newborn_speed_gain": 1.1},
                2: {"newborn_speed_gain": 1.4, "control_newborn_speed_gain": 1.0}}
    out = aggregate(cfg, per_seed)
    # differences 0.2, 0.3, 0.4: mean 0.3, sd 0.1, t(0.975, 2) = 4.3027
    half = 4.3027 * 0.1 / 3 ** 0.5
    assert out["gain_difference"]["mean"] == pytest.approx(0.3)
    assert out["gain_difference"]["ci95"] == pytest.approx([0.3 - half, 0.3 + half], abs=1e-4)
    assert out["evolution_beats_control"] is True
    assert out["newborn_speed_gain"]["mean"] == pytest.approx(4.0 / 3)
    per_seed[2]["newborn_speed_gain"] = 0.5               # differences 0.2, 0.3, -0.5
    assert aggregate(cfg, per_seed)["evolution_beats_control"] is None
