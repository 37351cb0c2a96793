"""The `mission` experiment kind: config validation, summary contract, determinism, bundled configs."""

import tomllib
from pathlib import Path

import pytest
from pydantic import ValidationError

from experiments.kinds.mission import MissionConfig, build_setup, run
from experiments.runlog import SeedLog

CONFIGS = Path(__file__).resolve().parents[3] / "experiments" / "configs"

SMALL = {
    "mission": "cooperative_mapping", "max_time_s": 200.0,
    "map": {"width": 12.0, "height": 10.0, "obstacles": [[[5, 4], [7, 4], [7, 6], [5, 6]]]},
    "robots": [{"name": "s", "type": "scout", "position": [1.5, 1.5]},
               {"name": "u", "type": "ugv", "position": [10.5, 1.5]},
               {"name": "h", "type": "hauler", "position": [6.0, 8.5], "sensor_width": 1.6}],
}


def _strip_wall(x):
    if isinstance(x, dict):
        return {k: _strip_wall(v) for k, v in x.items() if not k.startswith("wall")}
    if isinstance(x, list):
        return [_strip_wall(v) for v in x]
    return x


def test_summary_carries_the_contract_and_is_deterministic():
    cfg = MissionConfig(**SMALL)
    logs = [SeedLog(None, 0), SeedLog(None, 0)]
    s1, s2 = (run(cfg, 0, lg) for lg in logs)
    assert set(s1["completion_s"]) == {"negotiation", "equal_split", "auction", "cbba", "centralized"}
    assert all(v is not None and v > 0 for v in s1["completion_s"].values())
    best = min(s1["completion_s"][m] for m in ("equal_split", "auction", "cbba", "centralized"))
    assert s1["ratio_vs_best_baseline"] == pytest.approx(s1["completion_s"]["negotiation"] / best)
    assert set(s1["distance_m"]) == set(s1["energy_j"]) == {"s", "u", "h"}
    assert _strip_wall(s1) == _strip_wall(s2)
    assert _strip_wall(logs[0].records) == _strip_wall(logs[1].records)
    kinds = {r["type"] for r in logs[0].records}
    assert kinds == {"map", "sample", "event"}
    cov = [r["coverage"] for r in logs[0].records if r["type"] == "sample" and r["method"] == "negotiation"]
    assert cov == sorted(cov) and cov[-1] >= 0.95


@pytest.mark.parametrize("bad, match", [
    ({"robots": [{"name": "a", "type": "tank", "position": [1, 1]}]}, "type"),
    ({"failure": {"robot": "nobody", "at_s": 3.0}}, "failure.robot"),
    ({"robots": [{"name": "a", "type": "ugv", "position": [40, 1]}]}, "off the"),
    ({"mission": "search_and_rescue"}, "victims"),
    ({"mission": "cooperative_transport"}, "objects"),
    ({"map": {"width": 12.0, "height": 10.0, "objects": [[1.0, 2.0]]}}, "mass"),
    ({"map": {"width": 12.0, "height": 10.0, "colour": "red"}}, "colour"),
    ({"methods": ["negotiation", "negotiation"]}, "repeats"),
    ({"map": {"width": 12.0, "height": 10.0, "obstacles": [[[1, 1], [2, 2]]]}}, ">= 3 finite"),
    ({"map": {"width": 12.0, "height": 10.0, "obstacles": [[[1, 1], [3, 1], [2, float("nan")]]]}},
     "finite number"),  # config numbers are finite: the schema refuses NaN before the kind
    ({"map": {"width": 12.0, "height": 10.0, "obstacles": [[[0, 0], [2, 2], [2, 0], [0, 2]]]}},
     "simple polygon"),
    ({"map": {"width": 12.0, "height": 10.0, "victims": [[500.0, 500.0]]}}, "outside the"),
])
def test_bad_configs_are_rejected(bad, match):
    with pytest.raises(ValidationError, match=match):
        MissionConfig(**{**SMALL, **bad})


def test_robot_start_inside_an_obstacle_is_rejected():
    cfg = MissionConfig(**{**SMALL, "robots": [{"name": "a", "type": "ugv", "position": [6.0, 5.0]}]})
    with pytest.raises(ValueError, match="inside an obstacle"):
        build_setup(cfg, 0)


@pytest.mark.parametrize("name, mission", [("mission", "cooperative_mapping"),
                                           ("search_and_rescue", "search_and_rescue"),
                                           ("cooperative_mapping", "cooperative_mapping"),
                                           ("cooperative_transport", "cooperative_transport")])
def test_bundled_configs_validate_with_three_robot_types(name, mission):
    text = (CONFIGS / f"{name}.toml").read_text()
    assert text.startswith("# ")
    cfg = MissionConfig(**tomllib.loads(text))
    assert cfg.mission == mission
    assert len(cfg.robots) >= 3 and len({r.type for r in cfg.robots}) >= 3
    setup = build_setup(cfg, 0)
    assert len(setup.robots) == len(cfg.robots)
    # the whole team starts within radio reach of each other (nobody is left out of the split)
    import numpy as np
    from envs.task_world import comm_components

    pos = np.array([r.position for r in setup.robots])
    groups = comm_components(pos, np.array([r.comm_range for r in setup.robots]), np.ones(len(pos), bool))
    assert len(set(groups.tolist())) == 1


def test_gif_option_writes_one_animation_per_method(tmp_path):
    from PIL import Image

    cfg = MissionConfig(**{**SMALL, "methods": ["equal_split"], "gif": True, "gif_every_s": 5.0,
                           "max_time_s": 30.0})
    summary = run(cfg, 0, SeedLog(tmp_path, 0))
    path = tmp_path / "plots" / "equal_split_seed0.gif"
    with Image.open(path) as im:
        # one frame at t = 0 and one every 5 s until the end (30 s limit or completion)
        t_end = summary["final"]["equal_split"]["time_s"]
        assert im.n_frames == 1 + int(t_end // 5.0 + 1e-9)


def test_drawn_victims_avoid_the_configured_obstacles():
    cfg = MissionConfig(**{**SMALL, "mission": "search_and_rescue",
                           "map": {**SMALL["map"], "obstacles": [[[2, 2], [10, 2], [10, 8], [2, 8]]], "n_victims": 30}})
    for seed in range(3):
        setup = build_setup(cfg, seed)
        assert len(setup.spec.victims) == 30 and len(setup.spec.obstacles) == 1
        assert not setup.spec.in_obstacle(setup.spec.victims, 0.99).any()
