"""Time-discounted value over a public horizon, clocked claims, negotiated splits
that track the optimum without any input derived from it."""

import dataclasses
import itertools

import numpy as np
import pytest
import shapely

from agents import Negotiator, NegotiatorConfig, PartStats, Robot, evaluate_part
from agents.utility import discount_factor
from negotiation import AreaTask, ForagingTask, PerimeterTask, centralized_plan, negotiate, plan_ratios

RECT = [[0, 0], [60, 0], [60, 40], [0, 40]]
L_SHAPE = [[0, 0], [60, 0], [60, 25], [30, 25], [30, 40], [0, 40]]
CFG = NegotiatorConfig()                       # the defaults: delta 0.7, small warm-started searches


def test_discount_factor_is_the_mean_of_the_linear_decline_by_direct_integration():
    H = 100.0
    cases = [(0.0, 40.0), (10.0, 60.0), (30.0, 130.0), (120.0, 150.0), (50.0, 50.0), (0.0, 100.0)]
    for a, b in cases:
        t = np.linspace(a, b, 200_001)
        direct = np.mean(np.maximum(0.0, 1.0 - t / H)) if b > a else max(0.0, 1.0 - a / H)
        assert discount_factor(a, b, H) == pytest.approx(direct, abs=1e-5)
    assert discount_factor(5.0, 50.0, None) == 1.0


def test_a_discounted_part_is_worth_its_reward_times_the_decline():
    r = Robot("r", (0, 0), speed=2.0, sensor_width=1.0)               # 2 m²/s
    st = PartStats(dim=np.array([100.0]), reward=np.array([100.0]), travel_m=np.array([20.0]),
                   path_m=np.zeros(1), sweep_m2=np.array([100.0]))
    ev = evaluate_part(r, st, horizon_s=200.0)
    # travel 10 s, sweep 50 s: value accrues over [10, 60] s, mean decline 1 - 35/200
    assert ev.time_s[0] == pytest.approx(60.0)
    assert ev.utility[0] == pytest.approx(100.0 * (1 - 35.0 / 200.0))
    assert evaluate_part(r, st).utility[0] == pytest.approx(100.0)      # no horizon: undiscounted


def claim(robot, task, R=2, seat=0, h=300.0):
    n = Negotiator(robot, task, seat, R, np.random.default_rng(0), CFG)
    x, u, d = n.claim_at(h)
    return n, x, d


def test_a_claim_is_the_part_the_robot_finishes_by_the_clock():
    task = AreaTask(RECT, horizon_s=1800.0)
    r = Robot("r", (0, 0), speed=1.5, sensor_width=2.0)                 # 3 m²/s, at a corner
    n, x, d = claim(r, task, h=300.0)
    t = n._evaluate(x)[3][0]
    assert t == pytest.approx(300.0, rel=1e-3)
    assert d == pytest.approx(3.0 * 300.0, rel=0.02)                    # c · (h − τ), τ ≈ 0


@pytest.mark.parametrize("make", [lambda: AreaTask(L_SHAPE, horizon_s=1800.0),
                                  lambda: PerimeterTask(RECT, horizon_s=1800.0)])
def test_a_faster_robot_never_claims_less_than_its_slower_twin(make):
    task = make()
    rng = np.random.default_rng(4)
    for _ in range(4):
        pos = tuple(rng.uniform(-20, 80, 2))
        slow = Robot("slow", pos, speed=float(rng.uniform(0.5, 1.5)), sensor_width=float(rng.uniform(0.5, 3)))
        fast = dataclasses.replace(slow, speed=slow.speed * 1.5)
        wide = dataclasses.replace(slow, sensor_width=slow.sensor_width * 1.5)
        for h in (120.0, 400.0):
            d_slow = claim(slow, task, h=h)[2]
            assert claim(fast, task, h=h)[2] >= d_slow * (1 - 1e-3)
            if task.type == "area":
                assert claim(wide, task, h=h)[2] >= d_slow * (1 - 1e-3)


def test_a_nearer_twin_never_claims_less():
    task = AreaTask(RECT, horizon_s=1800.0)
    near = Robot("near", (0, 0), speed=1.0, sensor_width=2.0)
    far = dataclasses.replace(near, position=(-150.0, 0.0))             # 150 s more travel
    d_near, d_far = claim(near, task, h=400.0)[2], claim(far, task, h=400.0)[2]
    assert d_far < d_near
    assert d_far == pytest.approx(2.0 * (400.0 - 150.0), rel=0.03)


def test_a_slow_useful_robot_is_not_priced_out():
    # the mission hauler: 0.96 m²/s at 1 value per m² against 1 value per s
    task = AreaTask(RECT, horizon_s=1800.0)
    hauler = Robot("hauler", (30, 20), speed=0.6, sensor_width=1.6)
    assert claim(hauler, task, h=600.0)[2] > 0.9 * 0.96 * 600.0
    priced = dataclasses.replace(hauler, cost_per_s=1.0)
    assert claim(priced, task, h=600.0)[2] == 0.0                     # the old model: nothing pays


def area_split_ratio(task, robots, rng=0):
    res = negotiate(task, robots, rng=rng, config=CFG)
    assert res.agreed
    parts = task.split(res.offer, len(robots))
    assert shapely.union_all(parts).area == pytest.approx(task.total())
    assert all(a.intersection(b).area < 1e-6 for a, b in itertools.combinations(parts, 2))
    return plan_ratios(centralized_plan(task, robots), res.times_s, {})["makespan_ratio"], res


def test_area_negotiation_without_deadline_tracks_the_optimum():
    robots = [Robot("scout", (0, 0), speed=2.0, sensor_width=2.0), Robot("crawler", (60, 40), speed=1.0, sensor_width=2.0),
              Robot("rover", (60, 0), speed=1.5, sensor_width=1.0)]
    ratio, res = area_split_ratio(AreaTask(L_SHAPE, horizon_s=1800.0), robots)
    assert 1.0 <= ratio < 1.05
    # capability shows in the split: dims in the order of the coverage rates
    assert res.dims["scout"] > res.dims["crawler"] > res.dims["rover"]


def test_public_claim_lines_match_the_robots_true_claims():
    robots = [Robot("a", (0, 0), speed=2.0, sensor_width=2.0), Robot("b", (60, 40), speed=1.0, sensor_width=2.0)]
    task = AreaTask(RECT, horizon_s=1800.0)
    ags = [Negotiator(r, task, i, 2, np.random.default_rng(i), CFG) for i, r in enumerate(robots)]
    res = negotiate(task, robots, agents=ags)
    assert res.agreed
    h = 500.0
    est = ags[0].supply(1, h)                     # a's estimate of b, from b's offers only
    true = Negotiator(robots[1], task, 1, 2, np.random.default_rng(9), CFG).claim_at(h)[2]
    assert est == pytest.approx(true, rel=0.03)


def test_foraging_without_deadline_gives_work_by_capability():
    objs = [[5, 5, 200], [50, 35, 150], [55, 5, 300], [10, 30, 120], [30, 10, 90], [45, 30, 60]]
    task = ForagingTask(objs, horizon_s=1800.0)
    robots = [Robot("fast", (0, 0), speed=2.0), Robot("slow", (60, 40), speed=1.0)]
    res = negotiate(task, robots, rng=0, config=CFG)
    assert res.agreed and sum(res.dims.values()) == pytest.approx(sum(o[2] for o in objs))
    ratio = plan_ratios(centralized_plan(task, robots), res.times_s, {})["makespan_ratio"]
    assert ratio < 1.15


def test_a_robot_that_cannot_afford_work_is_refused_it_and_the_rest_is_done_by_others():
    task = AreaTask(RECT, horizon_s=1800.0)
    robots = [Robot("a", (0, 0), speed=2.0, sensor_width=2.0), Robot("b", (60, 40), speed=1.5, sensor_width=2.0),
              Robot("weak", (30, 20), speed=1.0, battery=10.0, power=100.0)]          # 0.1 s of work
    res = negotiate(task, robots, rng=0, config=CFG)
    assert res.agreed and res.dims["weak"] == pytest.approx(0.0, abs=1e-6)
    assert all(res.feasible.values())
    assert sum(res.dims.values()) == pytest.approx(task.total())


def test_a_task_no_robot_profits_from_ends_without_agreement():
    task = AreaTask(RECT, value_per_m2=0.0, horizon_s=1800.0)
    res = negotiate(task, [Robot("a", (0, 0), speed=2.0), Robot("b", (60, 40), speed=1.0)], rng=0,
                    config=CFG, max_rounds=12)
    assert not res.agreed and res.reason == "round_limit"


def test_sweep_angles_snap_every_offer_to_the_allowed_directions():
    axes = (0.0, np.pi / 2, np.pi, 3 * np.pi / 2)
    task = AreaTask(RECT, horizon_s=1800.0, sweep_angles=axes)
    raw = np.random.default_rng(0).random((50, task.n_params(3)))
    raw[:, 0] *= 2 * np.pi
    X = task.canonical(raw, 3)
    assert set(np.round(X[:, 0], 12)) <= set(np.round(axes, 12))
    assert np.allclose(task.dims(X, 3).sum(axis=1), task.total())
    with pytest.raises(ValueError, match="sweep_angles"):
        AreaTask(RECT, sweep_angles=[])
