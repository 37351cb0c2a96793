"""One mission run: allocate the work with one method, execute it in the world, measure.

Missions (the seed's three applications of negotiated task allocation):

- ``search_and_rescue`` — sweep the map; complete when every *findable* victim is found (a
  victim is findable when some robot can stand within its footprint of it);
- ``cooperative_mapping`` — sweep the map; complete when ``coverage_goal`` of the coverable
  free cells are covered (coverable: some robot can stand within its footprint of the cell);
- ``cooperative_transport`` — bring every accepted object to the drop zone (heavy ones by two).

**Failures and re-negotiation**: a robot that dies (battery empty) or is removed by the
``failure`` setting leaves the world; the survivors that can still talk to each other (the
largest component of the radio graph) split what is left of its sub-task with the *same*
method (so each method is judged with its own recovery): for areas its part's still-uncovered
coverable cells (their union, clipped to the free space: possibly with holes or in several
pieces), for transport its undelivered objects. The new parts
are appended to the survivors' queues; both events go to the log.

**The area to cover** is the map minus its obstacles (``MapSpec.free_space()``, obstacles not
grown): the coverage grid counts a cell as free when its centre is outside every obstacle, and
a robot's footprint reaches past its body radius, so the cells next to obstacles are work too.
Every method splits that same geometry (holes = obstacles; a MultiPolygon when obstacles cut
the map apart), so obstacle interiors are never priced as area. Pockets that no robot can
reach (walled in) are still in it; the completion test counts coverable cells only.

**Communication range**: only the robots in the largest component of the radio graph at the
start negotiate (and the baselines split among the same robots); a robot out of range of the
team gets no part and is listed as ``out_of_range`` in the allocation event.

Every ``record_every_s`` of simulated time the run emits a sample: time, coverage, victims
found, objects delivered, team energy, and each robot's position (for the trajectory plot).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely.geometry import MultiPolygon
from shapely.ops import unary_union

from envs.task_world.allocation import Allocation, allocate
from envs.task_world.cbba import check_discount, default_tau_s
from envs.task_world.executors import GridPlanner
from envs.task_world.mission_objects import MapSpec, polygons_of
from envs.task_world.robots import RobotSpec
from envs.task_world.team import Team
from envs.task_world.world import TaskWorld

__all__ = ["MissionSetup", "MethodResult", "run_method", "MISSIONS"]

MISSIONS = ("search_and_rescue", "cooperative_mapping", "cooperative_transport")


@dataclass
class MissionSetup:
    """Everything one mission run needs (units: m, s, J)."""

    mission: str
    spec: MapSpec
    robots: list[RobotSpec]
    coverage_goal: float = 0.95
    max_time_s: float = 600.0
    dt: float = 0.1
    failure: tuple[str, float] | None = None
    record_every_s: float = 2.0
    max_rounds: int = 200
    object_value: float = 200.0
    value_per_m2: float = 1.0
    block_m: float = 4.0
    cbba_lambda: float = 0.95
    cbba_tau_s: float | None = None      # None: max_time_s / 10 (see envs.task_world.cbba)
    price_lanes: bool = False            # areas priced with the executor's lanes (allocation._area_task)

    def __post_init__(self) -> None:
        if self.mission not in MISSIONS:
            raise ValueError(f"unknown mission {self.mission!r}; allowed: {', '.join(MISSIONS)}")
        if self.mission == "search_and_rescue" and not len(self.spec.victims):
            raise ValueError("search_and_rescue needs victims on the map")
        if self.mission == "cooperative_transport" and not len(self.spec.objects):
            raise ValueError("cooperative_transport needs objects on the map")
        if self.failure is not None and self.failure[0] not in [r.name for r in self.robots]:
            raise ValueError(f"failure robot {self.failure[0]!r} is not in the team {[r.name for r in self.robots]}")
        check_discount(self.cbba_lambda, self.cbba_tau_s if self.cbba_tau_s is not None else default_tau_s(self.max_time_s))


@dataclass
class MethodResult:
    method: str
    completed: bool
    completion_s: float | None
    distance_m: dict[str, float]
    energy_j: dict[str, float]
    idle_s: dict[str, float]
    final: dict
    samples: list[dict]
    events: list[dict]
    allocation: dict
    info: dict = field(default_factory=dict)
    frames: list = field(default_factory=list)


def _coverable(world: TaskWorld, team: Team) -> np.ndarray:
    """(ny, nx) free cells some robot can see from a cell it can reach from its start."""
    g = world.grid
    out = np.zeros(g.nx * g.ny, bool)
    for i in range(world.n):
        stand = team._standing(i)
        field = team.planners[i].distances(world.pos[i])
        ok = stand >= 0
        out[ok] |= np.isfinite(field[stand[ok]])
    return out.reshape(g.ny, g.nx) & g.free


def _remaining_area(world: TaskWorld, part, coverable):
    """What is left of ``part``: its still-uncovered coverable cells, as the union of their cell
    squares (a polygon with holes or a MultiPolygon), or None when nothing is left.

    The staircase outline is grown by a quarter cell and simplified within a quarter cell (every
    remaining cell centre stays at least a quarter cell inside; far fewer vertices for the exact
    area maths), then clipped to the map's free space so obstacle edges stay exact."""
    if part is None or part.is_empty:
        return None
    mask = world.grid.mask_of(part) & coverable & ~world.grid.covered
    if not mask.any():
        return None
    c = world.grid.cell
    pts = world.grid.centres[mask.ravel()]
    cells = shapely.box(pts[:, 0] - c / 2, pts[:, 1] - c / 2, pts[:, 0] + c / 2, pts[:, 1] + c / 2)
    rest = unary_union(cells).buffer(0.25 * c, join_style=2).simplify(0.25 * c, preserve_topology=True)
    rest = rest.intersection(world.spec.free_space())
    polys = [shapely.geometry.polygon.orient(p, 1.0) for p in polygons_of(rest) if p.area > 1e-9]
    if not polys:
        return None
    return polys[0] if len(polys) == 1 else MultiPolygon(polys)


def run_method(setup: MissionSetup, method: str, seed: int, frame_every_s: float | None = None) -> MethodResult:
    """Allocate with ``method`` (see :mod:`envs.task_world.allocation`) and execute to the end.

    ``frame_every_s``: also render an RGB frame (:func:`envs.task_world.render_frame`) every so
    many simulated seconds, returned in ``MethodResult.frames`` (e.g. for a GIF)."""
    from envs.task_world.render import render_frame

    rng = np.random.default_rng([seed, 7])
    world = TaskWorld(setup.spec, setup.robots, dt=setup.dt)
    planners = [GridPlanner(setup.spec, r + 0.1) for r in world.radius]
    team = Team(world, planners)
    names = world.names
    areal = setup.mission != "cooperative_transport"
    free_area = setup.spec.free_space()
    events: list[dict] = []
    coverable = _coverable(world, team) if areal else None
    findable = np.ones(len(world.victims), bool)
    if setup.mission == "search_and_rescue":
        ci = np.clip((world.victims[:, 0] // world.grid.cell).astype(int), 0, world.grid.nx - 1)
        cj = np.clip((world.victims[:, 1] // world.grid.cell).astype(int), 0, world.grid.ny - 1)
        findable = coverable[cj, ci]

    def do_allocate(idx: list[int], work, obj_ids=None) -> Allocation:
        specs = [setup.robots[i] for i in idx]
        kw = dict(rng=rng, free_area=free_area, max_rounds=setup.max_rounds, object_value=setup.object_value,
                  value_per_m2=setup.value_per_m2,
                  block_m=setup.block_m, cbba_lambda=setup.cbba_lambda,
                  cbba_tau_s=setup.cbba_tau_s if setup.cbba_tau_s is not None else default_tau_s(setup.max_time_s),
                  horizon_s=max(setup.max_time_s - world.time, setup.dt), price_lanes=setup.price_lanes)
        if not areal:
            kw.update(obj_xy=world.obj_pos[obj_ids], obj_mass=world.obj_mass[obj_ids], obj_ids=obj_ids)
        alloc = allocate(method, work, specs, world.pos[idx], world.battery[idx], [planners[i] for i in idx],
                         setup.spec, **kw)
        if method == "negotiation" and not alloc.parts:
            # no agreement: the robots fall back on the no-communication split (flagged in the log)
            fb = allocate("equal_split", work, specs, world.pos[idx], world.battery[idx],
                          [planners[i] for i in idx], setup.spec, **kw)
            alloc = Allocation(method, fb.parts, {**alloc.info, "fallback": "equal_split"}, alloc.refused or fb.refused)
        return alloc

    def assign(alloc: Allocation, idx: list[int]) -> None:
        for i in idx:
            part = alloc.parts.get(names[i])
            if part is None:
                continue
            if areal:
                part = unary_union(polygons_of(part))
                if part.area > world.grid.cell ** 2:
                    team.extend(i, team.coverage_legs(i, part))
            else:
                team.extend(i, team.transport_legs(i, part))

    # only robots that can reach each other by radio (the largest component) take part
    groups = world.comm_groups()
    labels, counts = np.unique(groups, return_counts=True)
    main_group = labels[np.argmax(counts)]
    everyone = [i for i in range(world.n) if groups[i] == main_group]
    out_of_range = [names[i] for i in range(world.n) if groups[i] != main_group]
    if areal:
        work = free_area            # the map minus its obstacles: only free space is priced as area
        alloc = do_allocate(everyone, work)
    else:
        alloc = do_allocate(everyone, "objects", np.arange(len(world.obj_pos)))
    parts = {n: alloc.parts.get(n) for n in names}
    refused = set(alloc.refused)
    events.append({"event": "allocation", "t": 0.0, "robots": [names[i] for i in everyone],
                   "out_of_range": out_of_range, "split": alloc.describe(),
                   "refused": sorted(int(k) for k in refused),
                   "info": {k: v for k, v in alloc.info.items() if not k.startswith("wall")}})
    assign(alloc, everyone)
    info = {k: v for k, v in alloc.info.items()}

    def complete() -> bool:
        if setup.mission == "cooperative_mapping":
            return world.grid.fraction_in(coverable) >= setup.coverage_goal
        if setup.mission == "search_and_rescue":
            return bool(world.found[findable].all())
        want = np.ones(len(world.delivered), bool)
        want[list(refused)] = False
        return bool(world.delivered[want].all())

    def sample() -> dict:
        return {"t": round(world.time, 6),
                "coverage": world.grid.fraction_in(coverable) if areal else world.grid.fraction(),
                "victims_found": int(world.found.sum()), "delivered": int(world.delivered.sum()),
                "energy_j": float(world.energy.sum()),
                "pos": {n: [round(float(world.pos[i, 0]), 3), round(float(world.pos[i, 1]), 3)]
                        for i, n in enumerate(names) if world.alive[i]}}

    samples = [sample()]
    next_sample = setup.record_every_s
    frames = [render_frame(world, rays=False)] if frame_every_s else []
    next_frame = frame_every_s or np.inf
    failed_done = False
    handled_dead = np.zeros(world.n, bool)
    done_at = None
    max_steps = int(np.ceil(setup.max_time_s / setup.dt))
    for _ in range(max_steps):
        if setup.failure is not None and not failed_done and world.time >= setup.failure[1] - 1e-9:
            failed_done = True
            f = world.index(setup.failure[0])
            if world.alive[f]:
                world.kill(f)
                events.append({"event": "failure", "t": round(world.time, 3), "robot": names[f], "cause": "removed"})
        dead = np.flatnonzero(~world.alive & ~handled_dead)
        for f in dead:
            handled_dead[f] = True
            if not any(e.get("robot") == names[f] and e["event"] == "failure" for e in events):
                events.append({"event": "failure", "t": round(world.time, 3), "robot": names[f], "cause": "battery"})
            team.clear(int(f))
            for j in range(world.n):        # helpers of its object stop helping
                if team.help_for[j] >= 0 and team.state[j].legs and team.state[j].legs[0].lead == f:
                    team.help_for[j] = -1
                    team.state[j].legs.pop(0)
                    team.state[j].route = None
            groups = world.comm_groups()
            live = np.flatnonzero(world.alive)
            if not len(live):
                break
            labels, counts = np.unique(groups[live], return_counts=True)
            g = labels[np.argmax(counts)]
            survivors = [int(i) for i in live if groups[i] == g]
            if areal:
                rest = _remaining_area(world, parts.get(names[f]), coverable)
                if rest is None:
                    continue
                new = do_allocate(survivors, rest)
            else:
                mine = parts.get(names[f]) or []
                left = np.array([k for k in mine if not world.delivered[k]], np.int64)
                if not len(left):
                    continue
                new = do_allocate(survivors, "objects", left)
                refused |= set(new.refused)
            assign(new, survivors)
            for n, p in new.parts.items():       # the survivors now own these parts too
                old = parts.get(n)
                if areal:
                    parts[n] = p if old is None or old.is_empty else old.union(p)
                else:
                    parts[n] = list(old or []) + list(p)
            events.append({"event": "renegotiation", "t": round(world.time, 3), "lost": names[f],
                           "robots": [names[i] for i in survivors], "split": new.describe(),
                           "refused": sorted(int(k) for k in new.refused),
                           "info": {k: v for k, v in new.info.items() if not k.startswith("wall")}})
        if complete():
            done_at = world.time
            break
        if not team.busy().any():
            break
        team.step()
        if world.time >= next_sample - 1e-9:
            samples.append(sample())
            next_sample += setup.record_every_s
        if world.time >= next_frame - 1e-9:
            frames.append(render_frame(world, rays=False))
            next_frame += frame_every_s
    if done_at is None and complete():
        done_at = world.time
    if samples[-1]["t"] != round(world.time, 6):
        samples.append(sample())
    events.extend(team.events)
    events.sort(key=lambda e: e["t"])
    final = {"coverage": samples[-1]["coverage"], "victims_found": int(world.found.sum()),
             "victims_findable": int(findable.sum()), "delivered": int(world.delivered.sum()),
             "objects_refused": sorted(int(k) for k in refused), "time_s": round(world.time, 6),
             "skipped_legs": int(team.skipped.sum())}
    return MethodResult(
        method=method, completed=done_at is not None,
        completion_s=None if done_at is None else round(float(done_at), 6),
        distance_m={n: float(world.distance[i]) for i, n in enumerate(names)},
        energy_j={n: float(world.energy[i]) for i, n in enumerate(names)},
        idle_s={n: float(world.idle_s[i]) for i, n in enumerate(names)},
        final=final, samples=samples, events=events, allocation=alloc.describe(), info=info, frames=frames)
