"""The 2-D task world: a pymunk space with walls, obstacles and robots, stepped deterministically.

Robots are dynamic pymunk discs (mass, radius) driven as unicycles: each step the commanded
forward speed ``v`` (clipped to ``[-speed/2, speed]``: reversing is slow) and yaw rate ``omega``
(clipped to ``±turn_rate``) set the body's velocity along its heading; pymunk resolves contacts
with walls, obstacles and other robots; the commanded velocity loses its component into any
shape the robot touched in the last step (so a robot pressing on a wall slides along it instead
of sinking into pymunk's soft contact). Heading is integrated here (bodies have infinite moment,
so collisions cannot spin them). Per step (``dt`` s, ``substeps`` pymunk steps):

1. velocities from the commands (carriers of one object move at the slowest carrier's speed; a
   robot on rough terrain at most at its ``rough_speed``, and at :data:`STUCK_SPEED` when it
   cannot drive there: enough to back out);
2. pymunk steps; positions and distances are read back into numpy arrays;
3. energy ``P * dt`` (see :mod:`envs.task_world.robots`) is drawn from each battery; a robot at
   zero dies: its body leaves the space and it drops what it carries;
4. coverage cells and victims inside each footprint are marked;
5. grip logic: a gripping robot next to a free object holds it; an object is *lifted* when its
   holders' payloads sum to at least its mass, then it follows their mean position; a holder
   that drifts beyond reach lets go; a lifted object inside its delivery zone (the drop zone, or
   its own ``object_zones`` box) is delivered; objects made inactive (``obj_active``: not yet
   released, e.g. still in a bin) cannot be gripped;
6. range sensors are cast (:mod:`envs.task_world.sensors`).

Stepping is deterministic: the same map, robots and command sequence give the same states
(pymunk is deterministic for one sequence of operations; nothing here draws random numbers).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pymunk
from shapely.geometry import Polygon

from envs.task_world.mission_objects import OBJECT_RADIUS, CoverageGrid, MapSpec
from envs.task_world.robots import RobotSpec
from envs.task_world.sensors import cast_rays, comm_adjacency, comm_components, ray_angles

__all__ = ["TaskWorld", "StepResult"]

ROBOT_CAT = 0b01
WALL_CAT = 0b10
#: speed (m/s) of a robot that stands on rough terrain it cannot drive on
STUCK_SPEED = 0.05
#: raster cell (m) of the rough-terrain lookup
ROUGH_CELL = 0.1


@dataclass
class StepResult:
    """What happened in one world step."""

    new_cells: int
    found: np.ndarray        # indices of victims found this step
    delivered: np.ndarray    # indices of objects delivered this step
    died: np.ndarray         # indices of robots that died this step
    energy_j: np.ndarray     # (N,) energy drawn this step


class TaskWorld:
    """Simulation state of one map and one team. See the module docstring for the step."""

    def __init__(self, spec: MapSpec, robots: list[RobotSpec], *, dt: float = 0.1, substeps: int = 2) -> None:
        if not robots:
            raise ValueError("a task world needs at least one robot")
        names = [r.name for r in robots]
        if len(set(names)) != len(names):
            raise ValueError(f"robot names must be unique, got {names}")
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a finite positive number of seconds, got {dt!r}")
        if int(substeps) < 1:
            raise ValueError(f"substeps must be >= 1, got {substeps!r}")
        self.spec = spec
        self.robots = list(robots)
        self.names = names
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.n = len(robots)
        pos = np.array([r.position for r in robots], float)
        if np.any(spec.in_obstacle(pos, 0.0)):
            bad = [names[i] for i in np.flatnonzero(spec.in_obstacle(pos, 0.0))]
            raise ValueError(f"robot start position inside an obstacle or off the map: {bad}")
        # constant per-robot arrays
        self.mass = np.array([r.mass for r in robots])
        self.radius = np.array([r.radius for r in robots])
        self.max_speed = np.array([r.speed for r in robots])
        self.turn_rate = np.array([r.turn_rate for r in robots])
        self.sensor_range = np.array([r.sensor_range for r in robots])
        self.footprint = np.array([r.sensor_width / 2.0 for r in robots])
        self.capacity = np.array([r.battery for r in robots])
        self.payload = np.array([r.payload for r in robots])
        self.comm_range = np.array([r.comm_range for r in robots])
        self.idle_w = np.array([r.idle_w for r in robots])
        self.work_w = np.array([r.work_w for r in robots])
        self.turn_w = np.array([r.turn_w for r in robots])
        self.n_rays = np.array([r.n_rays for r in robots])
        self.max_rays = int(self.n_rays.max())
        self.rel_angles = [ray_angles(r.n_rays, r.fov) for r in robots]
        self.reach = self.radius + OBJECT_RADIUS + 0.3
        self.rough_speed = np.array([r.rough_top_speed for r in robots])
        self._rough_raster()
        self.reset()

    def _rough_raster(self) -> None:
        spec = self.spec
        self._rnx = int(np.ceil(spec.width / ROUGH_CELL))
        self._rny = int(np.ceil(spec.height / ROUGH_CELL))
        if not spec.rough:
            self._rough = None
            return
        xs = (np.arange(self._rnx) + 0.5) * ROUGH_CELL
        ys = (np.arange(self._rny) + 0.5) * ROUGH_CELL
        X, Y = np.meshgrid(xs, ys, indexing="xy")
        self._rough = spec.in_rough(np.column_stack([X.ravel(), Y.ravel()])).reshape(self._rny, self._rnx)

    def on_rough(self, xy=None) -> np.ndarray:
        """Boolean per point (default: per robot) — on rough terrain (raster of ROUGH_CELL m)."""
        xy = self.pos if xy is None else np.atleast_2d(np.asarray(xy, float))
        if self._rough is None:
            return np.zeros(len(xy), bool)
        i = np.clip((xy[:, 0] / ROUGH_CELL).astype(int), 0, self._rnx - 1)
        j = np.clip((xy[:, 1] / ROUGH_CELL).astype(int), 0, self._rny - 1)
        return self._rough[j, i]

    # ------------------------------------------------------------------ build / reset
    def _build_space(self) -> None:
        sp = pymunk.Space()
        sp.gravity = (0.0, 0.0)
        sp.damping = 1.0
        sp.collision_slop = 0.01
        W, H = self.spec.width, self.spec.height
        static = sp.static_body
        walls = [pymunk.Segment(static, a, b, 0.05) for a, b in
                 (((0, 0), (W, 0)), ((W, 0), (W, H)), ((W, H), (0, H)), ((0, H), (0, 0)))]
        for o in self.spec.obstacles:
            poly = Polygon(o)
            if abs(poly.convex_hull.area - poly.area) < 1e-9 * max(poly.area, 1.0):
                walls.append(pymunk.Poly(static, [tuple(map(float, v)) for v in o]))
            else:  # concave: its edges as thin segments
                ring = np.vstack([o, o[:1]])
                walls += [pymunk.Segment(static, tuple(map(float, ring[k])), tuple(map(float, ring[k + 1])), 0.05)
                          for k in range(len(o))]
        for w in walls:
            w.friction = 0.0
            w.elasticity = 0.0
            w.filter = pymunk.ShapeFilter(categories=WALL_CAT)
        sp.add(*walls)
        self.bodies, self.shapes, self.filters = [], [], []
        for i, r in enumerate(self.robots):
            b = pymunk.Body(r.mass, float("inf"))
            b.position = r.position
            s = pymunk.Circle(b, r.radius)
            s.friction = 0.0
            s.elasticity = 0.0
            s.filter = pymunk.ShapeFilter(group=i + 1, categories=ROBOT_CAT)
            sp.add(b, s)
            self.bodies.append(b)
            self.shapes.append(s)
            self.filters.append(pymunk.ShapeFilter(group=i + 1))
        self.space = sp

    def reset(self) -> None:
        """Back to the start: robots at their start poses, full batteries, nothing found."""
        self._build_space()
        n = self.n
        self.time = 0.0
        self.steps = 0
        self.pos = np.array([r.position for r in self.robots], float)
        self.heading = np.array([r.heading for r in self.robots], float)
        self.vel = np.zeros((n, 2))
        self.omega = np.zeros(n)
        self.battery = self.capacity.copy()
        self.alive = np.ones(n, bool)
        self.distance = np.zeros(n)
        self.distance_rough = np.zeros(n)
        self.energy = np.zeros(n)
        self.idle_s = np.zeros(n)
        self.holding = np.full(n, -1, np.int64)
        self.grid = CoverageGrid(self.spec)
        self.victims = self.spec.victims.copy()
        self.found = np.zeros(len(self.victims), bool)
        self.found_time = np.full(len(self.victims), np.nan)
        self.obj_pos = self.spec.objects[:, :2].copy()
        self.obj_mass = self.spec.objects[:, 2].copy()
        self.delivered = np.zeros(len(self.obj_pos), bool)
        self.obj_active = np.ones(len(self.obj_pos), bool)
        self.obj_zone = np.array([self.spec.zone_of(k) for k in range(len(self.obj_pos))], float).reshape(-1, 4)
        self.delivered_time = np.full(len(self.obj_pos), np.nan)
        self.ranges = np.zeros((n, self.max_rays))
        self._contacts: list[list] = [[] for _ in range(n)]
        self.ray_mask = np.arange(self.max_rays)[None, :] < self.n_rays[:, None]
        self.grid.mark(self.pos, self.footprint)
        self._detect()
        self._sense()

    # ------------------------------------------------------------------ queries
    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"no robot named {name!r}; robots: {self.names}") from None

    def comm_links(self) -> np.ndarray:
        """(N, N) direct radio links among live robots."""
        return comm_adjacency(self.pos, self.comm_range, self.alive)

    def comm_groups(self) -> np.ndarray:
        """Multi-hop radio component per robot (-1 for dead robots)."""
        return comm_components(self.pos, self.comm_range, self.alive)

    def can_message(self, i: int, j: int) -> bool:
        """True when a message from robot i reaches robot j (possibly relayed)."""
        g = self.comm_groups()
        return bool(g[i] >= 0 and g[i] == g[j])

    def lifted(self, k: int) -> bool:
        holders = self.holding == k
        return bool(holders.any() and self.payload[holders].sum() >= self.obj_mass[k])

    def in_drop_zone(self, xy) -> np.ndarray:
        x0, y0, x1, y1 = self.spec.drop_zone
        xy = np.atleast_2d(xy)
        return (xy[:, 0] >= x0) & (xy[:, 0] <= x1) & (xy[:, 1] >= y0) & (xy[:, 1] <= y1)

    # ------------------------------------------------------------------ dynamics
    def kill(self, i: int) -> None:
        """Remove robot i from the mission (battery empty or a failure)."""
        if not self.alive[i]:
            return
        self.alive[i] = False
        self.battery[i] = 0.0
        self.holding[i] = -1
        self.vel[i] = 0.0
        self.omega[i] = 0.0
        self.space.remove(self.bodies[i], self.shapes[i])

    def step(self, v, omega, grip=None) -> StepResult:
        """Advance ``dt`` s with forward speeds ``v`` (m/s), yaw rates ``omega`` (rad/s) and
        grips, each of shape (N,). ``grip`` is boolean (hold the nearest free object in reach)
        or integer (the index of the object to hold, -1 for none). Commands of dead robots are
        ignored."""
        n = self.n
        v = np.asarray(v, float).reshape(-1)
        omega = np.asarray(omega, float).reshape(-1)
        if v.shape != (n,) or omega.shape != (n,):
            raise ValueError(f"step needs v and omega of shape ({n},), got {v.shape} and {omega.shape}")
        if not (np.all(np.isfinite(v)) and np.all(np.isfinite(omega))):
            raise ValueError("step commands must be finite (no NaN or inf)")
        if grip is None:
            grip = np.zeros(n, bool)
        grip = np.asarray(grip).reshape(n)
        if grip.dtype.kind in "iu":          # object index to grip (-1: none)
            self._grip_target = grip.astype(np.int64)
            grip = grip >= 0
        else:
            grip = grip.astype(bool)
            self._grip_target = None
        alive = self.alive
        top = self.max_speed
        rough = self.on_rough()
        if rough.any():
            top = np.where(rough, np.maximum(np.minimum(self.rough_speed, top), STUCK_SPEED), top)
        v = np.clip(v, -0.5 * top, top) * alive
        omega = np.clip(omega, -self.turn_rate, self.turn_rate) * alive
        # a team carrying one lifted object moves at its slowest member's speed
        held = self.holding >= 0
        if held.any():
            for k in np.unique(self.holding[held]):
                m = self.holding == k
                cap = top[m].min()
                v[m] = np.clip(v[m], -0.5 * cap, cap)
        dt = self.dt
        self.heading = self.heading + omega * dt
        c, s = np.cos(self.heading), np.sin(self.heading)
        for i in np.flatnonzero(alive):
            vx, vy = float(v[i] * c[i]), float(v[i] * s[i])
            for nx, ny in self._contacts[i]:           # no driving into a touching shape
                into = vx * nx + vy * ny
                if into > 0.0:
                    vx -= into * nx
                    vy -= into * ny
            self.bodies[i].velocity = (vx, vy)
        h = dt / self.substeps
        for _ in range(self.substeps):
            self.space.step(h)
        self._read_contacts()
        new_pos = np.array([b.position for b in self.bodies])
        new_pos[~alive] = self.pos[~alive]
        step_d = np.linalg.norm(new_pos - self.pos, axis=1)
        self.vel = (new_pos - self.pos) / dt
        self.pos = new_pos
        self.omega = omega
        self.distance += step_d
        self.distance_rough += step_d * rough
        self.idle_s += dt * ((step_d < 1e-3) & (np.abs(omega) < 1e-6) & alive)
        # energy
        load = np.zeros(n)
        if held.any():
            for k in np.unique(self.holding[held]):
                m = self.holding == k
                load[m] = self.obj_mass[k] / m.sum() if self.lifted(int(k)) else 0.0
        speed = step_d / dt
        power = (self.idle_w + (self.mass + load) * 9.81 * 0.05 * speed
                 + self.turn_w * np.abs(omega) / self.turn_rate + self.work_w)
        e = np.where(alive, power * dt, 0.0)
        e = np.minimum(e, self.battery)
        self.battery = self.battery - e
        self.energy += e
        died = np.flatnonzero(alive & (self.battery <= 0.0))
        for i in died:
            self.kill(int(i))
        self.time += dt
        self.steps += 1
        new_cells = self.grid.mark(self.pos[self.alive], self.footprint[self.alive])
        found = self._detect()
        delivered = self._grip(grip)
        self._sense()
        return StepResult(new_cells=new_cells, found=found, delivered=delivered, died=died, energy_j=e)

    def _read_contacts(self) -> None:
        """Contact normals (pointing away from each robot) after the last pymunk step."""
        for i, b in enumerate(self.bodies):
            normals: list = []
            if self.alive[i]:
                b.each_arbiter(lambda arb, out=normals: out.append(tuple(arb.contact_point_set.normal)))
            self._contacts[i] = normals

    def _detect(self) -> np.ndarray:
        if not len(self.victims) or self.found.all():
            return np.zeros(0, np.int64)
        d2 = ((self.pos[:, None, :] - self.victims[None, :, :]) ** 2).sum(-1)
        seen = ((d2 <= (self.footprint ** 2)[:, None]) & self.alive[:, None]).any(axis=0) & ~self.found
        idx = np.flatnonzero(seen)
        self.found[idx] = True
        self.found_time[idx] = self.time
        return idx

    def _grip(self, grip: np.ndarray) -> np.ndarray:
        if not len(self.obj_pos):
            return np.zeros(0, np.int64)
        self.holding[~grip | ~self.alive] = -1
        if self._grip_target is not None:          # holding another object than asked: let go
            wrong = (self.holding >= 0) & (self.holding != self._grip_target)
            self.holding[wrong] = -1
        free = ~self.delivered & self.obj_active
        # holders that drifted away let go
        for i in np.flatnonzero(self.holding >= 0):
            k = self.holding[i]
            if np.linalg.norm(self.pos[i] - self.obj_pos[k]) > self.reach[i] + 0.3:
                self.holding[i] = -1
        # new grips: nearest free object within reach
        want = np.flatnonzero(grip & self.alive & (self.holding < 0))
        if want.size and free.any():
            d = np.linalg.norm(self.pos[want, None, :] - self.obj_pos[None, :, :], axis=-1)
            d[:, ~free] = np.inf
            k = d.argmin(axis=1)
            if self._grip_target is not None:
                k = self._grip_target[want]
                k = np.where(k < len(self.obj_pos), k, 0)
            ok = d[np.arange(len(want)), k] <= self.reach[want]
            self.holding[want[ok]] = k[ok]
        delivered = []
        for k in np.unique(self.holding[self.holding >= 0]):
            k = int(k)
            if self.lifted(k):
                self.obj_pos[k] = self.pos[self.holding == k].mean(axis=0)
                x0, y0, x1, y1 = self.obj_zone[k]
                p = self.obj_pos[k]
                if x0 <= p[0] <= x1 and y0 <= p[1] <= y1:
                    self.delivered[k] = True
                    self.delivered_time[k] = self.time
                    self.holding[self.holding == k] = -1
                    delivered.append(k)
        return np.asarray(delivered, np.int64)

    def _sense(self) -> None:
        cast_rays(self.space, self.pos, self.heading, self.rel_angles, self.sensor_range, self.filters,
                  self.alive, self.ranges)
        self.ranges[~self.ray_mask] = np.repeat(self.sensor_range[:, None], self.max_rays, 1)[~self.ray_mask]
