"""Who does what: five ways to split a mission's work among the robots that are alive.

Work is either an *area* (search and rescue, mapping: a polygon to sweep) or a set of *objects*
(transport: indices of objects to bring to the drop zone). Every method returns an
:class:`Allocation`: robot name -> its part (a shapely geometry, or a list of object indices).

- ``negotiation`` — the alternating-offers negotiation of :mod:`negotiation`
  (:func:`negotiation.negotiate`, built-in EA negotiators, warm-started searches): an
  :class:`~negotiation.AreaTask` over the polygon (strips) or a :class:`TransportTask` over
  the objects, valued over the mission's remaining time as the public horizon. Robots only
  exchange offers. With ``price_lanes`` each part also states its extent across its coverage
  lanes (``AreaTask(lanes=True)``), so each robot prices the lanes, links and turns the
  executor will drive with its own swath, turn rate and the executor's lane overlap.
- ``equal_split`` — no negotiation: the Voronoi cells of the robots' positions (shapely),
  clipped to the area; for objects, each goes to the robot whose cell holds it (nearest).
- ``auction`` — a sequential single-item auction (min-max SSI): the area is cut into square
  blocks; each round every robot bids, for every unsold block, the time at which it would
  finish it after the blocks it already won (travel from the end of its last block + the
  block's free area / coverage rate); the lowest bid in the whole round wins that block. For
  objects the bid is the finish time of one more round trip (geodesic, via the drop zone).
- ``cbba`` — the consensus-based bundle algorithm (Choi, Brunet & How 2009;
  :mod:`envs.task_world.cbba`), the decentralized peer of the negotiation: over the *same* blocks
  and objects, priced the same way as the auction, each robot greedily builds a bundle maximising
  its time-discounted reward ``Σ c_j λ^(t_j/τ)`` (``t_j``: its finish time at task j along its
  path; a block is worth ``value_per_m2`` × its free area, an object ``object_value``) and the
  robots agree on the winners by consensus over a fully connected graph. Robots only exchange
  bid / winner / time-stamp vectors; a robot never bids on a task it cannot reach, lift or afford
  on its battery. A run that hits the round limit keeps its conflict-free part
  (``info["converged"] = False``, ``info["reason"] = "round_limit"``).
- ``centralized`` — the omniscient planner of :mod:`negotiation.planner`: for areas its
  optimal makespan ``T*`` gives the shares ``a_i = r_i · max(0, T* − τ_i)``, placed as strips
  (both axis directions × every order of the robots, the best makespan by the same lane-priced
  :func:`agents.utility.evaluate_part` times kept; ``T*`` itself stays the closed-form swath
  bound, ``info["t_star_s"]``); for objects its
  exact min-makespan assignment by enumeration.

**Refusing unreachable sub-tasks during negotiation** (issue, "bad input"): each robot prices
objects with its own geodesic distance field (:class:`~envs.task_world.executors.GridPlanner`
grown by its body radius). An object inside an obstacle, walled in, or farther than its battery
allows makes any part containing it *unacceptable* to that robot (``PartStats.feasible`` and the
battery check of :func:`agents.utility.evaluate_part`), so the negotiation gives it to a robot
that can do it. Objects that no robot accepts even alone are refused before the split and
reported in :attr:`Allocation.refused`. For areas the same battery check refuses parts that are
too large or too far. Choices: an object heavier than every single payload is a *team lift*:
the robot that owns it needs payload >= mass / 2 (a helper brings the rest during execution);
the path priced for a set of objects is one trip start -> drop zone plus a round trip drop zone
-> object -> drop zone per object (separable, so the exact planner stays exact); each object is
worth ``value`` units, high enough that fetching it pays for the robot's time.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from shapely.geometry import MultiPoint, MultiPolygon, Polygon, box
from shapely.ops import unary_union

from agents.utility import PartStats, evaluate_part
from envs.task_world.cbba import DEFAULT_LAMBDA, DEFAULT_TAU_S, cbba, check_discount
from envs.task_world.executors import GridPlanner
from envs.task_world.mission_objects import polygons_of
from negotiation import AreaTask, ForagingTask, centralized_plan, negotiate

__all__ = ["Allocation", "TransportTask", "allocate", "METHODS"]

#: sweep angles of area strips in a mission (rad): along the map's axes, the directions its
#: walls, obstacles and coverage grid run; the negotiation and the centralized plan use the same
MAP_AXES = (0.0, np.pi / 2, np.pi, 3 * np.pi / 2)

METHODS = ("negotiation", "equal_split", "auction", "cbba", "centralized")


@dataclass
class Allocation:
    """parts: robot -> shapely geometry (areas) or list of object indices; info: method figures
    (rounds, messages, agreed, makespan estimate...); refused: object indices nobody can do."""

    method: str
    parts: dict[str, Any]
    info: dict = field(default_factory=dict)
    refused: list[int] = field(default_factory=list)

    def describe(self) -> dict:
        """JSON-able: polygon rings (m; exteriors, and holes apart) for areas, index lists for objects."""
        out = {}
        for name, p in self.parts.items():
            if isinstance(p, list):
                out[name] = [int(k) for k in p]
            else:
                out[name] = {"area_m2": float(p.area), "rings": _rings(p), "holes": _holes(p)}
        return out


def _rings(geom) -> list:
    polys = [geom] if isinstance(geom, Polygon) else [g for g in getattr(geom, "geoms", []) if isinstance(g, Polygon)]
    return [np.round(np.asarray(g.exterior.coords), 3).tolist() for g in polys if not g.is_empty]


def _holes(geom) -> list:
    return [np.round(np.asarray(r.coords), 3).tolist() for g in polygons_of(geom) for r in g.interiors]


class TransportTask(ForagingTask):
    """Objects to bring to the drop zone, priced with each robot's geodesic distances.

    ``geo``: robot start position (tuple) -> (d_start_drop (m), d_obj_drop (M,) m, reachable
    (M,) bool), computed by each robot from its own planner. Objects heavier than
    ``team_lift_above`` kg count as mass / 2 against the owner's payload (see module docstring).
    """

    def __init__(self, objects, drop, geo: dict, *, team_lift_above: float, deadline_s=None,
                 horizon_s=None) -> None:
        super().__init__(objects, deadline_s=deadline_s, horizon_s=horizon_s)
        self.drop = np.asarray(drop, float)
        self.geo = geo
        self.team_lift_above = float(team_lift_above)
        m = self.objects[:, 3]
        self.lift_mass = np.where(m > self.team_lift_above, m / 2.0, m)

    def part_stats(self, X, R: int, i: int, position) -> PartStats:
        own = self.owners(X, R) == i
        d_sd, d_od, ok = self.geo[tuple(map(float, position))]
        any_own = own.any(axis=1)
        path = own @ (2.0 * np.where(ok, d_od, 0.0))
        return PartStats(dim=own @ self._weights, reward=own @ self._weights,
                         travel_m=np.where(any_own, d_sd, 0.0), path_m=path, sweep_m2=np.zeros(len(own)),
                         max_mass=np.where(own, self.lift_mass[None, :], 0.0).max(axis=1),
                         feasible=~(own & ~ok[None, :]).any(axis=1))


def _geo_table(specs, positions, planners, objects_xy, drop) -> dict:
    geo = {}
    for s, p, pl in zip(specs, positions, planners):
        d_obj = pl.distance_to(drop, objects_xy)
        d_start_obj = pl.distance_to(p, objects_xy)
        d_sd = float(pl.distance_to(p, drop[None])[0])
        ok = np.isfinite(d_obj) & np.isfinite(d_start_obj)
        geo[tuple(map(float, p))] = (d_sd if np.isfinite(d_sd) else 0.0, np.where(ok, d_obj, 0.0), ok)
    return geo


def allocate(method: str, work, specs, positions, batteries, planners: list[GridPlanner], world_spec, *,
             rng: np.random.Generator, free_area=None, obj_xy=None, obj_mass=None, obj_ids=None,
             object_value: float = 200.0, value_per_m2: float = 1.0, max_rounds: int = 200,
             block_m: float = 4.0, cbba_lambda: float = DEFAULT_LAMBDA,
             cbba_tau_s: float = DEFAULT_TAU_S, horizon_s: float | None = None,
             price_lanes: bool = False) -> Allocation:
    """Split ``work`` (a shapely polygon, or ``"objects"`` with obj_* arrays) among ``specs``.

    positions (R, 2) m and batteries (R,) J are the robots' current ones (re-allocation after a
    failure uses the survivors' state). ``free_area``: the map's free space (for block areas).
    ``max_rounds``: negotiation offers / CBBA consensus rounds before giving up; ``cbba_lambda``,
    ``cbba_tau_s``: CBBA's time discount λ per τ s (see :mod:`envs.task_world.cbba`);
    ``horizon_s``: the public mission horizon over which the negotiated work loses its value
    (the mission's remaining time; :mod:`agents.utility`); ``price_lanes``: areas are priced with
    the executor's lanes, links and turns (:func:`_area_task`)."""
    if method not in METHODS:
        raise ValueError(f"unknown allocation method {method!r}; allowed: {', '.join(METHODS)}")
    if method == "cbba":
        check_discount(cbba_lambda, cbba_tau_s)
    disc = (cbba_lambda, cbba_tau_s)
    positions = np.asarray(positions, float)
    robots = [s.to_robot(p, b) for s, p, b in zip(specs, positions, batteries)]
    names = [s.name for s in specs]
    if isinstance(work, str):
        return _allocate_objects(method, specs, robots, names, positions, planners, world_spec, rng,
                                 obj_xy, obj_mass, obj_ids, object_value, max_rounds, disc, horizon_s)
    return _allocate_area(method, work, specs, robots, names, positions, rng, free_area, value_per_m2,
                          max_rounds, block_m, disc, world_spec=world_spec, horizon_s=horizon_s,
                          lanes=price_lanes)


# ----------------------------------------------------------------------------- areas
def _area_task(region, value_per_m2, world_spec=None, horizon_s=None, lanes=False) -> AreaTask:
    """The negotiated area: ``region`` as it is (holes = obstacles, several components allowed).

    With the map, travel to a part is priced with shortest-path distances around the obstacles
    (:func:`_public_travel`; the map is public, each robot's body radius is not). ``lanes=True``:
    each part states its extent across its lanes, so every robot prices the boustrophedon lanes,
    links and turns the executor will drive (:func:`agents.utility.evaluate_part`). Off by
    default: it makes the planned makespans right to 5-9 % but the executed missions slower
    (BENCHMARKS.md, "Missions") — the lane model orients lanes in the strip's frame, the
    executor by the part's minimum rotated rectangle."""
    polys = [shapely.geometry.polygon.orient(p, 1.0) for p in polygons_of(region) if p.area > 0]
    geom = polys[0] if len(polys) == 1 else MultiPolygon(polys)
    metric = _public_travel(world_spec) if world_spec is not None and len(world_spec.obstacles) else None
    return AreaTask(geom, value_per_m2=value_per_m2, n_samples=900, travel_metric=metric, horizon_s=horizon_s,
                    lanes=lanes, sweep_angles=MAP_AXES)


def _public_travel(world_spec):
    """``(position, points) -> (M,) m``: shortest-path distances inside the map's free space (a
    visibility graph over the free space's vertices: exact for polygonal obstacles, robot size
    ignored); inf for points no straight chain of free segments reaches."""
    free = world_spec.free_space()
    room = free.buffer(1e-7, join_style=2)
    shapely.prepare(room)
    nodes = np.unique(np.round(shapely.get_coordinates(free.boundary), 9), axis=0)
    N = len(nodes)
    i, j = np.triu_indices(N, 1)
    ok = shapely.covers(room, shapely.linestrings(np.stack([nodes[i], nodes[j]], axis=1)))
    w = np.linalg.norm(nodes[i] - nodes[j], axis=1)
    graph = coo_matrix((np.r_[w[ok], w[ok]], (np.r_[i[ok], j[ok]], np.r_[j[ok], i[ok]])), shape=(N, N)).tocsr()
    D = dijkstra(graph)                                                  # (N, N) between vertices

    def seen(a, b):      # (len(a), len(b)) straight segment a-b inside the free space
        A = np.broadcast_to(a[:, None, :], (len(a), len(b), 2))
        B = np.broadcast_to(b[None, :, :], (len(a), len(b), 2))
        return shapely.covers(room, shapely.linestrings(np.stack([A, B], axis=2).reshape(-1, 2, 2))).reshape(len(a), len(b))

    def metric(p, points):
        p = np.asarray(p, float).reshape(1, 2)
        pts = np.asarray(points, float).reshape(-1, 2)
        straight = np.linalg.norm(pts - p, axis=1)
        d_start = np.where(seen(p, nodes)[0], np.linalg.norm(nodes - p, axis=1), np.inf)
        d_node = (d_start[:, None] + D).min(axis=0)                      # (N,) start -> vertex
        leg = np.linalg.norm(nodes[:, None, :] - pts[None, :, :], axis=-1)
        via = np.where(seen(nodes, pts), d_node[:, None] + leg, np.inf).min(axis=0)
        return np.where(seen(p, pts)[0], straight, via)

    return metric


def _allocate_area(method, region, specs, robots, names, positions, rng, free_area, value_per_m2, max_rounds,
                   block_m, disc, world_spec=None, horizon_s=None, lanes=False) -> Allocation:
    R = len(robots)
    if R == 1:
        return Allocation(method, {names[0]: region}, {"agreed": True})
    if method == "equal_split":
        cells = shapely.voronoi_polygons(MultiPoint([tuple(p) for p in positions]), extend_to=region.envelope.buffer(10))
        parts = {}
        for n, p in zip(names, positions):
            cell = next((c for c in cells.geoms if c.contains(shapely.geometry.Point(p))), None)
            parts[n] = region.intersection(cell) if cell is not None else Polygon()
        return Allocation(method, parts, {})
    if method == "auction":
        return _auction_area(region, specs, robots, names, positions, free_area, block_m)
    if method == "cbba":
        return _cbba_area(region, robots, names, positions, free_area, block_m, value_per_m2, disc, max_rounds)
    task = _area_task(region, value_per_m2, world_spec, horizon_s, lanes)
    if method == "centralized":
        plan = centralized_plan(task, robots)
        tau = np.array([task.distance_to(r.position) / r.speed for r in robots])
        rates = np.array([r.coverage_rate for r in robots])
        shares = rates * np.maximum(0.0, plan.makespan_s - tau)
        X = []
        for theta in MAP_AXES:
            for order in itertools.permutations(range(R)):
                keys = np.empty(R)
                keys[list(order)] = (np.arange(R) + 0.5) / R
                X.append(np.concatenate([[theta], np.ones(R), keys]))
        X = task.canonical(np.asarray(X), R, shares=shares)
        times = np.zeros((len(X), R))
        for i, r in enumerate(robots):
            times[:, i] = evaluate_part(r, task.part_stats(X, R, i, r.position)).time_s
        k = int(np.argmin(times.max(axis=1)))
        best, best_mk = X[k], float(times[k].max())
        parts = dict(zip(names, task.split(best, R)))
        return Allocation(method, parts, {"t_star_s": float(plan.makespan_s), "planned_makespan_s": best_mk,
                                          "offer": best.tolist()})
    res = negotiate(task, robots, rng=rng, max_rounds=max_rounds)
    info = {"agreed": bool(res.agreed), "reason": res.reason, "rounds": int(res.rounds), "messages": int(res.messages),
            "wall_negotiation_s": float(res.wall_s), "feasible": res.feasible}
    if not res.agreed:
        return Allocation(method, {}, info)
    info["offer"] = np.asarray(res.offer).tolist()
    info["planned_makespan_s"] = float(max(res.times_s.values())) if res.times_s else 0.0
    return Allocation(method, dict(zip(names, task.split(res.offer, R))), info)


def _area_blocks(region, free_area, block_m: float) -> tuple[list, np.ndarray, np.ndarray]:
    """The auction's and CBBA's work items: ``region`` cut into ``block_m`` x ``block_m`` squares
    (m, from its lower-left bound corner, clipped to it). Returns (blocks, free area (K,) m^2 of
    each — its intersection with ``free_area``, or its whole area without one —, centroids (K, 2) m)."""
    x0, y0, x1, y1 = region.bounds
    blocks = []
    for x in np.arange(x0, x1, block_m):
        for y in np.arange(y0, y1, block_m):
            b = region.intersection(box(x, y, min(x + block_m, x1), min(y + block_m, y1)))
            if b.area > 1e-6:
                blocks.append(b)
    free = np.array([b.intersection(free_area).area if free_area is not None else b.area for b in blocks], float)
    cent = np.array([np.asarray(b.centroid.coords)[0] for b in blocks]).reshape(-1, 2)
    return blocks, free, cent


def _auction_area(region, specs, robots, names, positions, free_area, block_m) -> Allocation:
    blocks, free, cent = _area_blocks(region, free_area, block_m)
    R = len(robots)
    t = np.zeros(R)
    end = positions.copy()
    rate = np.array([r.coverage_rate for r in robots])
    speed = np.array([r.speed for r in robots])
    endurance = np.array([r.endurance_s for r in robots])
    won: list[list[int]] = [[] for _ in range(R)]
    left = list(range(len(blocks)))
    rounds = 0
    while left:
        rounds += 1
        d = np.linalg.norm(end[:, None, :] - cent[None, left, :], axis=-1)
        bid = t[:, None] + d / speed[:, None] + free[left][None, :] / rate[:, None]
        bid = np.where(bid <= endurance[:, None], bid, np.inf)        # battery: no bid beyond endurance
        if not np.isfinite(bid).any():
            bid = t[:, None] + d / speed[:, None] + free[left][None, :] / rate[:, None]
        i, j = np.unravel_index(int(np.argmin(bid)), bid.shape)
        b = left.pop(int(j))
        won[i].append(b)
        t[i] = bid[i, j]
        end[i] = cent[b]
    parts = {n: unary_union([blocks[b] for b in won[i]]) if won[i] else Polygon() for i, n in enumerate(names)}
    return Allocation("auction", parts, {"rounds": rounds, "blocks": len(blocks),
                                         "planned_makespan_s": float(t.max())})


def _cbba_info(res) -> dict:
    return {"rounds": int(res.rounds), "messages": int(res.messages), "converged": bool(res.converged),
            "reason": res.reason, "conflicts": int(res.conflicts), "planned_makespan_s": float(res.makespan_s)}


def _cbba_area(region, robots, names, positions, free_area, block_m, value_per_m2, disc, max_rounds) -> Allocation:
    """CBBA over the auction's blocks: a block is worth value_per_m2 x its free area, takes its free
    area / coverage rate to sweep, and is reached centroid to centroid (straight line, as the
    auction prices it). Blocks without free area (inside obstacles) are nobody's work."""
    blocks, free, cent = _area_blocks(region, free_area, block_m)
    tasks = np.flatnonzero(free > 1e-6)
    fc = cent[tasks]
    rate = np.array([r.coverage_rate for r in robots])
    work = np.where(rate[:, None] > 0, free[tasks][None, :] / np.maximum(rate, 1e-300)[:, None], np.inf)
    res = cbba(value_per_m2 * free[tasks], np.linalg.norm(positions[:, None, :] - fc[None, :, :], axis=-1),
               np.linalg.norm(fc[:, None, :] - fc[None, :, :], axis=-1), [r.speed for r in robots], work,
               lam=disc[0], tau_s=disc[1], budget_s=[r.endurance_s for r in robots], max_rounds=max_rounds)
    parts = {n: unary_union([blocks[tasks[j]] for j in res.paths[i]]) if res.paths[i] else Polygon()
             for i, n in enumerate(names)}
    info = {**_cbba_info(res), "blocks": len(blocks), "unassigned_blocks": len(res.unassigned)}
    return Allocation("cbba", parts, info)


# ----------------------------------------------------------------------------- objects
def _allocate_objects(method, specs, robots, names, positions, planners, world_spec, rng, obj_xy, obj_mass, obj_ids,
                      object_value, max_rounds, disc, horizon_s=None) -> Allocation:
    x0, y0, x1, y1 = world_spec.drop_zone
    drop = np.array([(x0 + x1) / 2.0, (y0 + y1) / 2.0])
    obj_xy = np.asarray(obj_xy, float).reshape(-1, 2)
    obj_mass = np.asarray(obj_mass, float).reshape(-1)
    ids = np.asarray(obj_ids if obj_ids is not None else np.arange(len(obj_xy)), np.int64)
    R = len(robots)
    empty = {n: [] for n in names}
    if not len(ids):
        return Allocation(method, empty, {"agreed": True})
    geo = _geo_table(specs, positions, planners, obj_xy, drop)
    lift_above = max(s.payload for s in specs)
    # refuse, before any split, what no robot can do even alone
    doable = np.zeros(len(ids), bool)
    solo = TransportTask(np.column_stack([obj_xy, np.full(len(ids), object_value), obj_mass]), drop, geo,
                         team_lift_above=lift_above)
    for i, r in enumerate(robots):
        X = solo.offer_from_owners(np.where(np.eye(len(ids), dtype=bool), 0, 1))  # each object alone to seat 0
        st = solo.part_stats(X, 2, 0, r.position)
        doable |= evaluate_part(r, st, None).feasible
    refused = ids[~doable].tolist()
    keep = np.flatnonzero(doable)
    if not len(keep):
        return Allocation(method, empty, {"agreed": True}, refused)
    objs = np.column_stack([obj_xy[keep], np.full(len(keep), object_value), obj_mass[keep]])
    geo = {p: (d_sd, d_od[keep], ok[keep]) for p, (d_sd, d_od, ok) in geo.items()}
    task = TransportTask(objs, drop, geo, team_lift_above=lift_above, horizon_s=horizon_s)
    info: dict = {}
    if R == 1:
        owner = np.zeros(len(keep), np.int64)
    elif method == "equal_split":
        d = np.linalg.norm(obj_xy[keep][:, None, :] - positions[None], axis=-1)
        owner = d.argmin(axis=1)
    elif method == "auction":
        owner, rounds = _auction_objects(task, robots, positions, geo)
        info["rounds"] = rounds
    elif method == "cbba":
        res = _cbba_objects(task, robots, geo, disc, max_rounds)
        info = {**_cbba_info(res), "unassigned": ids[keep[res.unassigned]].tolist()}
        parts = {n: ids[keep[res.paths[i]]].tolist() for i, n in enumerate(names)}    # in path order
        return Allocation(method, parts, info, refused)
    elif method == "centralized":
        plan = centralized_plan(task, robots)
        if plan.offer_makespan is None:
            owner = np.zeros(len(keep), np.int64)
        else:
            owner = task.owners(plan.offer_makespan, R)[0]
        info["planned_makespan_s"] = float(plan.makespan_s)
    else:
        res = negotiate(task, robots, rng=rng, max_rounds=max_rounds)
        info = {"agreed": bool(res.agreed), "reason": res.reason, "rounds": int(res.rounds),
                "messages": int(res.messages), "wall_negotiation_s": float(res.wall_s), "feasible": res.feasible}
        if not res.agreed:
            return Allocation(method, {}, info, refused)
        owner = task.owners(res.offer, R)[0]
        info["planned_makespan_s"] = float(max(res.times_s.values())) if res.times_s else 0.0
    parts = {n: ids[keep[owner == i]].tolist() for i, n in enumerate(names)}
    return Allocation(method, parts, info, refused)


def _auction_objects(task: TransportTask, robots, positions, geo) -> tuple[np.ndarray, int]:
    R, M = len(robots), task.n_items
    t = np.zeros(R)
    energy_left = np.array([r.battery for r in robots])
    owner = np.full(M, -1, np.int64)
    started = np.zeros(R, bool)
    rounds = 0
    while (owner < 0).any():
        rounds += 1
        bids = np.full((R, M), np.inf)
        for i, r in enumerate(robots):
            d_sd, d_od, ok = geo[tuple(map(float, r.position))]
            trip = (2.0 * d_od + (0.0 if started[i] else d_sd)) / r.speed
            can = ok & (task.lift_mass <= r.payload) & (owner < 0) & (r.power * trip <= energy_left[i])
            bids[i] = np.where(can, t[i] + trip, np.inf)
        if not np.isfinite(bids).any():
            # nobody can take the rest on its own battery: give each to the lowest time anyway
            left = np.flatnonzero(owner < 0)
            owner[left] = int(np.argmin(t))
            break
        i, k = np.unravel_index(int(np.argmin(bids)), bids.shape)
        owner[k] = i
        trip = bids[i, k] - t[i]
        t[i] = bids[i, k]
        energy_left[i] -= robots[i].power * trip
        started[i] = True
    return owner, rounds


def _cbba_objects(task: TransportTask, robots, geo, disc, max_rounds):
    """CBBA over the objects, priced as the object auction prices them: a robot's path starts with
    its geodesic trip to the drop zone, then each object is a round trip drop zone -> object -> drop
    zone (so every task begins and ends at the drop zone). A robot bids only on objects it can
    reach and lift (team lift: mass / 2), within its battery (endurance, s)."""
    R, M = len(robots), task.n_items
    start = np.zeros((R, M))
    work = np.zeros((R, M))
    can = np.zeros((R, M), bool)
    for i, r in enumerate(robots):
        d_sd, d_od, ok = geo[tuple(map(float, r.position))]
        start[i] = d_sd
        work[i] = 2.0 * d_od / r.speed
        can[i] = ok & (task.lift_mass <= r.payload)
    return cbba(task.objects[:, 2], start, np.zeros((M, M)), [r.speed for r in robots], work, can=can,
                lam=disc[0], tau_s=disc[1], budget_s=[r.endurance_s for r in robots], max_rounds=max_rounds)
