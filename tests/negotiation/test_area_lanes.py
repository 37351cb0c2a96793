"""AreaTask(lanes=True): parts state their extent across the coverage lanes."""

import math

import numpy as np
import pytest

from agents import Robot, evaluate_part
from negotiation import AreaTask

RECT = [[0, 0], [40, 0], [40, 20], [0, 20]]
OFFERS = np.array([[0.0, 0.25, 0.75, 0.0, 1.0],           # seat 0: x in [0, 10] -> 10 m across its lanes
                   [np.pi / 2, 0.25, 0.75, 0.0, 1.0],     # seat 0: y in [0, 5]  ->  5 m
                   [0.0, 0.0, 1.0, 0.2, 0.8]])            # seat 0 empty


def test_plain_task_states_no_lane_extent():
    t = AreaTask(RECT, n_samples=2000)
    assert t.lanes is False
    assert t.part_stats(OFFERS, 2, 0, (0.0, 0.0)).lane_extent_m is None
    assert "lanes" not in t.to_json()


def test_lanes_task_states_the_lane_extent_and_nothing_else_changes():
    plain = AreaTask(RECT, n_samples=2000)
    lanes = AreaTask(RECT, n_samples=2000, lanes=True)
    for i in range(2):
        a = plain.part_stats(OFFERS, 2, i, (5.0, 5.0))
        b = lanes.part_stats(OFFERS, 2, i, (5.0, 5.0))
        np.testing.assert_array_equal(b.lane_extent_m, lanes.lane_extent(OFFERS, 2, i))
        for f in ("dim", "reward", "travel_m", "path_m", "sweep_m2"):
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    np.testing.assert_allclose(lanes.part_stats(OFFERS, 2, 0, (0.0, 0.0)).lane_extent_m, [10.0, 5.0, 0.0],
                               atol=1e-9)
    assert lanes.to_json()["lanes"] is True


def test_lanes_task_prices_lanes_and_turns():
    # seat 0 of offer 0: 10 m x 20 m (200 m²), lanes along y; w = 2 m, overlap 0.9 ->
    # ceil((10 - 2) / 1.8) + 1 = 6 lanes of 20 m = 120 m, links 8 m, 5 lane changes x π / 1 rad/s
    r = Robot("r", (0.0, 0.0), speed=1.0, sensor_width=2.0, lane_overlap=0.9, turn_rate=1.0)
    t = AreaTask(RECT, n_samples=2000, lanes=True)
    st = t.part_stats(OFFERS[:1], 2, 0, r.position)
    ev = evaluate_part(r, st)
    assert ev.time_s[0] == pytest.approx(st.travel_m[0] + 120.0 + 8.0 + 5 * math.pi)
    plain = evaluate_part(r, AreaTask(RECT, n_samples=2000).part_stats(OFFERS[:1], 2, 0, r.position))
    assert plain.time_s[0] == pytest.approx(st.travel_m[0] + 100.0)


def test_cut_offsets_are_recomputed_for_a_new_population():
    t = AreaTask(RECT, n_samples=400, lanes=True)
    a = t.cut_offsets(OFFERS[:1], 2).copy()
    b = t.cut_offsets(OFFERS[1:2], 2)
    assert a[0, 0] == pytest.approx(10.0) and b[0, 0] == pytest.approx(5.0)
    assert not t.cut_offsets(OFFERS, 2).flags.writeable


def test_bad_lanes_flag_rejected():
    with pytest.raises(ValueError, match="lanes must be true or false"):
        AreaTask(RECT, lanes="yes")
