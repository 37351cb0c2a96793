"""An evolved walker's gait measured on flat and rough ground (modules.gait)."""

import math

import pytest

from modules import ROUGH, body_reach, measure_gait, rough_terrain_for, simulate


def test_the_committed_walker_walks_on_flat_and_on_rough_ground(walker_gaits):
    flat, rough = walker_gaits
    assert flat["terrain"] == "flat" and rough["terrain"] == "rough"
    assert flat["speed"] > 0.05 and rough["speed"] > 0.0
    assert math.isfinite(rough["energy_per_m"]) and rough["energy_per_m"] > 0
    assert rough["speed"] == pytest.approx(sum(rough["per_seed_speed"]) / 3)      # equal windows: pooled = mean
    assert rough["energy_per_m"] == pytest.approx(rough["energy_j"] / rough["distance_m"])
    assert rough["speed"] != flat["speed"]                                         # the ground matters


def test_flat_speed_is_the_simulators_figure_and_energy_is_spent(walker, walker_gaits):
    flat = walker_gaits[0]
    ref = simulate([walker], 3.0, control_hz=60.0, settle=0.5)[0].speed
    assert flat["speed"] == pytest.approx(ref, rel=1e-12)
    assert flat["energy_j"] > 0
    assert flat["energy_per_m"] == pytest.approx(flat["energy_j"] / flat["distance_m"])


def test_rough_rollout_is_deterministic_and_depends_on_the_terrain_seed(walker, walker_gaits):
    again = measure_gait(walker, 3.0, terrain="rough", rough_seeds=(1,))
    assert again["speed"] == walker_gaits[1]["per_seed_speed"][1]
    assert len(set(walker_gaits[1]["per_seed_speed"])) == 3


def test_rough_rollout_starts_on_a_pad_that_holds_the_body(walker):
    spec = rough_terrain_for(walker, 2)
    assert spec.seed == 2 and spec.rms_m == ROUGH.rms_m
    assert spec.pad_radius_m >= body_reach(walker) + 0.05 > 0.1


def test_bad_terrain_arguments_are_refused(walker):
    with pytest.raises(ValueError, match="terrain must be 'flat' or 'rough'"):
        measure_gait(walker, 1.0, terrain="ice")
    with pytest.raises(ValueError, match="terrain='rough'"):
        measure_gait(walker, 1.0, rough=ROUGH)
