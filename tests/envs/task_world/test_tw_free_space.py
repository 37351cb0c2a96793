"""Missions negotiate the map minus its obstacles; re-negotiation splits the uncovered free cells."""

import itertools

import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon

from envs.task_world import MapSpec, TaskWorld, make_robot
from envs.task_world.allocation import allocate
from envs.task_world.executors import GridPlanner
from envs.task_world.mission import MissionSetup, _remaining_area, run_method
from negotiation import AreaTask

AREA_METHODS = ("negotiation", "equal_split", "auction", "centralized")
OBST = [[[5, 4], [7, 4], [7, 6], [5, 6]], [[9, 6], [10.5, 6], [10.5, 8.5], [9, 8.5]]]


def _team(positions=((1.5, 1.5), (10.5, 1.5), (6.0, 8.5))):
    return [make_robot("s", "scout", position=positions[0]), make_robot("u", "ugv", position=positions[1]),
            make_robot("h", "hauler", position=positions[2], sensor_width=1.6)]


def _alloc(method, work, robots, spec):
    pos = np.array([r.position for r in robots])
    bat = np.array([r.battery for r in robots])
    planners = [GridPlanner(spec, r.radius + 0.1) for r in robots]
    return allocate(method, work, robots, pos, bat, planners, spec, rng=np.random.default_rng(0),
                    free_area=spec.free_space())


def _check_partition(parts, free, obstacles, method):
    assert shapely.union_all(parts).symmetric_difference(free).area < 1e-6, method
    assert sum(p.area for p in parts) == pytest.approx(free.area, rel=1e-6), method
    for a, b in itertools.combinations(parts, 2):
        assert a.intersection(b).area < 1e-6, method
    for p in parts:
        assert p.intersection(obstacles).area < 1e-9, method


@pytest.mark.parametrize("method", AREA_METHODS)
def test_every_method_splits_the_free_space_only(method):
    spec = MapSpec(width=12, height=10, obstacles=OBST)
    free = spec.free_space()
    assert len(free.interiors) == 2                      # the obstacles are holes of the work
    a = _alloc(method, free, _team(), spec)
    _check_partition(list(a.parts.values()), free, spec.obstacle_union(), method)


def test_centralized_shares_use_the_free_area():
    spec = MapSpec(width=12, height=10, obstacles=OBST)
    robots = _team()
    a = _alloc("centralized", spec.free_space(), robots, spec)
    rates = np.array([r.speed * r.sensor_width for r in robots])
    A = spec.free_space().area                            # 120 - 4 - 3.75
    lo, hi = 0.0, 1e4
    for _ in range(200):
        T = 0.5 * (lo + hi)
        lo, hi = (T, hi) if (rates * T).sum() < A else (lo, T)
    assert a.info["t_star_s"] == pytest.approx(T, rel=1e-6)


@pytest.mark.parametrize("method", ("negotiation", "centralized", "equal_split"))
def test_free_space_in_two_pieces_is_split_as_one_task(method):
    # a wall from the bottom to the top border cuts the map in two components
    spec = MapSpec(width=12, height=10, obstacles=[[[6, -1], [7, -1], [7, 11], [6, 11]]])
    free = spec.free_space()
    assert free.geom_type == "MultiPolygon" and len(free.geoms) == 2
    a = _alloc(method, free, _team(), spec)
    _check_partition(list(a.parts.values()), free, spec.obstacle_union(), method)


def test_mission_allocation_event_prices_the_free_area():
    spec = MapSpec(width=12, height=10, obstacles=OBST)
    setup = MissionSetup("cooperative_mapping", spec, _team(), max_time_s=1.0)
    res = run_method(setup, "negotiation", 0)
    alloc = next(e for e in res.events if e["event"] == "allocation")
    assert sum(p["area_m2"] for p in alloc["split"].values()) == pytest.approx(spec.free_space().area, rel=1e-6)
    assert any(p["holes"] for p in alloc["split"].values()) or \
        all(Polygon(r).intersection(spec.obstacle_union()).area < 1e-6
            for p in alloc["split"].values() for r in p["rings"])


def test_remaining_area_is_the_uncovered_free_cells_with_holes():
    spec = MapSpec(width=12, height=10, obstacles=OBST)
    world = TaskWorld(spec, _team())
    g = world.grid
    coverable = g.free.copy()
    g.reset()                                             # forget what the robots saw at their starts
    g.covered[:, : g.nx // 3] = True                       # the left third is done
    part = spec.free_space()
    rest = _remaining_area(world, part, coverable)
    left = (g.mask_of(part) & coverable & ~g.covered).ravel()
    assert shapely.contains_xy(rest, g.centres[left, 0], g.centres[left, 1]).all()
    done = (g.covered & g.free).ravel() & (g.centres[:, 0] < 4.0 - g.cell)
    assert not shapely.contains_xy(rest, g.centres[done, 0], g.centres[done, 1]).any()
    assert rest.intersection(spec.obstacle_union()).area < 1e-9
    assert len(rest.interiors) == 2                       # both obstacles lie in the uncovered part
    assert len(rest.exterior.coords) < 20                 # simplified, not a staircase
    t = AreaTask(rest)                                    # negotiable as it is
    assert t.total() == pytest.approx(rest.area)


def test_remaining_area_in_pieces_is_a_multipolygon():
    spec = MapSpec(width=12, height=10)
    world = TaskWorld(spec, _team())
    g = world.grid
    g.covered[:, :] = True
    g.covered[:4, :4] = False
    g.covered[-4:, -4:] = False
    rest = _remaining_area(world, spec.free_space(), g.free.copy())
    assert rest.geom_type == "MultiPolygon" and len(rest.geoms) == 2
    assert rest.area == pytest.approx(2 * (2.0 + 0.25) ** 2, rel=0.2)


def test_failure_with_obstacles_is_recovered_over_the_free_space():
    spec = MapSpec(width=12, height=10, obstacles=OBST)
    setup = MissionSetup("cooperative_mapping", spec, _team(), coverage_goal=0.95, max_time_s=300.0,
                         failure=("u", 8.0))
    res = run_method(setup, "negotiation", 0)
    assert res.completed and res.final["coverage"] >= 0.95
    reneg = [e for e in res.events if e["event"] == "renegotiation"]
    assert len(reneg) == 1 and reneg[0]["info"].get("agreed") is True
    for p in reneg[0]["split"].values():
        holes = shapely.union_all([Polygon(h) for h in p["holes"]])
        for r in p["rings"]:
            assert Polygon(r).difference(holes).difference(spec.free_space()).area < 1e-6


def test_public_travel_goes_around_the_obstacles():
    from envs.task_world.allocation import _area_task
    spec = MapSpec(width=20, height=10, obstacles=[[[9, -1], [11, -1], [11, 8], [9, 8]]])   # a wall from below
    t = _area_task(spec.free_space(), 1.0, spec)
    pos = (5.0, 1.0)
    d = t.element_distances(pos)
    far = (t.points[:, 0] > 11.5) & (t.points[:, 1] < 7.5)
    # shortest way: to the wall's top corners (9, 8) and (11, 8), then straight on
    ref = np.hypot(9 - pos[0], 8 - pos[1]) + 2.0 + np.hypot(*(t.points[far] - (11.0, 8.0)).T)
    np.testing.assert_allclose(d[far], ref, rtol=1e-9)
    assert (d[far] > np.hypot(*(t.points[far] - pos).T) + 1.0).all()
    near = np.hypot(*(t.points - pos).T) < 3.0
    np.testing.assert_allclose(d[near], np.hypot(*(t.points[near] - pos).T))
