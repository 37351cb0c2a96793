"""Executors: planner, boustrophedon lanes, TSP order, steering, and the team carrying them out."""

import itertools

import numpy as np
import pytest
from shapely.geometry import LineString, Point, box

from envs.task_world import MapSpec, TaskWorld, make_robot
from envs.task_world.executors import (GridPlanner, boustrophedon, covers_all, path_length, steer,
                                        tsp_order)
from envs.task_world.team import Team

WALL = [[4.0, 0.0], [5.0, 0.0], [5.0, 8.0], [4.0, 8.0]]


def _open_len(start, pts, order):
    return path_length(np.vstack([start, pts[order]]))


def test_tsp_on_a_line_visits_in_order():
    xs = np.array([5.0, 1.0, 4.0, 2.0, 3.0])
    order = tsp_order(np.column_stack([xs, np.zeros(5)]), start=(0.0, 0.0))
    assert xs[order].tolist() == [1.0, 2.0, 3.0, 4.0, 5.0]


def test_tsp_is_a_permutation_no_worse_than_nearest_neighbour_and_near_brute_force():
    rng = np.random.default_rng(4)
    ratios = []
    for _ in range(10):
        pts = rng.uniform(0, 10, (7, 2))
        start = np.zeros(2)
        order = tsp_order(pts, start)
        assert sorted(order.tolist()) == list(range(7))
        nn = tsp_order(pts, start, max_passes=0)
        assert _open_len(start, pts, order) <= _open_len(start, pts, nn) + 1e-9
        best = min(_open_len(start, pts, np.array(p)) for p in itertools.permutations(range(7)))
        ratios.append(_open_len(start, pts, order) / best)
    assert max(ratios) < 1.15 and np.mean(ratios) < 1.05


def test_two_opt_fixes_a_crossing():
    pts = np.array([[1.0, 0.0], [3.0, 1.0], [2.0, 0.0], [4.0, 0.0]])
    start = np.zeros(2)
    nn = tsp_order(pts, start, max_passes=0)
    opt = tsp_order(pts, start)
    best = min(_open_len(start, pts, np.array(p)) for p in itertools.permutations(range(4)))
    assert _open_len(start, pts, opt) == pytest.approx(best)
    assert _open_len(start, pts, opt) <= _open_len(start, pts, nn)


def test_boustrophedon_lanes_cover_the_region_with_footprint_spacing():
    region = box(0, 0, 10, 6)
    lanes = boustrophedon(region, 2.0, start=(0, 0), overlap=0.9)
    assert covers_all(lanes, region.buffer(-0.01), 2.0)
    ys = sorted({round(float(seg[0, 1]), 6) for seg in lanes})     # long side is x: lanes along x
    gaps = np.diff(ys)
    assert len(ys) == 4 and np.allclose(gaps, gaps[0]) and gaps[0] <= 1.8      # (6 - 2) / 1.8 -> 3 gaps
    assert ys[0] == pytest.approx(1.0) and ys[-1] == pytest.approx(5.0)
    # consecutive lanes alternate direction (boustrophedon)
    dirs = [np.sign(seg[1, 0] - seg[0, 0]) for seg in lanes]
    assert all(a == -b for a, b in zip(dirs, dirs[1:]))


def test_boustrophedon_lanes_avoid_grown_obstacles():
    spec = MapSpec(width=10, height=8, obstacles=[[[3, 3], [6, 3], [6, 5], [3, 5]]])
    free = spec.free_space(0.45)
    lanes = boustrophedon(spec.bounds_polygon, 1.5, free, start=(1, 1))
    grown = box(3, 3, 6, 5).buffer(0.45)
    assert lanes and not any(LineString(s).intersection(grown).length > 1e-6 for s in lanes)


def test_planner_distances_empty_map_and_around_a_wall():
    spec = MapSpec(width=10, height=10, obstacles=[WALL])
    pl = GridPlanner(spec, 0.4)
    d_free = pl.distance_to((2.0, 9.0), [[8.0, 9.0]])[0]
    assert d_free == pytest.approx(6.0, abs=0.5)
    d = pl.distance_to((2.0, 2.0), [[7.0, 2.0]])[0]
    path = pl.path((2.0, 2.0), (7.0, 2.0))
    pts = np.vstack([[2.0, 2.0], path])
    assert all(pl.segment_free(a, b) for a, b in zip(pts[:-1], pts[1:]))
    # over the wall's grown top end (y = 8.4): up, across, down -> about 2 * hypot(1.6, 6.4) + 1.8
    taut = 2 * np.hypot(1.6, 6.4) + 1.8
    assert 2 * 6.4 < path_length(pts) <= 1.05 * taut
    assert path_length(pts) - 0.5 <= d <= 1.2 * taut      # 8-connected grid: up to ~15 % longer


def test_points_inside_obstacles_or_enclosed_are_unreachable():
    ring = [[[3, 3], [7, 3], [7, 3.5], [3, 3.5]], [[3, 6.5], [7, 6.5], [7, 7], [3, 7]],
            [[3, 3.5], [3.5, 3.5], [3.5, 6.5], [3, 6.5]], [[6.5, 3.5], [7, 3.5], [7, 6.5], [6.5, 6.5]]]
    spec = MapSpec(width=10, height=10, obstacles=[WALL] + ring[:0])
    pl = GridPlanner(spec, 0.3)
    assert np.isinf(pl.distance_to((1, 1), [[4.5, 4.0]])[0])        # inside the wall
    closed = GridPlanner(MapSpec(width=10, height=10, obstacles=ring), 0.3)
    assert np.isinf(closed.distance_to((1, 1), [[5.0, 5.0]])[0])   # walled in


def test_steer_turns_away_from_an_obstacle_ahead():
    ang = np.array([[-0.5, 0.0, 0.5]])
    args = dict(speed=np.array([1.0]), turn_rate=np.array([2.0]), rel_angles=ang,
                sensor_range=np.array([4.0]), safe=np.array([1.0]))
    v, om = steer(np.zeros((1, 2)), np.zeros(1), np.array([[5.0, 0.0]]), ranges=np.full((1, 3), 4.0), **args)
    assert v[0] == pytest.approx(1.0) and om[0] == pytest.approx(0.0)
    v2, om2 = steer(np.zeros((1, 2)), np.zeros(1), np.array([[5.0, 0.0]]), ranges=np.array([[4.0, 0.5, 0.6]]),
                    **args)
    assert v2[0] < 0.6 and om2[0] < 0.0        # obstacle ahead-left: turn right, slow down


def test_team_covers_its_parts():
    spec = MapSpec(width=10, height=8, obstacles=[[[4, 3], [6, 3], [6, 5], [4, 5]]])
    w = TaskWorld(spec, [make_robot("a", "scout", position=(1, 1)), make_robot("b", "ugv", position=(9, 1))])
    team = Team(w)
    team.extend(0, team.coverage_legs(0, box(0, 0, 5, 8)))
    team.extend(1, team.coverage_legs(1, box(5, 0, 10, 8)))
    for _ in range(3000):
        team.step()
        if not team.busy().any():
            break
    assert not team.busy().any()
    assert w.grid.fraction() > 0.97


def test_team_lifts_a_heavy_object_with_a_helper():
    spec = MapSpec(width=12, height=10, objects=[[8.0, 7.0, 12.0]], drop_zone=(0, 0, 2.5, 2.5))
    w = TaskWorld(spec, [make_robot("lead", "ugv", position=(6, 5)), make_robot("aid", "scout", position=(3, 8))])
    team = Team(w)
    team.extend(0, team.transport_legs(0, [0]))
    for _ in range(2000):
        team.step()
        if w.delivered.all():
            break
    assert w.delivered[0]
    assert [e["helper"] for e in team.events if e["event"] == "help"] == ["aid"]


def test_lead_finds_another_helper_when_its_helper_dies():
    spec = MapSpec(width=12, height=10, objects=[[8.0, 7.0, 12.0]], drop_zone=(0, 0, 2.5, 2.5))
    w = TaskWorld(spec, [make_robot("lead", "ugv", position=(6, 5)), make_robot("aid", "scout", position=(8, 9)),
                         make_robot("spare", "scout", position=(2, 8))])
    team = Team(w)
    team.extend(0, team.transport_legs(0, [0]))
    killed = False
    for _ in range(3000):
        team.step()
        if not killed and team.help_for[1] == 0:
            w.kill(1)
            team.clear(1)
            killed = True
        if w.delivered.all():
            break
    assert killed and w.delivered[0]
    assert [e["helper"] for e in team.events if e["event"] == "help"] == ["aid", "spare"]


def test_priced_lane_distance_is_what_the_executor_lays():
    """agents.utility prices n_lanes · mean lane length + links; boustrophedon lays exactly that
    on a rectangle (lanes, and the straight links between them)."""
    from agents import PartStats, Robot, evaluate_part
    from envs.task_world.executors import LANE_OVERLAP, lanes_length
    for (L, E, w) in [(10.0, 4.0, 1.0), (12.0, 5.0, 1.5), (9.0, 1.2, 1.5), (20.0, 7.3, 2.5)]:
        region = box(0, 0, L, E)
        lanes = boustrophedon(region, w, start=(0, 0), lanes_in=region)
        r = Robot("r", (0.0, 0.0), speed=1.0, sensor_width=w, lane_overlap=LANE_OVERLAP)
        st = PartStats(dim=np.array([L * E]), reward=np.array([L * E]), travel_m=np.zeros(1),
                       path_m=np.zeros(1), sweep_m2=np.array([L * E]), lane_extent_m=np.array([E]))
        assert evaluate_part(r, st).time_s[0] == pytest.approx(lanes_length(lanes))


def test_the_negotiation_prices_the_executors_lanes_and_turn_rate():
    from envs.task_world.executors import LANE_OVERLAP
    spec = make_robot("h", "hauler")
    r = spec.to_robot((1.0, 2.0), spec.battery)
    assert r.turn_rate == spec.turn_rate and r.lane_overlap == LANE_OVERLAP
    import inspect
    assert inspect.signature(boustrophedon).parameters["overlap"].default == LANE_OVERLAP
