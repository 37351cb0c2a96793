"""CBBA (Choi, Brunet & How 2009): a hand-worked case, conflict-free and complete assignments,
the convergence bound, the round limit, determinism, reachability, bad input, the mission hook."""

import numpy as np
import pytest
from shapely.geometry import box

from envs.task_world import MapSpec, make_robot
from envs.task_world.allocation import allocate
from envs.task_world.cbba import cbba, graph_diameter
from envs.task_world.executors import GridPlanner


def _line_case(**kw):
    """Robots A at x = 0 and B at x = 10 (1 m/s); tasks T0 at x = 1 (no work), T1 at x = 2 (no
    work), T2 at x = 6 (4 s of work); every task worth 1; λ = 0.5 per τ = 2 s, so a task
    finished at t s scores 2^(-t/2)."""
    x = np.array([1.0, 2.0, 6.0])
    start = np.abs(np.array([0.0, 10.0])[:, None] - x[None, :])
    between = np.abs(x[:, None] - x[None, :])
    work = np.tile([0.0, 0.0, 4.0], (2, 1))
    return cbba(np.ones(3), start, between, [1.0, 1.0], work, lam=0.5, tau_s=2.0, **kw)


def test_hand_worked_two_robots_three_tasks_on_a_line():
    # Round 1, bundle construction (each robot alone, from its start):
    #  A: T0 done at 1 s -> 2^-0.5 = .7071, T1 at 2 -> .5, T2 at 6 + 4 = 10 -> 2^-5 = .03125:
    #     adds T0 (.7071); then T1 at the end (done at 2: .5; in front of T0 it would delay T0 by
    #     2 s: .5 - .5 * .7071 = .146), then T2 at the end (10 s: .03125). Bundle T0, T1, T2.
    #  B: T2 at 4 + 4 = 8 s -> 2^-4 = .0625, T1 at 8 -> .0625 (a tie: the lower task index, T1),
    #     T0 at 9 -> .0442: adds T1 (.0625), then T0 after it (9 s: .0442), then T2 last
    #     (9 + 5 + 4 = 18 s: 2^-9 = .00195). Bundle T1, T0, T2.
    # Consensus 1: A keeps all three (its bids are higher); B learns A won every task, is outbid
    #  on its first bundle task T1 and releases its whole bundle.
    # Round 2: B, from its start again, bids T2 at 8 s -> .0625 > A's .03125 (T0, T1: below A's).
    # Consensus 2: A is outbid on T2, its last bundle task, and drops it; A cannot beat .0625 on
    #  T2 (done at 10 s) and B cannot beat A on T0 / T1: converged after 2 consensus rounds.
    res = _line_case()
    assert res.converged and res.reason == "converged"
    assert res.rounds == 2 and res.messages == 4          # 2 rounds x 2 directed messages
    assert res.paths == [[0, 1], [2]] and res.bundles == [[0, 1], [2]]
    assert res.winner.tolist() == [0, 0, 1]
    np.testing.assert_allclose(res.bid, [2 ** -0.5, 0.5, 2 ** -4])
    np.testing.assert_allclose(res.finish_s[0], [1.0, 2.0])
    np.testing.assert_allclose(res.finish_s[1], [8.0])
    assert res.makespan_s == pytest.approx(8.0)
    assert res.score == pytest.approx(2 ** -0.5 + 0.5 + 2 ** -4)


def _random_instance(rng, R, M, graph="full"):
    rob = rng.uniform(0, 20, (R, 2))
    tsk = rng.uniform(0, 20, (M, 2))
    start = np.linalg.norm(rob[:, None] - tsk[None], axis=-1)
    between = np.linalg.norm(tsk[:, None] - tsk[None], axis=-1)
    A = np.ones((R, R), int)
    if graph == "line":
        A = np.zeros((R, R), int)
        idx = np.arange(R - 1)
        A[idx, idx + 1] = A[idx + 1, idx] = 1
    return dict(values=rng.uniform(1, 10, M), start_m=start, between_m=between, speed=rng.uniform(0.5, 2.0, R),
                work_s=rng.uniform(0, 5, (R, M)), can=rng.random((R, M)) < 0.7, adjacency=A)


def _instances(seed: int, graph: str, max_robots: int, max_tasks: int, n: int = 30):
    """``n`` random instances on ``graph`` drawn from ``seed``: (rng, robots R in [2, max_robots),
    tasks M in [1, max_tasks), the instance); the caller may draw more from rng between them."""
    rng = np.random.default_rng(seed)
    for _ in range(n):
        R, M = int(rng.integers(2, max_robots)), int(rng.integers(1, max_tasks))
        yield rng, R, M, _random_instance(rng, R, M, graph)


@pytest.mark.parametrize("graph", ["full", "line"])
def test_every_doable_task_gets_exactly_one_winner(graph):
    for rng, R, M, inst in _instances(1, graph, 6, 20):
        res = cbba(**inst, tau_s=float(rng.uniform(5, 60)), lam=0.9)
        claimed = [j for p in res.paths for j in p]
        assert len(claimed) == len(set(claimed))                       # nobody shares a task
        for i, p in enumerate(res.paths):
            assert all(res.winner[j] == i and inst["can"][i, j] for j in p)
        doable = np.flatnonzero(inst["can"].any(axis=0))
        assert sorted(claimed) == doable.tolist()                      # no battery limit: all done
        assert res.conflicts == 0 and res.unassigned == []


@pytest.mark.parametrize("graph", ["full", "line"])
def test_converges_within_tasks_times_diameter_rounds(graph):
    for rng, R, M, inst in _instances(2, graph, 7, 25):
        D = graph_diameter(inst["adjacency"])
        assert D == (1 if graph == "full" else R - 1)
        res = cbba(**inst, tau_s=float(rng.uniform(5, 60)), lam=float(rng.choice([0.5, 0.95])),
                   budget_s=rng.uniform(20, 200, R), max_rounds=10_000)
        assert res.converged
        assert res.rounds <= M * D                                     # Theorem 1 of the paper


def test_round_limit_stops_with_the_reason_and_a_conflict_free_assignment():
    res = _line_case(max_rounds=1)            # the hand-worked case needs 2 rounds
    assert not res.converged and res.reason == "round_limit" and res.rounds == 1
    # after round 1, B rebuilt T2 while A still holds it: the higher bid (B's .0625) keeps it
    assert res.conflicts == 1
    assert res.paths == [[0, 1], [2]]


def test_same_inputs_same_output():
    rng = np.random.default_rng(3)
    inst = _random_instance(rng, 4, 15)
    a, b = cbba(**inst, tau_s=20.0), cbba(**inst, tau_s=20.0)
    assert a.paths == b.paths and a.bundles == b.bundles and a.rounds == b.rounds
    assert a.bid.tolist() == b.bid.tolist() and a.score == b.score


def test_battery_budget_caps_a_robots_path():
    x = np.array([1.0, 2.0, 3.0])
    res = cbba(np.ones(3), np.abs(0.0 - x)[None, :], np.abs(x[:, None] - x[None, :]), [1.0], np.zeros((1, 3)),
               tau_s=10.0, budget_s=[2.5])
    assert res.paths == [[0, 1]] and res.unassigned == [2]


@pytest.mark.parametrize("kw, match", [
    (dict(lam=0.0), "lam"), (dict(lam=1.5), "lam"), (dict(lam=-0.2), "lam"),
    (dict(tau_s=0.0), "tau_s"), (dict(tau_s=-3.0), "tau_s"), (dict(tau_s=float("inf")), "tau_s"),
    (dict(max_rounds=0), "max_rounds"), (dict(adjacency=np.ones((3, 3))), "adjacency"),
])
def test_bad_input_is_rejected_naming_the_value(kw, match):
    args = dict(values=np.ones(2), start_m=np.ones((2, 2)), between_m=np.ones((2, 2)), speed=[1.0, 1.0],
                work_s=np.zeros((2, 2)), tau_s=10.0)
    with pytest.raises(ValueError, match=match):
        cbba(**{**args, **kw})


# ----------------------------------------------------------------------------- in the task world
def _alloc(method, work, robots, spec, planners=None, **kw):
    pos = np.array([r.position for r in robots])
    bat = np.array([r.battery for r in robots])
    planners = planners or [GridPlanner(spec, r.radius + 0.1) for r in robots]
    return allocate(method, work, robots, pos, bat, planners, spec, rng=np.random.default_rng(0), **kw)


def test_area_blocks_go_to_the_robot_on_their_side():
    spec = MapSpec(width=16, height=4)
    robots = [make_robot("l", "ugv", position=(1.0, 2.0)), make_robot("r", "ugv", position=(15.0, 2.0))]
    a = _alloc("cbba", spec.bounds_polygon, robots, spec, free_area=spec.free_space(), block_m=4.0, cbba_tau_s=40.0)
    # the auction's four 4 x 4 blocks; equal robots at either end each take the two on their side
    assert a.parts["l"].equals(box(0, 0, 8, 4)) and a.parts["r"].equals(box(8, 0, 16, 4))
    assert a.info["converged"] and a.info["reason"] == "converged" and a.info["blocks"] == 4
    # planned: 1 m to the first centroid + 16 m^2 / 1.5 m^2/s, 4 m on + 16 / 1.5 again
    assert a.info["planned_makespan_s"] == pytest.approx(1.0 + 4.0 + 2 * 16.0 / 1.5)


def test_object_a_robot_cannot_reach_goes_to_one_that_can():
    # a pocket (x 9..13.5, y 6..10) whose entrance gap is 1.2 m wide: a scout (radius 0.25 m) gets
    # in, the hauler (0.5 m) does not, although it stands near the entrance and is made fast
    walls = [[[9, 5.5], [13.5, 5.5], [13.5, 6], [9, 6]],
             [[8.5, 5.5], [9, 5.5], [9, 7.4], [8.5, 7.4]],
             [[8.5, 8.6], [9, 8.6], [9, 10], [8.5, 10]]]
    spec = MapSpec(width=14, height=10, obstacles=walls, objects=[[11.0, 8.0, 2.0], [4.0, 7.0, 2.0]],
                   drop_zone=(0, 0, 2, 2))
    robots = [make_robot("h", "hauler", position=(6.0, 8.0), speed=3.0), make_robot("s", "scout", position=(2.0, 3.0))]
    own = [GridPlanner(spec, r.radius + 0.1) for r in robots]
    assert not np.isfinite(own[0].distance_to(robots[0].position, spec.objects[:1, :2]))[0]
    assert np.isfinite(own[1].distance_to(robots[1].position, spec.objects[:1, :2]))[0]
    kw = dict(obj_xy=spec.objects[:, :2], obj_mass=spec.objects[:, 2], cbba_tau_s=40.0)
    a = _alloc("cbba", "objects", robots, spec, own, **kw)
    assert a.parts["s"] == [0] and a.parts["h"] == [1] and a.refused == []
    # control: were the hauler as slim as the scout, it would take the pocket's object itself
    slim = [GridPlanner(spec, robots[1].radius + 0.1)] * 2
    b = _alloc("cbba", "objects", robots, spec, slim, **kw)
    assert 0 in b.parts["h"]


def test_object_too_heavy_for_a_robot_goes_to_one_that_can_lift_it():
    spec = MapSpec(width=12, height=10, objects=[[6.0, 6.0, 8.0]], drop_zone=(0, 0, 2, 2))
    robots = [make_robot("s", "scout", position=(6.0, 5.0)), make_robot("u", "ugv", position=(10.0, 9.0))]
    a = _alloc("cbba", "objects", robots, spec, obj_xy=spec.objects[:, :2], obj_mass=spec.objects[:, 2])
    assert a.parts == {"s": [], "u": [0]}          # 8 kg > the scout's 3 kg payload


def test_bad_discount_is_rejected_by_allocate():
    spec = MapSpec(width=12, height=10)
    robots = [make_robot("s", "scout", position=(1.0, 1.0))]
    with pytest.raises(ValueError, match="lam"):
        _alloc("cbba", spec.bounds_polygon, robots, spec, cbba_lambda=2.0)
    with pytest.raises(ValueError, match="tau_s"):
        _alloc("cbba", spec.bounds_polygon, robots, spec, cbba_tau_s=0.0)


def test_mission_kind_runs_cbba():
    from experiments.kinds.mission import MissionConfig, run
    from experiments.runlog import SeedLog

    cfg = MissionConfig(mission="cooperative_mapping", methods=["cbba"], max_time_s=150.0,
                        map={"width": 10.0, "height": 8.0},
                        robots=[{"name": "s", "type": "scout", "position": [1.5, 1.5]},
                                {"name": "u", "type": "ugv", "position": [8.5, 6.5]}])
    log = SeedLog(None, 0)
    summary = run(cfg, 0, log)
    assert set(summary["completion_s"]) == {"cbba"} and summary["completed"]["cbba"]
    alloc = next(r for r in log.records if r["type"] == "event" and r["event"] == "allocation")
    assert alloc["info"]["converged"] and alloc["info"]["rounds"] >= 1
    assert sum(p["area_m2"] for p in alloc["split"].values()) == pytest.approx(80.0)


def test_a_task_unreachable_from_another_is_never_chained_after_it():
    # two tasks 1 m from the robot but with no way between them (inf), no time preference (λ = 1):
    # one robot takes one of them; a second robot, farther away, takes the other
    between = np.array([[0.0, np.inf], [np.inf, 0.0]])
    res = cbba(np.ones(2), [[1.0, 1.0], [5.0, 5.0]], between, [1.0, 1.0], np.zeros((2, 2)), lam=1.0, tau_s=10.0)
    assert res.paths == [[0], [1]] and res.converged
