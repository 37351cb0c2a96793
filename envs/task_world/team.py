"""A team executing its sub-tasks in the task world: per-robot job queues turned into motion.

Each robot holds a queue of *legs* built from its sub-tasks by the executors:

- ``go`` — travel to a point along a :class:`~envs.task_world.executors.GridPlanner` path;
- ``lane`` — sweep one boustrophedon lane piece (reached by a ``go`` to its start);
- ``mop`` — after its lanes, visit the nearest still-uncovered free cell of its part that it can
  reach, until none is left (cells missed at lane ends and around obstacles);
- ``pick`` / ``carry`` — drive next to an object, grip it, and once it is lifted carry it to the
  drop zone; an object heavier than the robot's payload makes it call for help;
- ``help`` — drive to a teammate's heavy object, grip it, and follow the lead to the drop zone;
- any kind registered in :attr:`Team.hooks` (the team mission's ``gate``, ``skill`` and
  ``done`` legs, :mod:`envs.task_world.jobs`): the robot stands still (turning to face the leg's
  ``target`` when it has one) and the hook is asked every step whether the leg is over.

Help requests follow the radio graph: the helper is the nearest robot in the lead's
communication component (multi-hop) whose payload completes the lift and that is not already
helping; a robot waiting for help at its own heavy object may be picked (it puts its pick back in
its queue), which rules out two leads waiting on each other for ever. When nobody qualifies the
lead waits and asks again every second.

All robots' commands come from one vectorised :func:`~envs.task_world.executors.steer` call
per step. A robot that makes no progress towards its waypoint for 4 s re-plans; after three
re-plans it skips the leg (counted in ``skipped``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from envs.task_world.executors import GridPlanner, boustrophedon, steer, tsp_order
from envs.task_world.world import TaskWorld

__all__ = ["Leg", "Team"]


@dataclass
class Leg:
    kind: str                       # go | lane | mop | pick | carry | help
    target: np.ndarray | None = None
    end: np.ndarray | None = None
    obj: int = -1
    lead: int = -1
    mask: np.ndarray | None = None  # mop: (ny, nx) cells of the part
    offset: np.ndarray | None = None
    job: str = ""                   # the team mission's job this leg belongs to
    data: dict = field(default_factory=dict)   # hook state (attempts, end of the current use, ...)


@dataclass
class _State:
    legs: list = field(default_factory=list)
    route: np.ndarray | None = None    # waypoints of the current leg
    wp: int = 0
    best: float = np.inf
    stall_s: float = 0.0
    replans: int = 0
    wait_s: float = 0.0
    arrived: bool = False


class Team:
    """Job queues and steering for every robot of a :class:`TaskWorld`."""

    def __init__(self, world: TaskWorld, planners: list[GridPlanner] | None = None) -> None:
        self.world = world
        self.planners = planners or [GridPlanner(world.spec, r + 0.1) for r in world.radius]
        self.state = [_State() for _ in range(world.n)]
        self.skipped = np.zeros(world.n, np.int64)
        self.help_for = np.full(world.n, -1, np.int64)   # object a robot is helping with
        self.ray_angles = np.zeros((world.n, world.max_rays))
        for i, a in enumerate(world.rel_angles):
            self.ray_angles[i, :len(a)] = a
        self.safe = world.radius + 0.35
        self.events: list[dict] = []
        self._stand: dict[int, np.ndarray] = {}
        #: leg kind -> hook(robot index, leg) -> True when the leg is over (the robot holds still
        #: while it returns False)
        self.hooks: dict = {}
        self.holding_still = np.zeros(world.n, bool)

    # ------------------------------------------------------------------ building jobs
    def coverage_legs(self, i: int, region) -> list[Leg]:
        """Legs sweeping ``region`` (shapely) with robot i's footprint, then mopping up."""
        w = self.world
        pl = self.planners[i]
        free = w.spec.free_space(pl.clearance)
        if not np.isfinite(pl.rough_factor) and w.spec.rough:     # it cannot drive on rough ground
            free = free.difference(w.spec.rough_union())
        start = w.pos[i] if not self.state[i].legs else self._leg_end(self.state[i].legs[-1], w.pos[i])
        lanes = boustrophedon(region, 2.0 * w.footprint[i], free, start=start, lanes_in=region)
        legs: list[Leg] = []
        for seg in lanes:
            legs.append(Leg("go", target=seg[0].copy()))
            legs.append(Leg("lane", target=seg[0].copy(), end=seg[1].copy()))
        mask = w.grid.mask_of(region) & w.grid.free
        legs.append(Leg("mop", mask=mask))
        return legs

    def transport_legs(self, i: int, objects) -> list[Leg]:
        """Legs fetching ``objects`` (indices) in TSP order from the robot's position, each to
        its delivery zone (the drop zone unless the map gives it its own)."""
        objs = np.asarray(list(objects), np.int64)
        if not len(objs):
            return []
        w = self.world
        order = tsp_order(w.obj_pos[objs], w.pos[i])
        legs = []
        for k in objs[order]:
            legs.append(Leg("pick", target=w.obj_pos[k].copy(), obj=int(k)))
            x0, y0, x1, y1 = w.obj_zone[k]
            legs.append(Leg("carry", target=np.array([(x0 + x1) / 2.0, (y0 + y1) / 2.0]), obj=int(k)))
        return legs

    def drop_point(self) -> np.ndarray:
        x0, y0, x1, y1 = self.world.spec.drop_zone
        return np.array([(x0 + x1) / 2.0, (y0 + y1) / 2.0])

    def extend(self, i: int, legs: list[Leg]) -> None:
        self.state[i].legs.extend(legs)

    def clear(self, i: int) -> None:
        """Drop robot i's queue (and any help it was giving)."""
        self.state[i] = _State()
        self.help_for[i] = -1

    def busy(self) -> np.ndarray:
        return np.array([bool(s.legs) for s in self.state]) & self.world.alive

    @staticmethod
    def _leg_end(leg: Leg, default):
        if leg.kind == "lane":
            return leg.end
        return leg.target if leg.target is not None else default

    # ------------------------------------------------------------------ stepping
    def _set_route(self, i: int, goal) -> None:
        st = self.state[i]
        pl = self.planners[i]
        if not np.isfinite(pl.rough_factor) and self.world.spec.rough and self.world.spec.in_rough(goal)[0]:
            goal = pl.centres[pl.cell_of(goal)]      # it cannot go there: the nearest reachable cell
        path = pl.path(self.world.pos[i], goal)
        st.route = path if path is not None else np.asarray(goal, float)[None]
        st.wp = 0
        st.best = np.inf
        st.stall_s = 0.0

    def _next_leg(self, i: int) -> None:
        st = self.state[i]
        st.legs.pop(0)
        st.route = None
        st.replans = 0
        st.wait_s = 0.0
        st.arrived = False

    def _standing(self, i: int) -> np.ndarray:
        """Per coverage cell, the free planner cell nearest to it if that lies within robot i's
        footprint (where it can stand to see the cell), else -1."""
        if i not in self._stand:
            pl = self.planners[i]
            g = self.world.grid
            free_idx = np.flatnonzero(pl.free)
            stand = np.full(len(g.centres), -1, np.int64)
            if len(free_idx):
                d, j = cKDTree(pl.centres[free_idx]).query(g.centres)
                ok = d <= 0.7 * self.world.footprint[i]
                stand[ok] = free_idx[j[ok]]
            self._stand[i] = stand
        return self._stand[i]

    def _mop_target(self, i: int, leg: Leg):
        w = self.world
        left = (leg.mask & ~w.grid.covered).ravel()
        if not left.any():
            return None
        stand = self._standing(i)
        idx = np.flatnonzero(left & (stand >= 0))
        if not len(idx):
            return None
        field = self.planners[i].distances(w.pos[i])
        d = field[stand[idx]]
        ok = np.isfinite(d)
        if not ok.any():
            return None
        return self.planners[i].centres[stand[idx[ok][np.argmin(d[ok])]]]

    def _request_help(self, lead: int, k: int) -> bool:
        w = self.world
        need = w.obj_mass[k] - w.payload[w.holding == k].sum()
        group = w.comm_groups()
        cand = [j for j in range(w.n) if j != lead and w.alive[j] and group[j] == group[lead]
                and w.payload[j] >= need and self.help_for[j] < 0
                and not (w.holding[j] >= 0 and w.lifted(int(w.holding[j])))]
        if not cand:
            return False
        d = [np.linalg.norm(w.pos[j] - w.obj_pos[k]) for j in cand]
        j = cand[int(np.argmin(d))]
        st = self.state[j]
        if st.legs and st.legs[0].kind == "pick":        # it was waiting at its own object: requeue
            st.legs[0] = Leg("pick", target=w.obj_pos[st.legs[0].obj].copy(), obj=st.legs[0].obj)
        st.legs.insert(0, Leg("help", target=w.obj_pos[k].copy(), obj=k, lead=lead))
        st.route = None
        st.replans = 0
        self.help_for[j] = k
        self.events.append({"t": round(w.time, 3), "event": "help", "lead": w.names[lead],
                            "helper": w.names[j], "object": int(k)})
        return True

    def step(self):
        """Compute every robot's command from its current leg and step the world once."""
        w = self.world
        n = w.n
        dt = w.dt
        target = w.pos.copy()
        speed = w.max_speed.copy()
        grip = np.where(w.holding >= 0, w.holding, -1).astype(np.int64)
        idle = np.ones(n, bool)
        still = np.zeros(n, bool)
        face = np.zeros(n, bool)
        for i in range(n):
            if not w.alive[i]:
                continue
            st = self.state[i]
            while st.legs:
                leg = st.legs[0]
                if leg.kind in self.hooks:
                    if self.hooks[leg.kind](i, leg):
                        if st.legs and st.legs[0] is leg:
                            self._next_leg(i)
                        continue
                    break
                if leg.kind in ("pick", "carry", "help") and w.delivered[leg.obj]:
                    if leg.kind == "help":
                        self.help_for[i] = -1
                    self._next_leg(i)
                    continue
                if leg.kind == "mop":
                    goal = self._mop_target(i, leg)
                    if goal is None:
                        self._next_leg(i)
                        continue
                    if st.route is None or np.linalg.norm(st.route[-1] - goal) > 1e-9:
                        self._set_route(i, goal)
                break
            if not st.legs:
                grip[i] = -1
                continue
            leg = st.legs[0]
            idle[i] = False
            if leg.kind in self.hooks:              # working or waiting where it stands
                still[i] = True
                speed[i] = 0.0
                grip[i] = -1
                if leg.target is not None:
                    target[i] = leg.target
                    face[i] = True
                continue
            if leg.kind == "lane":
                if st.route is None:
                    st.route = np.asarray(leg.end, float)[None]
                    st.wp = 0
                    st.best = np.inf
            elif leg.kind in ("go", "carry") and st.route is None:
                self._set_route(i, leg.target)
            elif leg.kind in ("pick", "help"):
                k = leg.obj
                near = np.linalg.norm(w.pos[i] - w.obj_pos[k]) <= w.reach[i] * 0.85
                if near:
                    st.arrived = True
                if st.arrived:
                    grip[i] = k
                    target[i] = w.obj_pos[k]
                    speed[i] = 0.0
                    if leg.kind == "pick":
                        if w.holding[i] == k and w.lifted(k):
                            self._next_leg(i)          # the carry leg follows next step
                        elif w.holding[i] == k:
                            st.wait_s += dt
                            if st.wait_s >= 1.0:
                                st.wait_s = 0.0
                                if not any(self.help_for[j] == k and w.alive[j] for j in range(n)):
                                    self._request_help(i, k)
                        continue
                    # help: once lifted, follow the lead keeping the offset at lift time
                    lead = leg.lead
                    if w.holding[i] == k and w.lifted(k) and w.alive[lead] and w.holding[lead] == k:
                        if leg.offset is None:
                            leg.offset = w.pos[i] - w.pos[lead]
                        target[i] = w.pos[lead] + leg.offset + 0.5 * w.vel[lead]
                        speed[i] = w.max_speed[i]
                    elif not w.alive[lead] or (w.holding[lead] != k and leg.offset is not None):
                        self.help_for[i] = -1
                        self._next_leg(i)
                        grip[i] = -1
                    continue
                if st.route is None:
                    self._set_route(i, w.obj_pos[k])
            # follow the route
            if st.route is None:
                continue
            wp = st.route[min(st.wp, len(st.route) - 1)]
            d = np.linalg.norm(wp - w.pos[i])
            last = st.wp >= len(st.route) - 1
            tol = 0.25 if leg.kind == "lane" else (0.5 if not last else (0.15 if leg.kind == "mop" else 0.3))
            if d <= tol:
                if not last:
                    st.wp += 1
                    st.best = np.inf
                    wp = st.route[st.wp]
                elif leg.kind in ("go", "lane"):
                    self._next_leg(i)
                    target[i] = w.pos[i]
                    continue
                elif leg.kind == "mop":       # there: whatever is still unseen from here is given up
                    stand = self._standing(i)
                    k_ = self.planners[i].cell_of(st.route[-1])
                    leg.mask = leg.mask & ~(stand == k_).reshape(leg.mask.shape)
                    st.route = None
                    continue
            if d < st.best - 0.05:
                st.best = d
                st.stall_s = 0.0
            else:
                st.stall_s += dt
                if st.stall_s > 4.0:
                    st.replans += 1
                    if st.replans > 3:
                        self.skipped[i] += 1
                        if leg.kind == "mop":   # give up the cells seen from that spot
                            stand = self._standing(i)
                            k_ = self.planners[i].cell_of(st.route[-1])
                            leg.mask = leg.mask & ~(stand == k_).reshape(leg.mask.shape)
                            st.route = None
                            st.replans = 0
                        else:
                            self._next_leg(i)
                        continue
                    goal = st.route[-1]
                    self._set_route(i, goal)
                    wp = st.route[0]
            target[i] = wp
            if leg.kind == "carry" and (w.holding == leg.obj).sum() > 1:
                speed[i] = 0.6 * w.max_speed[i]
            if leg.kind == "carry":
                grip[i] = leg.obj
                if w.holding[i] != leg.obj:      # lost it: go back and pick it up again
                    st.legs.insert(0, Leg("pick", target=w.obj_pos[leg.obj].copy(), obj=leg.obj))
                    st.route = None
        v, om = steer(w.pos, w.heading, target, speed, w.turn_rate, w.ranges, self.ray_angles,
                      w.sensor_range, self.safe, slow_radius=np.full(n, 0.6))
        v = np.where(idle | still | ~w.alive, 0.0, v)
        om = np.where(idle | (still & ~face) | ~w.alive, 0.0, om)
        self.holding_still = still
        return w.step(v, om, grip)
