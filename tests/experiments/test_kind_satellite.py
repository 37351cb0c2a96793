"""The ``satellite`` kind: its schema's checks, the config mapped onto the library's plain
parameters, and the records and summary of a run."""

from typing import get_args

import pytest
from pydantic import ValidationError

from agents.skills import POSE_METHODS, ApproachPlan, fly_approach
from experiments.kinds.satellite import SatelliteConfig, plan_from_config, run
from experiments.runlog import SeedLog


def test_the_default_config_is_the_library_default_plan():
    assert plan_from_config(SatelliteConfig()) == ApproachPlan()
    assert get_args(SatelliteConfig.model_fields["methods"].annotation)[0].__args__ == POSE_METHODS


def test_a_run_records_every_step_of_each_method_and_returns_their_summaries():
    cfg = SatelliteConfig(methods=["ground_truth", "solvepnp_known_correspondences"],
                          mission={"dt": 2.0, "max_time_s": 20.0})
    log = SeedLog(None, 3)
    out = run(cfg, 3, log)
    for method in cfg.methods:
        expected = []
        summary = fly_approach(plan_from_config(cfg), method, 3, on_step=expected.append)
        got = [r for r in log.records if r["method"] == method]
        strip = lambda recs: [{k: v for k, v in r.items() if k not in ("wall_s", "seed")} for r in recs]  # noqa: E731
        assert strip(got) == strip(expected) and len(got) == 10
        assert all(r["seed"] == 3 for r in got)
        assert {k: v for k, v in out[method].items() if k != "wall_s"} == \
            {k: v for k, v in summary.items() if k != "wall_s"}


@pytest.mark.parametrize("patch", [
    {"mission": {"capture_range": 1.0}},  # inside the keep-out sphere
    {"target": {"inertia": [1.0, -2.0, 3.0]}},
    {"camera": {"sun": [0.0, 0.0, 0.0]}},
    {"chaser": {"start": [1.0, 2.0]}},
    {"budget": 50},
])
def test_bad_satellite_configs_rejected(patch):
    with pytest.raises(ValidationError):
        SatelliteConfig(**patch)


@pytest.mark.parametrize("patch, key", [
    ({"mission": {"attitude_tolerance_deg": 0.0}}, "mission.attitude_tolerance_deg"),
    ({"mission": {"attitude_tolerance_deg": 120.0}}, "mission.attitude_tolerance_deg"),
    ({"mission": {"guidance": "vision"}}, "mission.guidance"),
    ({"mission": {"align_rate_deg_s": -1.0}}, "mission.align_rate_deg_s"),
    ({"chaser": {"slew_rate_deg_s": 0.0}}, "chaser.slew_rate_deg_s"),
    ({"chaser": {"dock_bandwidth": 2.0}}, "chaser.dock_bandwidth"),
    ({"camera": {"near_focal_px": -300.0}}, "camera.near_focal_px"),
    ({"camera": {"near_range_m": -1.0}}, "camera.near_range_m"),
    ({"methods": ["ground_truth", "oracle"]}, "methods"),
])
def test_bad_docking_values_rejected_naming_the_key(patch, key):
    with pytest.raises(ValueError, match=key.replace(".", r"\.")):
        SatelliteConfig(**patch)
