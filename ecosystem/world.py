"""The arena of the ecosystem: a pybullet DIRECT world with walls, obstacles, optional rough
ground (rubble tiles, or a ``GEOM_HEIGHTFIELD`` of :mod:`modules.terrain` drawn from the run's
seed when ``arena.rough_rms > 0``: the same ground as the walker measurement of the team
mission) and energy sources that deplete as robots feed and regrow.

The layout (obstacle, rubble and source positions) is drawn once from the run's generator and
kept as arrays, so the arena can be rebuilt identically (after a checkpoint) with
:meth:`Arena.build`. Static bodies are created in a fixed order: walls, obstacles, rubble,
sources. Sources are posts (cylinders 0.06 m radius, 0.2 m high) so that the heads' range
sensors see them; a robot feeds when its head is within ``radius`` of a post's axis.

Feeding (choice): each tick a source offers ``min(stock, feed_rate * dt * eaters)``; the robots
within range split it equally, limited by their free battery capacity; the stock then regrows
by ``regrow * dt`` up to ``capacity``. Only this energy enters the ecosystem.
"""

from __future__ import annotations

import numpy as np
import pybullet as pb

from ecosystem.settings import ArenaSettings, SourceSettings
from modules.phenotype import World

__all__ = ["Arena", "feed", "POST_RADIUS", "POST_HEIGHT"]

POST_RADIUS = 0.06
POST_HEIGHT = 0.2
WALL_THICKNESS = 0.1


class Arena:
    """Layout and state of the arena (positions in m; ``stock`` J per source)."""

    def __init__(self, arena: ArenaSettings, sources: SourceSettings,
                 rng: np.random.Generator | None = None, *, layout: dict | None = None) -> None:
        self.cfg = arena
        self.src = sources
        if layout is not None:
            self.obstacles = np.asarray(layout["obstacles"], dtype=float).reshape(-1, 3)
            self.rubble = np.asarray(layout["rubble"], dtype=float).reshape(-1, 3)
            self.sources = np.asarray(layout["sources"], dtype=float).reshape(-1, 2)
            self.stock = np.asarray(layout["stock"], dtype=float).copy()
            self.terrain_seed = int(layout.get("terrain_seed", 0))
        else:
            if rng is None:
                raise ValueError("Arena needs an rng or a saved layout")
            self._draw(rng)
        self.bodies: list[int] = []

    def _draw(self, rng: np.random.Generator) -> None:
        half = self.cfg.size / 2 - 0.4
        placed: list[tuple[float, float, float]] = []   # x, y, clearance radius

        def spot(clear: float) -> tuple[float, float]:
            for _ in range(200):
                x, y = rng.uniform(-half, half, 2)
                if all(np.hypot(x - px, y - py) > clear + pr for px, py, pr in placed):
                    return float(x), float(y)
            return float(x), float(y)

        srcs = []
        for _ in range(self.src.count):
            x, y = spot(self.src.radius + 0.3)
            placed.append((x, y, self.src.radius + 0.3))
            srcs.append((x, y))
        obs = []
        for _ in range(self.cfg.obstacles):
            x, y = spot(self.cfg.obstacle_size)
            placed.append((x, y, self.cfg.obstacle_size))
            obs.append((x, y, float(rng.uniform(0, np.pi / 2))))
        rub = []
        h = self.cfg.size / 2 - WALL_THICKNESS
        for _ in range(self.cfg.rubble):
            x, y = rng.uniform(-h + 0.15, h - 0.15, 2)
            rub.append((float(x), float(y), float(rng.uniform(0.3, 1.0) * self.cfg.rubble_height)))
        self.sources = np.asarray(srcs, dtype=float).reshape(-1, 2)
        self.obstacles = np.asarray(obs, dtype=float).reshape(-1, 3)
        self.rubble = np.asarray(rub, dtype=float).reshape(-1, 3)
        self.stock = np.full(len(self.sources), float(self.src.capacity))
        # the heightfield's seed (drawn only for rough ground, so flat runs keep their stream)
        self.terrain_seed = int(rng.integers(2 ** 31)) if self.cfg.rough_rms > 0 else 0

    def layout(self) -> dict:
        """The arena's arrays (for a checkpoint)."""
        return {"obstacles": self.obstacles.copy(), "rubble": self.rubble.copy(),
                "sources": self.sources.copy(), "stock": self.stock.copy(),
                "terrain_seed": self.terrain_seed}

    def build(self, world: World) -> None:
        """Create the static bodies in ``world`` (walls, obstacles, rubble, posts)."""
        c = world.client
        s, t, hgt = self.cfg.size, WALL_THICKNESS, self.cfg.wall_height

        def box(half, pos, yaw=0.0, rgba=(0.5, 0.5, 0.55, 1)):
            col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=c)
            vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=rgba,
                                       physicsClientId=c)
            b = pb.createMultiBody(0, col, vis, pos, pb.getQuaternionFromEuler([0, 0, yaw]),
                                   physicsClientId=c)
            pb.changeDynamics(b, -1, lateralFriction=self.cfg.friction, physicsClientId=c)
            self.bodies.append(b)

        self.bodies = []
        for sx, sy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            half = [t / 2, s / 2 + t, hgt / 2] if sx else [s / 2 + t, t / 2, hgt / 2]
            box(half, [sx * (s / 2 + t / 2), sy * (s / 2 + t / 2), hgt / 2])
        o = self.cfg.obstacle_size / 2
        for x, y, yaw in self.obstacles:
            box([o, o, 0.1], [x, y, 0.1], yaw, (0.4, 0.35, 0.3, 1))
        for x, y, z in self.rubble:
            box([0.12, 0.12, z / 2], [x, y, z / 2], 0.0, (0.5, 0.55, 0.45, 1))
        for x, y in self.sources:
            col = pb.createCollisionShape(pb.GEOM_CYLINDER, radius=POST_RADIUS,
                                          height=POST_HEIGHT, physicsClientId=c)
            vis = pb.createVisualShape(pb.GEOM_CYLINDER, radius=POST_RADIUS, length=POST_HEIGHT,
                                       rgbaColor=(0.2, 0.8, 0.2, 1), physicsClientId=c)
            self.bodies.append(pb.createMultiBody(0, col, vis, [x, y, POST_HEIGHT / 2],
                                                  physicsClientId=c))

    def inside(self, xy: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Whether points ``(N, 2)`` lie inside the walls with ``margin`` m to spare."""
        h = self.cfg.size / 2 - margin
        xy = np.asarray(xy).reshape(-1, 2)
        return (np.abs(xy) <= h).all(axis=1)

    def free_spot(self, rng: np.random.Generator, others: np.ndarray, near: np.ndarray | None = None,
                  clearance: float = 0.45) -> tuple[float, float]:
        """A point on the floor away from obstacles, posts and ``others`` ``(M, 2)``; near
        ``near`` (within 1 m) when given. Falls back to the last try."""
        h = self.cfg.size / 2 - 0.35
        blocked = [(x, y, self.cfg.obstacle_size * 0.75 + clearance * 0.5)
                   for x, y, _ in self.obstacles]
        blocked += [(x, y, POST_RADIUS + clearance * 0.6) for x, y in self.sources]
        blocked += [(x, y, clearance) for x, y in np.asarray(others).reshape(-1, 2)]
        for _ in range(100):
            if near is not None:
                p = np.asarray(near, dtype=float) + rng.uniform(-1.0, 1.0, 2)
                p = np.clip(p, -h, h)
            else:
                p = rng.uniform(-h, h, 2)
            if all(np.hypot(p[0] - x, p[1] - y) > r for x, y, r in blocked):
                break
        return float(p[0]), float(p[1])


def feed(stock: np.ndarray, sources: np.ndarray, heads: np.ndarray, room: np.ndarray,
         cfg: SourceSettings, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """One tick of feeding and regrowth; see the module docstring.

    stock: ``(S,)`` J; sources: ``(S, 2)`` m; heads: ``(N, 2)`` head positions, m; room:
    ``(N,)`` J of free battery. Returns (energy gained ``(N,)`` J, new stock ``(S,)``)."""
    n = len(heads)
    gain = np.zeros(n)
    stock = np.asarray(stock, dtype=float).copy()
    if n and len(sources):
        d = np.linalg.norm(heads[:, None, :] - sources[None, :, :], axis=2)     # (N, S)
        near = d <= cfg.radius
        # each robot eats at its nearest source in range
        nearest = np.where(near, d, np.inf).argmin(axis=1)
        eating = near.any(axis=1)
        for s in range(len(sources)):
            who = np.flatnonzero(eating & (nearest == s))
            if not len(who):
                continue
            offer = min(stock[s], cfg.feed_rate * dt * len(who))
            share = np.minimum(offer / len(who), room[who])
            gain[who] = share
            stock[s] -= share.sum()
    stock = np.minimum(stock + cfg.regrow * dt, cfg.capacity)
    return gain, stock
