"""The ``pose`` experiment kind: all methods side by side, determinism, config checks."""

import numpy as np
import pytest
from pydantic import ValidationError

from experiments.kinds.pose import PoseConfig, run
from experiments.runlog import SeedLog

SMALL = dict(budget=800, pop_size=40, static=dict(models=["cube"], noise_px=[0.5], missing_rate=[0.0],
                                                   false_positive_rate=[0.0], trials=2),
             tracking=dict(frames=4, frame_budget=400, model="cube"))


def _strip(recs):
    return [{k: v for k, v in r.items() if not k.startswith("wall")} for r in recs]


def test_static_and_tracking_summaries_have_every_method():
    log = SeedLog(None, 0)
    out = run(PoseConfig(**SMALL), 0, log)
    for m in ("evopose", "evopose_eq11", "evopose_alternate", "cma", "solvepnp_known_correspondences"):
        s = out["static"][m]
        assert set(s) >= {"success_rate", "median_rot_err_deg", "median_trans_err_rel", "evaluations", "wall_s"}
        assert 0.0 <= s["success_rate"] <= 1.0
    # the known-correspondence lower bound is exact up to noise
    assert out["static"]["solvepnp_known_correspondences"]["median_rot_err_deg"] < 2.0
    assert out["static"]["evopose"]["evaluations"] >= 800 - 2 * 40
    assert 0 < out["static"]["evopose"]["generations"] <= 800 / 40
    for m in ("evopose", "evopose_carry_over", "evopose_no_tracking"):
        assert {"frames_lost", "reacquired", "success_rate"} <= set(out["tracking"][m])
    assert "vs_evopose_no_tracking" in out["tracking_gap"]
    for m in ("evopose", "cma", "solvepnp_known_correspondences", "evopose_no_tracking"):
        assert {"success_rate", "median_rot_err_deg", "median_trans_err_rel", "evaluations",
                "wall_s"} <= set(out[m])                    # the contract's flat view
    assert out["evopose_no_tracking"] == out["tracking"]["evopose_no_tracking"]
    static = [r for r in log.records if r["part"] == "static"]
    assert len(static) == 2 * 5
    assert len([r for r in log.records if r["part"] == "tracking"]) == 3 * 4


def test_same_seed_same_records():
    cfg = PoseConfig(**{**SMALL, "methods": ["evopose", "solvepnp_known_correspondences"],
                        "tracking": dict(frames=3, frame_budget=400, model="cube", methods=["evopose"])})
    a, b = SeedLog(None, 3), SeedLog(None, 3)
    run(cfg, 3, a)
    run(cfg, 3, b)
    assert _strip(a.records) == _strip(b.records)


@pytest.mark.parametrize("patch", [
    {"static": {"missing_rate": [1.5]}},
    {"budget": 50},
    {"static": {"distance": [5.0, 2.0]}},
    {"methods": ["ransac"]},
    {"static": {"colour": 3}},
])
def test_bad_configs_rejected(patch):
    with pytest.raises(ValidationError):
        PoseConfig(**patch)


def test_bundled_pose_and_satellite_configs_validate():
    import tomllib
    from pathlib import Path

    from experiments.kinds.satellite import SatelliteConfig

    root = Path(__file__).resolve().parents[2] / "experiments" / "configs"
    files = sorted(root.glob("pose*.toml")) + sorted(root.glob("satellite*.toml"))
    assert any(f.name == "pose.toml" for f in files) and any(f.name == "satellite.toml" for f in files)
    for f in files:
        text = f.read_text()
        assert text.startswith("# "), f"{f.name} needs a one-line description comment"
        data = tomllib.loads(text)
        schema = PoseConfig if data["kind"] == "pose" else SatelliteConfig
        schema(**data)
