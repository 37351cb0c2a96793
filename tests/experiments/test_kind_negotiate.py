"""The `negotiate` experiment kind: config contract, summary figures, records, plots."""

import tomllib
from pathlib import Path

import pytest
from pydantic import ValidationError

from experiments.kinds.negotiate import NegotiateConfig, plot, run
from experiments.runlog import RunData, SeedLog

CONFIGS = Path(__file__).resolve().parents[2] / "experiments" / "configs"
KEYS = {"agreed", "rounds", "messages", "wall_s", "allocation", "utilities", "makespan_ratio",
        "cost_ratio", "dims"}


def small(**kw):
    base = dict(pop_size=10, generations=5)
    base.update(kw)
    return NegotiateConfig(**base)


def test_summary_has_the_contract_figures_and_records_per_round():
    log = SeedLog(None, 0)
    out = run(small(), 0, log)
    assert KEYS <= set(out)
    assert out["agreed"] and set(out["dims"]) == {"fast", "slow"}
    assert sum(out["dims"].values()) == pytest.approx(2400.0)
    assert out["makespan_ratio"] >= 1.0
    assert out["cost_ratio"] is None                 # no robot has an operating cost: no cost ratio
    rounds = [r for r in log.records if not r.get("final")]
    assert len(rounds) == out["rounds"] and rounds[-1]["round"] == out["rounds"]
    assert set(rounds[0]["dims"]) == {"fast", "slow"} and set(rounds[0]["utilities"]) == {"fast", "slow"}
    assert log.records[-1]["final"] and len(log.records[-1]["offer"]) == 5


def test_same_seed_same_records_and_figures():
    a, b = SeedLog(None, 1), SeedLog(None, 1)
    oa, ob = run(small(), 1, a), run(small(), 1, b)
    assert a.records == b.records
    strip = lambda d: {k: v for k, v in d.items() if not k.startswith("wall")}
    assert strip(oa) == strip(ob)


def test_bundled_configs_parse_and_name_their_task():
    files = sorted(CONFIGS.glob("negotiate*.toml"))
    types = set()
    for f in files:
        text = f.read_text()
        assert text.startswith("# ")
        cfg = NegotiateConfig.model_validate(tomllib.loads(text))
        if cfg.random is not None:
            continue                       # a random set: its tasks are drawn per seed
        assert cfg.task.deadline is None, f"{f.name}: a bundled deadline would encode the optimum"
        types.add((cfg.task.type, len(cfg.robots)))
    for t in ("area", "foraging", "target_points"):
        assert {(t, 2), (t, 3), (t, 5)} <= types


def test_discrete_bundled_config_runs():
    cfg = NegotiateConfig.model_validate(tomllib.loads((CONFIGS / "negotiate_target_points_2.toml").read_text()))
    out = run(cfg, 0, SeedLog(None, 0))
    assert out["agreed"] and sorted(sum(out["allocation"].values(), [])) == list(range(7))


@pytest.mark.parametrize("task, msg", [
    ({"type": "area"}, "needs `polygon`"),
    ({"type": "foraging", "polygon": [[0, 0], [1, 0], [0, 1]]}, "needs `objects`"),
    ({"type": "area", "polygon": [[0, 0], [1, 0], [0, 1]], "points": [[0, 0]]}, "not"),
    ({"type": "volcano"}, "type"),
    ({"type": "area", "polygon": [[0, 0], [1, 0], [0, 1]], "colour": "red"}, "colour"),
    ({"type": "foraging", "objects": [[0, 0, 1]], "value": 3.0}, "value"),
])
def test_bad_task_tables_rejected(task, msg):
    with pytest.raises(ValidationError, match=msg):
        NegotiateConfig(task=task)


@pytest.mark.parametrize("robots, msg", [
    ([{"name": "a", "position": [0, 0], "speed": 1.0}], "at least 2"),
    ([{"name": "a", "position": [0, 0], "speed": 1.0}, {"name": "a", "position": [1, 1], "speed": 1.0}], "distinct"),
    ([{"name": "a", "position": [0], "speed": 1.0}, {"name": "b", "position": [1, 1], "speed": 1.0}], "position"),
    ([{"name": "a", "position": [0, 0], "speed": 0.0}, {"name": "b", "position": [1, 1], "speed": 1.0}], "speed"),
    ([{"name": "a", "position": [0, 0], "speed": 1.0, "wings": 2},
      {"name": "b", "position": [1, 1], "speed": 1.0}], "wings"),
])
def test_bad_robot_tables_rejected(robots, msg):
    with pytest.raises(ValidationError, match=msg):
        NegotiateConfig(robots=robots)


def test_plots_rounds_and_partition(tmp_path):
    cfg = small()
    log = SeedLog(None, 0)
    summary = run(cfg, 0, log)
    rd = RunData(path=tmp_path / "run", kind="negotiate", config=cfg.model_dump(), meta={},
                 summary=summary, records=log.records)
    paths = plot([rd], tmp_path / "plots")
    names = sorted(p.name for p in paths)
    assert names == ["negotiate_partition_run.png", "negotiate_rounds.png"]
    assert all(p.stat().st_size > 1000 for p in paths)


def test_a_task_or_robot_that_cannot_be_built_is_a_config_error():
    import pytest

    from experiments.config import ConfigError, validate

    base = {"kind": "negotiate",
            "robots": [{"name": "a", "position": [0, 0], "speed": 1.0, "sensor_width": 1.0},
                       {"name": "b", "position": [5, 5], "speed": 1.0, "sensor_width": 1.0}]}
    with pytest.raises(ConfigError, match="task cannot be built"):
        validate({**base, "task": {"type": "area", "polygon": [[0, 0], [10, 10], [20, 20]]}}, "t")
    bad_robot = [base["robots"][0], {**base["robots"][1], "speed": float("inf")}]
    # an infinite speed is refused by the schema itself (config numbers are finite)
    with pytest.raises(ConfigError, match=r"robots\[1\]\.speed.*finite number"):
        validate({**base, "robots": bad_robot}, "t")
