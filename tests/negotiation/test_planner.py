"""The omniscient planner: T* of Σ r_i max(0, T − τ_i) = A, exact costs, exact assignments."""

import itertools
import math

import numpy as np
import pytest

from agents import Robot
from negotiation import AreaTask, ForagingTask, TargetPointsTask, centralized_plan, min_makespan, plan_ratios
from negotiation.planner import min_total_cost_divisible


def bisect_T(r, tau, A):
    lo, hi = 0.0, max(tau) + A / min(r) + 1
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if np.sum(r * np.maximum(0.0, mid - tau)) < A:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def test_hand_case():
    # r = (2, 1), tau = (0, 10), A = 50: robot 1 alone until t = 10 covers 20; then 3 m²/s:
    # 20 + 3 (T - 10) = 50 -> T = 20
    assert min_makespan([2.0, 1.0], [0.0, 10.0], 50.0) == pytest.approx(20.0)
    # A = 10 is done by robot 1 before robot 2 can even start: T = 5
    assert min_makespan([2.0, 1.0], [0.0, 10.0], 10.0) == pytest.approx(5.0)


@pytest.mark.parametrize("seed", range(8))
def test_closed_form_matches_bisection(seed):
    rng = np.random.default_rng(seed)
    n = rng.integers(1, 7)
    r, tau, A = rng.uniform(0.2, 5, n), rng.uniform(0, 100, n), rng.uniform(1, 5000)
    assert min_makespan(r, tau, A) == pytest.approx(bisect_T(r, tau, A), rel=1e-9)


def test_bad_planner_input():
    with pytest.raises(ValueError, match="rates"):
        min_makespan([1.0, -1.0], [0, 0], 10)
    with pytest.raises(ValueError, match="equal-length"):
        min_makespan([1.0], [0, 0], 10)
    with pytest.raises(ValueError, match="total"):
        min_makespan([1.0], [0.0], math.nan)


def test_min_total_cost_matches_a_grid_search():
    r = np.array([2.0, 1.0, 3.0])
    tau = np.array([5.0, 0.0, 20.0])
    c = np.array([1.0, 0.4, 2.0])
    caps = np.array([60.0, 30.0, 100.0])
    best, a = min_total_cost_divisible(r, tau, c, caps, 100.0)
    grid = np.arange(0, 101, 1.0)
    brute = np.inf
    for a0 in grid:
        for a1 in grid:
            a2 = 100.0 - a0 - a1
            if a2 < 0 or a0 > 60 or a1 > 30 or a2 > 100:
                continue
            al = np.array([a0, a1, a2])
            cost = np.sum(np.where(al > 0, c * (tau + al / r), 0.0))
            brute = min(brute, cost)
    assert best == pytest.approx(brute, rel=1e-9)
    assert a.sum() == pytest.approx(100.0)


def test_area_plan_uses_coverage_rates_and_travel_delays():
    task = AreaTask([[0, 0], [40, 0], [40, 20], [0, 20]])
    robots = [Robot("a", (0, 10), speed=2.0, sensor_width=1.0), Robot("b", (-30, 10), speed=1.0, sensor_width=4.0)]
    plan = centralized_plan(task, robots)
    # r = (2, 4) m²/s; tau = (0, 30) s; A = 800: a alone covers 60 m² by t = 30, then 6 m²/s
    assert plan.makespan_s == pytest.approx(30 + (800 - 60) / 6.0)


def test_discrete_plan_is_the_true_optimum_by_direct_loop():
    objs = [[5, 0, 10], [0, 8, 10], [-6, 1, 10], [3, 3, 10], [9, 9, 10]]
    task = ForagingTask(objs)
    robots = [Robot("a", (0, 0), speed=1.0, cost_per_s=1.0), Robot("b", (10, 10), speed=2.0, cost_per_s=3.0)]
    plan = centralized_plan(task, robots)
    best_T = best_c = np.inf
    for owners in itertools.product(range(2), repeat=len(objs)):
        t = [0.0, 0.0]
        for m, o in enumerate(owners):
            r = robots[o]
            t[o] += 2 * math.dist(objs[m][:2], r.position) / r.speed
        best_T = min(best_T, max(t))
        best_c = min(best_c, t[0] * 1.0 + t[1] * 3.0)
    assert plan.makespan_s == pytest.approx(best_T)
    assert plan.cost == pytest.approx(best_c)


def test_discrete_plan_respects_hard_limits_and_refuses_huge_instances():
    objs = [[5, 0, 10, 9.0], [0, 8, 10, 1.0]]
    robots = [Robot("a", (0, 0), speed=1.0, payload=2.0), Robot("b", (100, 0), speed=1.0)]
    plan = centralized_plan(ForagingTask(objs), robots)
    owners = ForagingTask(objs).owners(plan.offer_makespan[None], 2)[0]
    assert owners[0] == 1                                    # only b can lift 9 kg
    pts = np.random.default_rng(0).uniform(0, 10, (15, 2))
    with pytest.raises(ValueError, match="max_assignments"):
        centralized_plan(TargetPointsTask(pts), robots * 1 + [Robot("c", (0, 0), speed=1.0)], max_assignments=1000)


def test_ratios():
    from negotiation.planner import Plan
    r = plan_ratios(Plan(100.0, 50.0, "x"), {"a": 110.0, "b": 90.0}, {"a": 30.0, "b": 30.0})
    assert r["makespan_ratio"] == pytest.approx(1.1) and r["cost_ratio"] == pytest.approx(1.2)
