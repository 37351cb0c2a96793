"""An evolved walker's gait measured on flat and rough ground; evolved robots from run dirs."""

import json
import math
import tomllib
from pathlib import Path

import pytest

from experiments.cli import main
from experiments.evolved import ROUGH, body_reach, evolved_capabilities, measure_gait, rough_terrain_for
from experiments.kinds.team_mission import DATA
from modules.genome import Genome

WALKER = DATA / "team_mission_walker.json"
CONFIG = Path(__file__).resolve().parents[2] / "experiments" / "configs" / "team_mission.toml"


@pytest.fixture(scope="module")
def walker():
    return Genome.from_json(WALKER.read_text())


@pytest.fixture(scope="module")
def gaits(walker):
    return (measure_gait(walker, 3.0), measure_gait(walker, 3.0, terrain="rough", rough_seeds=(0, 1, 2)))


def test_the_committed_walker_walks_on_flat_and_on_rough_ground(gaits):
    flat, rough = gaits
    assert flat["terrain"] == "flat" and rough["terrain"] == "rough"
    assert flat["speed"] > 0.05 and rough["speed"] > 0.0
    assert math.isfinite(rough["energy_per_m"]) and rough["energy_per_m"] > 0
    assert rough["speed"] == pytest.approx(sum(rough["per_seed_speed"]) / 3)      # equal windows: pooled = mean
    assert rough["energy_per_m"] == pytest.approx(rough["energy_j"] / rough["distance_m"])
    assert rough["speed"] != flat["speed"]                                         # the ground matters


def test_rough_rollout_is_deterministic_and_depends_on_the_terrain_seed(walker, gaits):
    again = measure_gait(walker, 3.0, terrain="rough", rough_seeds=(1,))
    assert again["speed"] == gaits[1]["per_seed_speed"][1]
    assert len(set(gaits[1]["per_seed_speed"])) == 3


def test_rough_rollout_starts_on_a_pad_that_holds_the_body(walker):
    spec = rough_terrain_for(walker, 2)
    assert spec.seed == 2 and spec.rms_m == ROUGH.rms_m
    assert spec.pad_radius_m >= body_reach(walker) + 0.05 > 0.1


def test_bad_terrain_arguments_are_refused(walker):
    with pytest.raises(ValueError, match="terrain must be 'flat' or 'rough'"):
        measure_gait(walker, 1.0, terrain="ice")
    with pytest.raises(ValueError, match="terrain='rough'"):
        measure_gait(walker, 1.0, rough=ROUGH)


def test_evolved_record_carries_measured_flat_and_rough_figures(walker, gaits):
    flat, rough = gaits
    cap = evolved_capabilities("w", (0, 0), genome=WALKER)
    loc = cap.locomotion
    assert loc.speed == pytest.approx(flat["speed"]) and loc.energy_per_m == pytest.approx(flat["energy_per_m"])
    assert loc.rough_speed == pytest.approx(rough["speed"])
    assert loc.rough_energy_per_m == pytest.approx(rough["energy_per_m"])
    assert cap.to_robot().rough_speed == pytest.approx(rough["speed"])
    assert dict(cap.origin)["rough_terrain_seeds"] == "0,1,2"
    only_flat = evolved_capabilities("w", (0, 0), genome=WALKER, terrain=("flat",))
    assert only_flat.locomotion.rough_speed is None and not only_flat.locomotion.can_cross_rough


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
