"""The shipped skill figures file: made with today's defaults, from enough trials, with honest
intervals (no kind is run here: the configs are rebuilt and compared, the numbers re-derived)."""

import dataclasses
import json
import re

import pytest
from pydantic import Field
from scipy.stats import binomtest

from agents.skill_registry import BUNDLED_FIGURES, SkillFigure, load_figures_file
from experiments.kinds.binpick import BinPickConfig, Vision
from experiments.kinds.pose import PoseConfig
from experiments.skill_figures import (
    VARIANTS,
    config_json,
    expected_config,
    mean_interval,
    skill_settings,
    stale_fields,
    wilson_interval,
)

DATA = json.loads(BUNDLED_FIGURES.read_text())
REGEN = "python -m experiments.skill_figures (make skill-figures)"
CASES = [pytest.param(v, id=v.key) for v in VARIANTS]


def _entry(v):
    return DATA["skills"][v.skill][v.variant]


@pytest.mark.parametrize("v", CASES)
def test_shipped_figures_were_made_with_todays_defaults(v):
    stored = _entry(v)["source"]["config"]
    now = config_json(expected_config(v, DATA["trials_requested"]))
    stale = stale_fields(stored, now)
    assert not stale, (f"{BUNDLED_FIGURES.name} [{v.key}] was measured with other settings than "
                       f"today's defaults ({'; '.join(stale)}); regenerate it: {REGEN}")


@pytest.mark.parametrize("v", CASES)
def test_shipped_figures_were_made_with_todays_skill_settings(v):
    stored = _entry(v)["source"]["skill_settings"]
    now = skill_settings(v, expected_config(v, DATA["trials_requested"]))
    stale = stale_fields(stored, now)
    assert not stale, (f"{BUNDLED_FIGURES.name} [{v.key}] was measured with other skill defaults "
                       f"than today's ({'; '.join(stale)}); regenerate it: {REGEN}")


def test_a_changed_default_inside_evopose_makes_the_shipped_file_stale(monkeypatch):
    from agents.skills import evopose

    @dataclasses.dataclass(frozen=evopose.EvoPoseConfig.__dataclass_params__.frozen)
    class LaterEvoPose(evopose.EvoPoseConfig):
        tau_end: float = 4.0

    monkeypatch.setattr(evopose, "EvoPoseConfig", LaterEvoPose)
    v = next(v for v in VARIANTS if v.kind == "pose")
    now = skill_settings(v, expected_config(v, DATA["trials_requested"]))
    assert stale_fields(_entry(v)["source"]["skill_settings"], now) == ["tau_end: 6.0 -> 4.0"]


def test_a_changed_evopose_default_makes_the_shipped_file_stale():
    class LaterPose(PoseConfig):
        budget: int = Field(12000, ge=200)

    v = next(v for v in VARIANTS if v.kind == "pose")
    now = config_json(expected_config(v, DATA["trials_requested"], schema=LaterPose))
    assert stale_fields(_entry(v)["source"]["config"], now) == ["budget: 10000 -> 12000"]


def test_a_changed_ppf_default_makes_the_shipped_file_stale():
    class LaterVision(Vision):
        distance_step: float = Field(0.04, gt=0, lt=1)

    class LaterBinPick(BinPickConfig):
        vision: LaterVision = Field(default_factory=LaterVision)

    for v in (v for v in VARIANTS if v.kind == "binpick"):
        now = config_json(expected_config(v, DATA["trials_requested"], schema=LaterBinPick))
        assert stale_fields(_entry(v)["source"]["config"], now) == ["vision.distance_step: 0.05 -> 0.04"]


def test_a_variants_own_override_is_not_reported_as_stale():
    v = next(v for v in VARIANTS if v.variant == "coarse")
    cfg = json.loads(_entry(v)["source"]["config"])
    assert cfg["vision"]["sampling_step"] == 0.12 and cfg["task"]["clutter"] == [8]


@pytest.mark.parametrize("v", CASES)
def test_every_variant_rests_on_at_least_100_trials(v):
    e = _entry(v)
    assert DATA["trials_requested"] >= 100
    assert e["trials"] >= DATA["trials_requested"]
    assert e["successes"] == round(e["success_rate"] * e["trials"])


@pytest.mark.parametrize("v", CASES)
def test_ci95_brackets_the_success_rate_and_is_the_wilson_interval(v):
    e = _entry(v)
    lo, hi = e["ci95"]
    assert lo <= e["success_rate"] <= hi
    ref = binomtest(e["successes"], e["trials"]).proportion_ci(confidence_level=0.95, method="wilson")
    assert (lo, hi) == pytest.approx((ref.low, ref.high), abs=1e-5)


@pytest.mark.parametrize("v", CASES)
def test_times_have_an_interval_and_compute_leaves_out_the_arm_motion(v):
    e = _entry(v)
    tlo, thi = e["time_per_use_s_ci95"]
    assert 0 <= tlo <= e["time_per_use_s"] <= thi
    assert 0 < e["compute_s"] <= e["time_per_use_s"]
    if v.kind == "pose":
        assert e["compute_s"] == e["time_per_use_s"]
    else:
        # a pick's time is its vision compute plus the simulated arm motion
        assert e["compute_s"] + e["motion_s"] == pytest.approx(e["time_per_use_s"], rel=1e-4)


@pytest.mark.parametrize("v", CASES)
def test_every_variant_says_where_and_when_it_was_measured(v):
    src = _entry(v)["source"]
    assert src["kind"] == v.kind
    assert re.fullmatch(r"[0-9a-f]{40}", src["git_commit"])
    assert re.match(r"\d{4}-\d\d-\d\dT", src["date"])
    assert DATA["produced_by"].startswith("python -m experiments.skill_figures")
    assert DATA["machine"] and re.match(r"\d{4}-\d\d-\d\dT", DATA["date"])


def test_readers_get_compute_time_and_interval_from_the_file():
    figs = load_figures_file(BUNDLED_FIGURES)
    for v in VARIANTS:
        f, e = figs[v.skill][v.variant], _entry(v)
        assert f.compute_s == e["compute_s"] and f.ci95 == tuple(e["ci95"])
        assert f.success_rate == e["success_rate"] and f.trials == e["trials"]


@pytest.mark.parametrize("k,n", [(0, 10), (3, 10), (10, 10), (61, 100), (1, 1)])
def test_wilson_interval_matches_scipy(k, n):
    ref = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    assert wilson_interval(k, n) == pytest.approx((ref.low, ref.high), abs=1e-12)


def test_mean_interval_is_mean_plus_minus_196_standard_errors():
    m, lo, hi = mean_interval([1.0, 2.0, 3.0, 4.0])
    se = (5 / 3) ** 0.5 / 2
    assert m == 2.5 and (lo, hi) == pytest.approx((2.5 - 1.959964 * se, 2.5 + 1.959964 * se))


def test_skill_figure_compute_time_defaults_to_the_time_per_use_and_ci_to_none():
    f = SkillFigure("bin_picking", 0.5, 3.0, 10)
    assert f.compute_s == 3.0 and f.ci95 is None
    assert SkillFigure("bin_picking", 0.5, 3.0, 10, compute_s=1.0, ci95=(0.2, 0.8)) == f
    with pytest.raises(ValueError, match="ci95"):
        SkillFigure("bin_picking", 0.5, 3.0, 10, ci95=(0.8, 0.2))
    with pytest.raises(ValueError, match="compute_s"):
        SkillFigure("bin_picking", 0.5, 3.0, 10, compute_s=-1.0)
