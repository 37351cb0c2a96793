"""Robots' private capabilities and the utility of a part (agents/robot.py, agents/utility.py)."""

import math

import numpy as np
import pytest

from agents import PartStats, Robot, evaluate_part


def stats(**kw):
    base = dict(dim=np.array([100.0]), reward=np.array([100.0]), travel_m=np.array([10.0]),
                path_m=np.array([0.0]), sweep_m2=np.array([100.0]))
    base.update({k: np.asarray(v) if not isinstance(v, dict) else v for k, v in kw.items()})
    return PartStats(**base)


def test_coverage_time_is_travel_plus_area_over_swath_rate():
    r = Robot("a", (0, 0), speed=2.0, sensor_width=2.5, power=50.0, cost_per_s=0.5)
    ev = evaluate_part(r, stats())
    t = 10.0 / 2.0 + 100.0 / (2.0 * 2.5)          # 5 s travel + 20 s sweeping
    assert ev.time_s[0] == pytest.approx(t)
    assert ev.energy_j[0] == pytest.approx(50.0 * t)
    assert ev.utility[0] == pytest.approx(100.0 - 0.5 * t)
    assert ev.feasible[0]


def test_path_adds_walking_time():
    r = Robot("a", (0, 0), speed=4.0)
    ev = evaluate_part(r, stats(path_m=[40.0], sweep_m2=[0.0]))
    assert ev.time_s[0] == pytest.approx((10 + 40) / 4.0)


def test_battery_deadline_payload_and_skill_are_hard_limits():
    r = Robot("a", (0, 0), speed=1.0, sensor_width=1.0, battery=1000.0, power=10.0, payload=2.0)
    # time = 10 + 100 = 110 s, energy 1100 J > 1000 J
    assert not evaluate_part(r, stats()).feasible[0]
    r2 = Robot("b", (0, 0), speed=1.0, sensor_width=1.0, battery=2000.0, power=10.0, payload=2.0)
    assert evaluate_part(r2, stats()).feasible[0]
    assert not evaluate_part(r2, stats(), deadline_s=100.0).feasible[0]
    assert evaluate_part(r2, stats(), deadline_s=110.0).feasible[0]
    assert not evaluate_part(r2, stats(max_mass=[3.0])).feasible[0]
    need_fly = stats(requires={"fly": np.array([True])})
    assert not evaluate_part(r2, need_fly).feasible[0]
    flyer = Robot("c", (0, 0), speed=1.0, skills=["Fly"])
    assert evaluate_part(flyer, need_fly).feasible[0]


def test_empty_part_costs_nothing_and_is_always_acceptable():
    r = Robot("a", (0, 0), speed=1.0, battery=1.0, power=100.0)
    ev = evaluate_part(r, stats(dim=[0.0], reward=[0.0], travel_m=[50.0], sweep_m2=[0.0],
                                feasible=[False]))
    assert ev.time_s[0] == 0 and ev.utility[0] == 0 and ev.feasible[0]


def test_vectorised_over_candidates():
    r = Robot("a", (0, 0), speed=1.0)
    ev = evaluate_part(r, stats(dim=[1.0, 2.0, 3.0], reward=[1.0, 2.0, 3.0], travel_m=[0, 1, 2],
                                path_m=[0, 0, 0], sweep_m2=[1, 2, 3]))
    np.testing.assert_allclose(ev.time_s, [1, 3, 5])


@pytest.mark.parametrize("kw, msg", [
    (dict(speed=0.0), "speed"), (dict(speed=-1.0), "speed"), (dict(speed=math.nan), "speed"),
    (dict(speed=1.0, sensor_width=0.0), "sensor_width"), (dict(speed=1.0, battery=-5.0), "battery"),
    (dict(speed=1.0, payload=-1.0), "payload"), (dict(speed=1.0, position=(0.0, math.inf)), "position"),
    (dict(speed=1.0, position=(1.0, 2.0, 3.0)), "position"),
])
def test_bad_capabilities_rejected(kw, msg):
    args = dict(name="r", position=(0.0, 0.0))
    args.update(kw)
    with pytest.raises(ValueError, match=msg):
        Robot(**args)


def test_bad_names_and_skills_rejected():
    with pytest.raises(ValueError, match="name"):
        Robot("", (0, 0), speed=1.0)
    with pytest.raises(TypeError, match="skills"):
        Robot("a", (0, 0), speed=1.0, skills="fly")
    with pytest.raises(TypeError, match="number"):
        Robot("a", (0, 0), speed="fast")


def test_rates_and_endurance():
    r = Robot("a", (1, 2), speed=1.5, sensor_width=2.0, battery=3000.0, power=60.0)
    assert r.coverage_rate == 3.0 and r.endurance_s == 50.0
    assert Robot("b", (0, 0), speed=1.0).endurance_s == math.inf


# ------------------------------------------------------------------ coverage lanes
def lane_robot(**kw):
    args = dict(name="l", position=(0.0, 0.0), speed=1.0, sensor_width=1.0, lane_overlap=0.9,
                turn_rate=math.pi / 2)
    args.update(kw)
    return Robot(**args)


def test_lanes_price_a_10_by_4_m_part_by_hand():
    # 10 m x 4 m part, lanes along the 10 m side, extent across them E = 4 m; w = 1 m, o = 0.9:
    #   n_lanes = ceil((4 - 1) / 0.9) + 1 = ceil(3.33) + 1 = 5 (evenly spaced 0.75 m apart)
    #   lanes   = 5 lanes x (40 m² / 4 m = 10 m) / 1 m/s      = 50 s
    #   links   = 4 links x 0.75 m = E - w = 3 m / 1 m/s     =  3 s
    #   turns   = 4 lane changes x π rad / (π/2 rad/s)        =  8 s
    #   travel  = 10 m / 1 m/s                                = 10 s   -> 71 s in all
    ev = evaluate_part(lane_robot(), stats(sweep_m2=[40.0], lane_extent_m=[4.0]))
    assert ev.time_s[0] == pytest.approx(10.0 + 50.0 + 3.0 + 8.0)
    # the plain swath model gives 10 + 40 = 50 s for the same part
    assert evaluate_part(lane_robot(), stats(sweep_m2=[40.0])).time_s[0] == pytest.approx(50.0)


def test_lane_count_matches_the_executor():
    from agents.utility import lane_count
    np.testing.assert_array_equal(lane_count([0.5, 1.0, 1.9, 1.91, 4.0, 10.0], 1.0, 0.9),
                                  [1, 1, 2, 3, 5, 11])


def test_without_lane_extent_the_time_is_the_swath_model():
    s = dict(dim=[0.0, 5.0, 40.0], reward=[0.0, 5.0, 40.0], travel_m=[3.0, 2.0, 1.0],
             path_m=[0.0, 1.0, 2.0], sweep_m2=[0.0, 5.0, 40.0])
    lanes = evaluate_part(lane_robot(speed=2.0, sensor_width=1.5), stats(**s), horizon_s=100.0)
    plain = evaluate_part(Robot("p", (0, 0), speed=2.0, sensor_width=1.5), stats(**s), horizon_s=100.0)
    for f in ("time_s", "energy_j", "utility", "feasible"):
        np.testing.assert_array_equal(getattr(lanes, f), getattr(plain, f))


def test_a_single_lane_part_costs_its_length_and_no_turn():
    # 0.8 m wide strip 20 m long (16 m²) fits in one 1 m swath: one 20 m lane, no link, no turn
    ev = evaluate_part(lane_robot(), stats(sweep_m2=[16.0], travel_m=[0.0], lane_extent_m=[0.8]))
    assert ev.time_s[0] == pytest.approx(20.0)


def test_a_wider_swath_needs_fewer_lanes_and_less_time():
    s = stats(sweep_m2=[200.0], lane_extent_m=[10.0])
    narrow = evaluate_part(lane_robot(sensor_width=1.0), s).time_s[0]   # 11 lanes, 10 turns
    wide = evaluate_part(lane_robot(sensor_width=2.5), s).time_s[0]     # 5 lanes, 4 turns
    assert wide < narrow
    assert wide == pytest.approx(10.0 + 5 * 20.0 + 7.5 + 4 * 2.0)
    assert narrow == pytest.approx(10.0 + 11 * 20.0 + 9.0 + 10 * 2.0)


def test_turns_are_free_at_an_infinite_turn_rate_and_empty_parts_stay_free():
    free_turns = evaluate_part(lane_robot(turn_rate=math.inf), stats(sweep_m2=[40.0], lane_extent_m=[4.0]))
    assert free_turns.time_s[0] == pytest.approx(10.0 + 50.0 + 3.0)
    ev = evaluate_part(lane_robot(), stats(dim=[0.0], reward=[0.0], sweep_m2=[0.0], lane_extent_m=[0.0]))
    assert ev.time_s[0] == 0.0 and ev.feasible[0]


def test_lanes_vectorised_over_candidates():
    ev = evaluate_part(lane_robot(turn_rate=math.inf), stats(
        dim=[40.0, 16.0, 200.0], reward=[40.0, 16.0, 200.0], travel_m=[0.0, 0.0, 0.0],
        path_m=[0.0, 0.0, 0.0], sweep_m2=[40.0, 16.0, 200.0], lane_extent_m=[4.0, 0.8, 10.0]))
    np.testing.assert_allclose(ev.time_s, [53.0, 20.0, 11 * 20.0 + 9.0])


@pytest.mark.parametrize("kw, msg", [
    (dict(turn_rate=0.0), r"'r' turn_rate .*got 0\.0"), (dict(turn_rate=-1.0), "turn_rate"),
    (dict(turn_rate=math.nan), "turn_rate"),
    (dict(lane_overlap=0.0), r"'r' lane_overlap .*\(0, 1\], got 0\.0"), (dict(lane_overlap=1.2), "lane_overlap"),
    (dict(lane_overlap=-0.5), "lane_overlap"), (dict(lane_overlap=math.nan), "lane_overlap"),
])
def test_bad_lane_capabilities_rejected(kw, msg):
    with pytest.raises(ValueError, match=msg):
        Robot("r", (0.0, 0.0), speed=1.0, **kw)
    with pytest.raises(TypeError, match="lane_overlap"):
        Robot("r", (0.0, 0.0), speed=1.0, lane_overlap="tight")


def test_lane_capability_defaults_are_the_plain_model():
    r = Robot("r", (0.0, 0.0), speed=1.0)
    assert r.turn_rate == math.inf and r.lane_overlap == 1.0
