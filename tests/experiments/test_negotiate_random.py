"""The `negotiate` kind's `[random]` instance sets: config contract, per-seed draws, aggregate."""

import json
import tomllib
from pathlib import Path

import pytest

from experiments.config import ConfigError, validate
from experiments.kinds.negotiate import (NegotiateConfig, TaskSpec, by_task_type, plan_shares,
                                         starved_robots)
from tests.experiments.helpers import read_records, run_dirs

CONFIGS = Path(__file__).resolve().parents[2] / "experiments" / "configs"
TINY = {"robots": [2, 2], "items": [3, 3], "size": [8.0, 10.0], "speed": [1.0, 2.0],
        "sensor_width": [1.0, 2.0]}


def test_bundled_random_set_has_at_least_50_instances_of_every_type():
    cfg = NegotiateConfig.model_validate(tomllib.loads((CONFIGS / "negotiate_random.toml").read_text()))
    assert cfg.random is not None and cfg.task is None and cfg.robots is None
    assert len(cfg.seeds) >= 50
    types = [cfg.random.task_types[s % len(cfg.random.task_types)] for s in cfg.seeds]
    assert {t: types.count(t) for t in set(types)} == {t: len(cfg.seeds) // 4 for t in
                                                       ("area", "foraging", "target_points", "perimeter")}
    for s in cfg.seeds:
        task, robots = cfg.instance(s)
        assert task.deadline is None and 2 <= len(robots) <= 6
        assert task.type == types[s]


def test_seed_picks_task_type_cyclically_and_draws_the_same_instance_twice():
    cfg = NegotiateConfig(random={"task_types": ["perimeter", "target_points"]})
    assert [cfg.instance(s)[0].type for s in range(4)] == ["perimeter", "target_points"] * 2
    assert cfg.instance(5) == cfg.instance(5)


def test_random_instances_respect_the_enumerate_limit():
    cfg = NegotiateConfig(random={"task_types": ["target_points"], "robots": [6, 6], "items": [9, 9]},
                          enumerate_limit=1000)
    task, robots = cfg.instance(0)
    assert len(robots) ** len(task.points) <= 1000


def test_resolved_random_config_round_trips():
    from experiments.config import to_toml

    cfg = NegotiateConfig(random=TINY, seeds=3)
    again = NegotiateConfig.model_validate(tomllib.loads(to_toml(cfg)))
    assert again == cfg and "task" not in to_toml(cfg).split("[random]")[0]


@pytest.mark.parametrize("extra", [
    {"task": {"type": "area", "polygon": [[0, 0], [1, 0], [0, 1]]}},
    {"robots": [{"name": "a", "position": [0, 0], "speed": 1.0},
                {"name": "b", "position": [1, 1], "speed": 1.0}]},
])
def test_random_and_task_or_robots_are_mutually_exclusive(extra):
    with pytest.raises(ConfigError, match=r"`\[random\]` and `\[task\]`/`\[\[robots\]\]` are mutually exclusive"):
        validate({"kind": "negotiate", "random": {}, **extra}, "t")


@pytest.mark.parametrize("random, key, msg", [
    ({"speed": [3.0, 1.0]}, "random.speed", "ordered"),
    ({"speed": [0.0, 1.0]}, "random.speed", "> 0"),
    ({"sensor_width": [-1.0, 2.0]}, "random.sensor_width", "> 0"),
    ({"size": [30.0]}, "random.size", "low, high"),
    ({"size": [30.0, 10.0]}, "random.size", "ordered"),
    ({"robots": [1, 3]}, "random.robots", ">= 2"),
    ({"robots": [5, 3]}, "random.robots", "ordered"),
    ({"robots": [2, 11]}, "random.robots", "<= 10"),
    ({"items": [0, 3]}, "random.items", ">= 1"),
    ({"items": [4, 3]}, "random.items", "ordered"),
    ({"mass": [2.0, 1.0]}, "random.mass", "ordered"),
    ({"mass": [0.0, 1.0]}, "random.mass", "> 0"),
    ({"far_fraction": 1.5}, "random.far_fraction", "less than or equal"),
    ({"horizon": 0.0}, "random.horizon", "greater than 0"),
    ({"task_types": []}, "random.task_types", "at least 1"),
    ({"task_types": ["area", "area"]}, "random.task_types", "distinct"),
    ({"task_types": ["volcano"]}, "random.task_types[0]", "area"),
    ({"colour": "red"}, "random.colour", "allowed keys"),
])
def test_bad_random_tables_rejected_naming_the_key(random, key, msg):
    with pytest.raises(ConfigError) as exc:
        validate({"kind": "negotiate", "random": random}, "t")
    assert repr(key) in str(exc.value) and msg in str(exc.value)


def test_bad_random_range_on_the_cli_exits_2_naming_the_key(cli, tmp_path):
    p = tmp_path / "cfg.toml"
    p.write_text('kind = "negotiate"\n[random]\nspeed = [3.0, 0.5]\n')
    res = cli("run", str(p), "--out", "out")
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "'random.speed'" in res.stderr and "ordered" in res.stderr
    assert run_dirs(tmp_path / "out") == []


def test_horizon_reaches_every_task_as_its_public_horizon():
    poly = [[0, 0], [10, 0], [10, 10], [0, 10]]
    assert TaskSpec(type="area", polygon=poly, horizon=900.0).build().horizon_s == 900.0
    assert TaskSpec(type="area", polygon=poly).build().horizon_s == 1800.0
    cfg = NegotiateConfig(random={"task_types": ["area", "foraging"], "horizon": 600.0})
    assert cfg.instance(0)[0].build().horizon_s == 600.0
    assert cfg.instance(1)[0].build().horizon_s == 600.0


def test_by_task_type_medians_percentiles_worst_and_starved_counts():
    per_seed = {
        0: {"task_type": "area", "agreed": True, "makespan_ratio": 1.0, "starved": [], "rounds": 4,
            "messages": 10, "wall_negotiation_s": 0.1},
        1: {"task_type": "area", "agreed": True, "makespan_ratio": 3.0, "starved": ["r1"], "rounds": 6,
            "messages": 20, "wall_negotiation_s": 0.3},
        2: {"task_type": "area", "agreed": True, "makespan_ratio": 2.0, "starved": [], "rounds": 8,
            "messages": 30, "wall_negotiation_s": 0.2},
        3: {"task_type": "foraging", "agreed": False, "makespan_ratio": None, "starved": None,
            "rounds": 300, "messages": 900, "wall_negotiation_s": 1.0},
    }
    out = by_task_type(per_seed)
    a = out["area"]
    assert (a["n"], a["agreed"], a["starved"], a["seeds"]) == (3, 3, 1, [0, 1, 2])
    assert a["makespan_ratio_median"] == 2.0 and a["makespan_ratio_worst"] == 3.0
    assert a["makespan_ratio_p90"] == pytest.approx(2.8)
    assert a["rounds_median"] == 6 and a["messages_median"] == 20
    f = out["foraging"]
    assert f["agreed"] == 0 and f["makespan_ratio_median"] is None and f["starved"] == 0


def test_plan_shares_of_a_divisible_task_add_up_to_the_whole_and_starved_needs_five_percent():
    from negotiation import centralized_plan

    cfg = NegotiateConfig(random={"task_types": ["area"]})
    spec, team = cfg.instance(4)
    task, robots = spec.build(), [r.build() for r in team]
    shares = plan_shares(task, robots, centralized_plan(task, robots))
    assert sum(shares.values()) == pytest.approx(1.0, rel=1e-6)
    assert starved_robots({"r0": 0.0, "r1": 5.0}, {"r0": 0.05, "r1": 0.95}, 5.0) == ["r0"]
    assert starved_robots({"r0": 0.0, "r1": 5.0}, {"r0": 0.04, "r1": 0.96}, 5.0) == []


def test_a_tiny_random_run_records_its_draws_and_summarises_by_task_type(tmp_path):
    from experiments import runner
    from experiments.registry import get_kind

    cfg = NegotiateConfig(random={**TINY, "task_types": ["area", "foraging"]}, seeds=2,
                          pop_size=6, generations=2, max_rounds=40)
    path = runner.start(get_kind("negotiate"), cfg, "tiny", out_root=tmp_path)
    summary = json.loads((path / "summary.json").read_text())
    assert set(summary["by_task_type"]) == {"area", "foraging"}
    for t, seed in (("area", 0), ("foraging", 1)):
        row = summary["by_task_type"][t]
        assert row["n"] == 1 and row["seeds"] == [seed]
        assert set(row) >= {"makespan_ratio_median", "makespan_ratio_p90", "makespan_ratio_worst", "starved"}
        assert summary["per_seed"][str(seed)]["task_type"] == t
    finals = [r for r in read_records(path) if r.get("final")]
    assert [f["task_type"] for f in finals] == ["area", "foraging"]
    for f in finals:
        task, robots = cfg.instance(f["seed"])
        assert f["task"] == task.model_dump(mode="json", exclude_none=True)
        assert f["robots"] == [r.model_dump(mode="json", exclude_none=True) for r in robots]
    assert (path / "plots" / f"negotiate_partition_{path.name}.png").exists()
