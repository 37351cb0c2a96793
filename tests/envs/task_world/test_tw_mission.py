"""Missions: allocation methods, refusal of unreachable work, re-negotiation after a failure."""

import numpy as np
import pytest
from shapely.geometry import box

from envs.task_world import MapSpec, make_robot
from envs.task_world.allocation import TransportTask, allocate
from envs.task_world.executors import GridPlanner
from envs.task_world.mission import MissionSetup, run_method


def _team(positions=((1.5, 1.5), (10.5, 1.5), (6.0, 8.5))):
    return [make_robot("s", "scout", position=positions[0]), make_robot("u", "ugv", position=positions[1]),
            make_robot("h", "hauler", position=positions[2], sensor_width=1.6)]


def _alloc(method, work, robots, spec, **kw):
    pos = np.array([r.position for r in robots])
    bat = np.array([r.battery for r in robots])
    planners = [GridPlanner(spec, r.radius + 0.1) for r in robots]
    return allocate(method, work, robots, pos, bat, planners, spec, rng=np.random.default_rng(0), **kw)


def test_equal_split_is_the_voronoi_partition_of_the_starts():
    spec = MapSpec(width=12, height=10)
    robots = _team()
    a = _alloc("equal_split", spec.bounds_polygon, robots, spec)
    parts = list(a.parts.values())
    assert sum(p.area for p in parts) == pytest.approx(120.0)
    for i in range(3):
        for j in range(i + 1, 3):
            assert parts[i].intersection(parts[j]).area < 1e-9
    rng = np.random.default_rng(1)
    starts = np.array([r.position for r in robots])
    for q in rng.uniform([0, 0], [12, 10], (50, 2)):
        owner = int(np.argmin(np.linalg.norm(starts - q, axis=1)))
        from shapely.geometry import Point
        assert parts[owner].buffer(1e-9).contains(Point(q))


def test_centralized_area_shares_follow_the_optimal_makespan():
    spec = MapSpec(width=12, height=10)
    robots = _team()
    a = _alloc("centralized", spec.bounds_polygon, robots, spec)
    # independent T*: bisection on sum r_i max(0, T - tau_i) = A, tau = distance to the area (0: inside)
    rates = np.array([r.speed * r.sensor_width for r in robots])
    lo, hi = 0.0, 1e4
    for _ in range(200):
        T = 0.5 * (lo + hi)
        lo, hi = (T, hi) if (rates * T).sum() < 120.0 else (lo, T)
    assert a.info["t_star_s"] == pytest.approx(T, rel=1e-6)
    areas = np.array([a.parts[r.name].area for r in robots])
    np.testing.assert_allclose(areas, rates * T, rtol=1e-4)


def test_auction_gives_each_robot_the_blocks_near_it():
    spec = MapSpec(width=16, height=4)
    robots = [make_robot("l", "ugv", position=(1.0, 2.0)), make_robot("r", "ugv", position=(15.0, 2.0))]
    a = _alloc("auction", spec.bounds_polygon, robots, spec, free_area=spec.free_space(), block_m=4.0)
    # four 4 x 4 blocks, equal robots: each takes the two on its side (min-max bids)
    assert a.parts["l"].equals(box(0, 0, 8, 4)) and a.parts["r"].equals(box(8, 0, 16, 4))
    assert a.info["rounds"] == 4


def test_object_inside_an_obstacle_is_refused_before_the_split():
    spec = MapSpec(width=14, height=10, obstacles=[[[6, 4], [8, 4], [8, 6], [6, 6]]],
                   objects=[[3.0, 7.0, 2.0], [7.0, 5.0, 2.0], [11.0, 8.0, 2.0]], drop_zone=(0, 0, 2, 2))
    robots = _team(((2.0, 3.0), (4.0, 2.0), (3.0, 5.0)))
    for method in ("negotiation", "auction", "cbba", "centralized", "equal_split"):
        a = _alloc(method, "objects", robots, spec, obj_xy=spec.objects[:, :2], obj_mass=spec.objects[:, 2])
        assert a.refused == [1], method
        owned = sorted(k for p in a.parts.values() for k in p)
        assert owned == [0, 2], method


def test_object_beyond_a_robots_battery_goes_to_one_that_can_reach_it():
    spec = MapSpec(width=40, height=10, objects=[[37.0, 8.0, 2.0], [4.0, 6.0, 2.0]], drop_zone=(0, 0, 2, 2))
    robots = [make_robot("weak", "ugv", position=(2.0, 4.0), battery=900.0),      # ~16 W: < 60 s of work
              make_robot("strong", "hauler", position=(3.0, 6.0))]
    pos = np.array([r.position for r in robots])
    planners = [GridPlanner(spec, r.radius + 0.1) for r in robots]
    a = _alloc("negotiation", "objects", robots, spec, obj_xy=spec.objects[:, :2], obj_mass=spec.objects[:, 2])
    assert a.info["agreed"]
    assert 0 in a.parts["strong"] and 0 not in a.parts["weak"]
    # the weak robot itself finds a part holding the far object unacceptable
    from envs.task_world.allocation import _geo_table
    from agents.utility import evaluate_part
    geo = _geo_table(robots, pos, planners, spec.objects[:, :2], np.array([1.0, 1.0]))
    task = TransportTask(np.column_stack([spec.objects[:, :2], [200.0, 200.0], spec.objects[:, 2]]),
                         [1.0, 1.0], geo, team_lift_above=40.0)
    weak = robots[0].to_robot(robots[0].position, robots[0].battery)
    X = task.offer_from_owners([[0, 1], [1, 0]])
    ok = evaluate_part(weak, task.part_stats(X, 2, 0, weak.position)).feasible
    assert ok.tolist() == [False, True]


def _mapping_setup(failure=None):
    spec = MapSpec(width=12, height=10, obstacles=[[[5, 4], [7, 4], [7, 6], [5, 6]]])
    return MissionSetup("cooperative_mapping", spec, _team(), coverage_goal=0.95, max_time_s=300.0,
                        failure=failure, record_every_s=2.0)


def test_failure_mid_mission_is_recovered_by_renegotiation():
    plain = run_method(_mapping_setup(), "negotiation", 0)
    victim = max(plain.allocation, key=lambda n: plain.allocation[n]["area_m2"])   # the biggest part
    others = sorted(n for n in ("s", "u", "h") if n != victim)
    res = run_method(_mapping_setup(failure=(victim, 8.0)), "negotiation", 0)
    assert res.completed and res.final["coverage"] >= 0.95
    fail = [e for e in res.events if e["event"] == "failure"]
    reneg = [e for e in res.events if e["event"] == "renegotiation"]
    assert len(fail) == 1 and fail[0]["robot"] == victim and fail[0]["t"] == pytest.approx(8.0, abs=0.11)
    assert len(reneg) == 1 and reneg[0]["lost"] == victim and sorted(reneg[0]["robots"]) == others
    assert reneg[0]["t"] >= fail[0]["t"]
    assert set(reneg[0]["split"]) == set(others)
    assert sum(p["area_m2"] for p in reneg[0]["split"].values()) > 0
    assert reneg[0]["info"].get("agreed") is True
    # the failed robot is gone from the world; the others took longer than without the failure
    assert victim not in res.samples[-1]["pos"]
    assert res.completion_s > plain.completion_s


def test_transport_failure_hands_the_objects_to_the_survivors():
    spec = MapSpec(width=14, height=10, objects=[[11.0, 8.0, 2.0], [12.0, 3.0, 2.0], [4.0, 8.0, 2.0]],
                   drop_zone=(0, 0, 2.5, 2.5))
    robots = _team(((2.0, 4.0), (4.0, 3.0), (3.0, 6.0)))
    plain = run_method(MissionSetup("cooperative_transport", spec, robots, max_time_s=300.0), "negotiation", 0)
    victim = next(n for n, p in plain.allocation.items() if p)          # a robot that owns objects
    setup = MissionSetup("cooperative_transport", spec, robots, max_time_s=300.0, failure=(victim, 3.0))
    res = run_method(setup, "negotiation", 0)
    assert res.allocation == plain.allocation                           # same split before the failure
    assert res.completed and res.final["delivered"] == 3
    reneg = [e for e in res.events if e["event"] == "renegotiation"]
    survivors = sorted(n for n in ("s", "u", "h") if n != victim)
    assert len(reneg) == 1 and sorted(reneg[0]["robots"]) == survivors
    lost = [k for k in res.allocation[victim]]
    assert sorted(k for p in reneg[0]["split"].values() for k in p) == sorted(lost)


def test_same_seed_same_run():
    a = run_method(_mapping_setup(), "auction", 3)
    b = run_method(_mapping_setup(), "auction", 3)
    assert a.samples == b.samples and a.completion_s == b.completion_s and a.energy_j == b.energy_j


def test_bad_setups_are_rejected():
    spec = MapSpec(width=12, height=10)
    with pytest.raises(ValueError, match="victims"):
        MissionSetup("search_and_rescue", spec, _team())
    with pytest.raises(ValueError, match="objects"):
        MissionSetup("cooperative_transport", spec, _team())
    with pytest.raises(ValueError, match="not in the team"):
        MissionSetup("cooperative_mapping", spec, _team(), failure=("zz", 1.0))
    with pytest.raises(ValueError, match="unknown allocation method"):
        _alloc("lottery", spec.bounds_polygon, _team(), spec)


def test_robot_out_of_radio_range_takes_no_part():
    spec = MapSpec(width=30, height=10)
    robots = [make_robot("s", "scout", position=(1.5, 1.5), comm_range=6.0),
              make_robot("u", "ugv", position=(4.0, 3.0), comm_range=6.0),
              make_robot("far", "ugv", position=(28.0, 8.0), comm_range=6.0)]
    setup = MissionSetup("cooperative_mapping", spec, robots, max_time_s=1.0)
    for method in ("negotiation", "equal_split"):
        res = run_method(setup, method, 0)
        alloc = next(e for e in res.events if e["event"] == "allocation")
        assert alloc["robots"] == ["s", "u"] and alloc["out_of_range"] == ["far"]
        assert "far" not in res.allocation
        assert res.distance_m["far"] == 0.0


def test_negotiated_area_respects_a_small_battery():
    spec = MapSpec(width=12, height=10)
    robots = [make_robot("weak", "ugv", position=(1.5, 1.5), battery=400.0),
              make_robot("s", "scout", position=(10.0, 2.0)), make_robot("h", "hauler", position=(6.0, 8.0))]
    a = _alloc("negotiation", spec.bounds_polygon, robots, spec)
    assert a.info["agreed"] and all(a.info["feasible"].values())
    weak = robots[0]
    endurance_s = weak.battery / weak.cruise_power()             # about 20 s
    assert a.parts["weak"].area <= weak.speed * weak.sensor_width * endurance_s + 1e-6
    assert sum(p.area for p in a.parts.values()) == pytest.approx(120.0, rel=1e-6)
