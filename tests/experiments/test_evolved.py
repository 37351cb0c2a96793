"""Evolved robots from genome files and run directories (experiments.evolved), and the CLI's
errors for a run or an individual that is missing."""

import json
import tomllib
from pathlib import Path

import pytest

from agents.skill_registry import MissingRunError
from ecosystem import walker_capabilities
from experiments.cli import main
from experiments.evolved import evolved_capabilities
from experiments.kinds.team_mission import DATA

WALKER = DATA / "team_mission_walker.json"
CONFIG = Path(__file__).resolve().parents[2] / "experiments" / "configs" / "team_mission.toml"


def test_evolved_record_from_a_genome_file_is_the_walkers_measured_record(walker):
    cap = evolved_capabilities("w", (0, 0), genome=WALKER, terrain=("flat",))
    ref = walker_capabilities("w", (0, 0), walker, terrain=("flat",))
    assert (cap.speed, cap.power, cap.terrain, cap.rough_speed) == (ref.speed, ref.power, ref.terrain, ref.rough_speed)
    origin = dict(cap.origin)
    assert list(origin)[:2] == ["genome", "hash"]
    assert origin["genome"] == WALKER.name and origin["hash"] == walker.hash()
    assert cap.origin[2:] == ref.origin


def test_a_missing_or_invalid_genome_file_is_named(tmp_path):
    with pytest.raises(MissingRunError, match="genome file .*no-such.json.* does not exist"):
        evolved_capabilities("w", (0, 0), genome=tmp_path / "no-such.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    with pytest.raises(ValueError, match="bad.json.* is not a valid genome"):
        evolved_capabilities("w", (0, 0), genome=bad)
    with pytest.raises(ValueError, match="exactly one of run"):
        evolved_capabilities("w", (0, 0))


# --- a from_run that is missing, or lacks the individual: exit status 2, naming it ---------------
def _config_with_walker_run(tmp_path, evolved: str) -> str:
    text = CONFIG.read_text().replace('evolved = {genome = "team_mission_walker.json"}', evolved)
    assert evolved in text
    tomllib.loads(text)
    p = tmp_path / "tm.toml"
    p.write_text(text)
    return str(p)


def _loco_run(tmp_path, genome):
    d = tmp_path / "loco"
    d.mkdir()
    (d / "config.toml").write_text('kind = "locomotion"\nseeds = [0]\n')
    (d / "metrics.jsonl").write_text(json.dumps({"seed": 0, "method": "coevolution", "final": True, "best_speed": 0.2,
                                                 "best_genome": genome.to_json(indent=None)}) + "\n")
    return d


def test_cli_exits_2_naming_a_missing_run_directory(tmp_path, capsys):
    missing = tmp_path / "no-such-run"
    cfg = _config_with_walker_run(tmp_path, f'evolved = {{run = "{missing}", individual = "best"}}')
    rc = main(["run", cfg, "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2 and "Traceback" not in err
    assert str(missing) in err and "does not exist" in err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_cli_exits_2_naming_a_missing_individual(tmp_path, capsys, walker):
    run = _loco_run(tmp_path, walker)
    cfg = _config_with_walker_run(tmp_path, f'evolved = {{run = "{run}", individual = "ghost"}}')
    rc = main(["run", cfg, "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2 and "Traceback" not in err
    assert "'ghost'" in err and str(run) in err
