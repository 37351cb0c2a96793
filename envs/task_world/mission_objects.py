"""The map and what the missions act on: obstacles, victims, a coverage grid, objects, a drop zone.

Choices (the seed names the missions, not their mechanics):

- The map is the box ``[0, width] x [0, height]`` (m) with convex or concave polygonal obstacles.
- **Coverage grid**: square cells of ``cell`` m; a cell is *free* when its centre lies outside
  every obstacle; it is *covered* once its centre falls inside a robot's footprint disc
  (radius ``sensor_width / 2``). Coverage = covered free cells / free cells.
- **Victims** are points; one is found when it enters a robot's footprint (a downward-looking
  sensor, so no line-of-sight test).
- **Objects** ``(x, y, mass)``; a robot whose payload is below the mass cannot move it alone,
  but two or more gripping robots whose payloads sum to the mass can (a team lift). An object
  is delivered once it is carried into the drop zone (an axis-aligned box), or into its own
  zone when ``object_zones`` gives one per object (the team mission's carries to several sites).
- **Rough terrain**: ``rough`` polygons (rubble, scree) lie on the ground; robots may drive
  over them at their own rough-terrain speed (:attr:`RobotSpec.rough_speed`), or not at all.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon, box
from shapely.ops import unary_union

__all__ = ["MapSpec", "CoverageGrid", "random_map", "OBJECT_RADIUS"]

OBJECT_RADIUS = 0.3


def _as_points(a, name: str, cols: int) -> np.ndarray:
    try:
        arr = np.asarray(a if a is not None and len(a) else np.zeros((0, cols)), dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"map {name} must be a list of {cols}-number rows") from None
    if arr.ndim != 2 or arr.shape[1] != cols:
        raise ValueError(f"map {name} must be rows of {cols} numbers, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"map {name} must be finite")
    return arr.reshape(-1, cols)


def _polygons(rings, what: str) -> tuple:
    """Validated simple polygons (each ``(K, 2)`` vertices, m)."""
    out = []
    for k, o in enumerate(rings):
        v = np.asarray(o, dtype=float)
        if v.ndim != 2 or v.shape[1] != 2 or len(v) < 3 or not np.all(np.isfinite(v)):
            raise ValueError(f"map {what} {k} must be >= 3 finite [x, y] vertices")
        p = Polygon(v)
        if not p.is_valid or p.area <= 0:
            raise ValueError(f"map {what} {k} is not a simple polygon: {shapely.is_valid_reason(p)}")
        out.append(v)
    return tuple(out)


@dataclass(frozen=True)
class MapSpec:
    """A bounded 2-D map. Units m (and kg for object masses).

    obstacles: polygons ``[[x, y], ...]``; victims ``(K, 2)``; objects ``(K, 3)`` = x, y, mass;
    drop_zone ``(x0, y0, x1, y1)``; cell: coverage grid cell size; rough: rough-terrain
    polygons ``[[x, y], ...]``; object_zones ``(K, 4)``: each object's own delivery box
    ``x0, y0, x1, y1`` (empty: every object goes to the drop zone).
    """

    width: float = 30.0
    height: float = 30.0
    obstacles: tuple = ()
    victims: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    objects: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    drop_zone: tuple[float, float, float, float] = (0.0, 0.0, 3.0, 3.0)
    cell: float = 0.5
    rough: tuple = ()
    object_zones: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))

    def __post_init__(self) -> None:
        for f in ("width", "height", "cell"):
            v = float(getattr(self, f))
            if not np.isfinite(v) or v <= 0:
                raise ValueError(f"map {f} must be a finite positive number of metres, got {getattr(self, f)!r}")
            object.__setattr__(self, f, v)
        if self.cell > min(self.width, self.height) / 2:
            raise ValueError(f"map cell {self.cell} m is too coarse for a {self.width} x {self.height} m map")
        object.__setattr__(self, "obstacles", _polygons(self.obstacles, "obstacle"))
        object.__setattr__(self, "victims", _as_points(self.victims, "victims", 2))
        objs = _as_points(self.objects, "objects", 3)
        if np.any(objs[:, 2] <= 0):
            raise ValueError("map object masses (third column) must be > 0 kg")
        object.__setattr__(self, "objects", objs)
        dz = tuple(float(c) for c in self.drop_zone)
        if len(dz) != 4 or not (dz[0] < dz[2] and dz[1] < dz[3]):
            raise ValueError(f"map drop_zone must be [x0, y0, x1, y1] with x0 < x1, y0 < y1, got {self.drop_zone!r}")
        object.__setattr__(self, "drop_zone", dz)
        object.__setattr__(self, "rough", _polygons(self.rough, "rough region"))
        zones = _as_points(self.object_zones, "object_zones", 4)
        if len(zones) and len(zones) != len(objs):
            raise ValueError(f"map object_zones must give one box per object ({len(objs)}), got {len(zones)}")
        if np.any(zones[:, 0] >= zones[:, 2]) or np.any(zones[:, 1] >= zones[:, 3]):
            raise ValueError("map object_zones rows must be x0, y0, x1, y1 with x0 < x1 and y0 < y1")
        object.__setattr__(self, "object_zones", zones)

    @property
    def bounds_polygon(self) -> Polygon:
        return box(0.0, 0.0, self.width, self.height)

    def obstacle_union(self):
        """All obstacles as one shapely geometry (empty polygon when none)."""
        if not self.obstacles:
            return Polygon()
        return unary_union([Polygon(o) for o in self.obstacles])

    def free_space(self, clearance: float = 0.0):
        """The map minus obstacles grown by ``clearance`` m (and walls shrunk by it)."""
        inner = self.bounds_polygon.buffer(-clearance) if clearance > 0 else self.bounds_polygon
        obs = self.obstacle_union()
        if clearance > 0 and not obs.is_empty:
            obs = obs.buffer(clearance)
        return inner.difference(obs)

    def rough_union(self):
        """All rough-terrain regions as one shapely geometry (empty polygon when none)."""
        if not self.rough:
            return Polygon()
        return unary_union([Polygon(o) for o in self.rough])

    def in_rough(self, xy) -> np.ndarray:
        """Boolean per point: on rough terrain."""
        xy = np.atleast_2d(np.asarray(xy, dtype=float))
        if not self.rough:
            return np.zeros(len(xy), bool)
        return shapely.contains_xy(self.rough_union(), xy[:, 0], xy[:, 1])

    def zone_of(self, k: int) -> tuple[float, float, float, float]:
        """Delivery box of object ``k`` (its own zone, else the drop zone)."""
        if len(self.object_zones):
            return tuple(float(c) for c in self.object_zones[k])
        return self.drop_zone

    def in_obstacle(self, xy, clearance: float = 0.0) -> np.ndarray:
        """Boolean per point: inside an obstacle grown by ``clearance`` or outside the map."""
        xy = np.atleast_2d(np.asarray(xy, dtype=float))
        out = (xy[:, 0] < clearance) | (xy[:, 1] < clearance) | \
              (xy[:, 0] > self.width - clearance) | (xy[:, 1] > self.height - clearance)
        obs = self.obstacle_union()
        if obs.is_empty:
            return out
        if clearance > 0:
            obs = obs.buffer(clearance)
        return out | shapely.contains_xy(obs, xy[:, 0], xy[:, 1])

    def to_json(self) -> dict:
        return {"width": self.width, "height": self.height, "cell": self.cell,
                "obstacles": [o.tolist() for o in self.obstacles], "victims": self.victims.tolist(),
                "objects": self.objects.tolist(), "drop_zone": list(self.drop_zone),
                **({"rough": [o.tolist() for o in self.rough]} if self.rough else {}),
                **({"object_zones": self.object_zones.tolist()} if len(self.object_zones) else {})}


class CoverageGrid:
    """Covered/free cells of a :class:`MapSpec` (row = y index, column = x index)."""

    def __init__(self, spec: MapSpec) -> None:
        self.cell = spec.cell
        self.nx = int(np.ceil(spec.width / spec.cell))
        self.ny = int(np.ceil(spec.height / spec.cell))
        self.xs = (np.arange(self.nx) + 0.5) * spec.cell
        self.ys = (np.arange(self.ny) + 0.5) * spec.cell
        X, Y = np.meshgrid(self.xs, self.ys, indexing="xy")
        self.centres = np.stack([X.ravel(), Y.ravel()], axis=1)
        obs = spec.obstacle_union()
        blocked = np.zeros(self.nx * self.ny, bool) if obs.is_empty else \
            shapely.contains_xy(obs, self.centres[:, 0], self.centres[:, 1])
        self.free = ~blocked.reshape(self.ny, self.nx)
        self.covered = np.zeros((self.ny, self.nx), bool)
        self.n_free = int(self.free.sum())

    def reset(self) -> None:
        self.covered[:] = False

    def mark(self, xy: np.ndarray, radius: np.ndarray) -> int:
        """Mark cells whose centre is within ``radius[i]`` of ``xy[i]``; return new free cells."""
        before = int((self.covered & self.free).sum())
        c = self.cell
        for (x, y), r in zip(xy, radius):
            i0 = max(int((x - r) / c), 0)
            i1 = min(int((x + r) / c) + 1, self.nx)
            j0 = max(int((y - r) / c), 0)
            j1 = min(int((y + r) / c) + 1, self.ny)
            if i0 >= i1 or j0 >= j1:
                continue
            dx = self.xs[i0:i1] - x
            dy = self.ys[j0:j1] - y
            self.covered[j0:j1, i0:i1] |= (dy[:, None] ** 2 + dx[None, :] ** 2) <= r * r
        return int((self.covered & self.free).sum()) - before

    def fraction(self) -> float:
        """Covered free cells / free cells."""
        return float((self.covered & self.free).sum()) / max(self.n_free, 1)

    def fraction_in(self, mask: np.ndarray) -> float:
        """Covered fraction of the free cells selected by boolean ``mask`` (ny, nx)."""
        m = mask & self.free
        return float((self.covered & m).sum()) / max(int(m.sum()), 1)

    def mask_of(self, geom) -> np.ndarray:
        """(ny, nx) boolean: cell centres inside a shapely geometry."""
        if geom is None or geom.is_empty:
            return np.zeros((self.ny, self.nx), bool)
        return shapely.contains_xy(geom, self.centres[:, 0], self.centres[:, 1]).reshape(self.ny, self.nx)


def random_map(rng: np.random.Generator, *, width: float = 30.0, height: float = 30.0, n_obstacles: int = 4,
               n_victims: int = 6, n_objects: int = 0, heavy_fraction: float = 0.3, light_mass: float = 5.0,
               heavy_mass: float = 25.0, keep_clear=(), clear_radius: float = 3.0,
               drop_zone=(0.0, 0.0, 3.0, 3.0), cell: float = 0.5, obstacle_size=(2.0, 5.0),
               fixed_obstacles=()) -> MapSpec:
    """A map with rectangular obstacles, victims and objects drawn from ``rng`` (m, kg).

    ``fixed_obstacles`` (polygons) are part of the map from the start. Drawn obstacles avoid
    them, the discs of ``clear_radius`` around ``keep_clear`` points (robot starts) and the drop
    zone; victims and objects are placed in free space at least 1 m from every obstacle.
    """
    dz = box(*drop_zone).buffer(1.0)
    keep = [shapely.geometry.Point(p).buffer(clear_radius) for p in keep_clear]
    fixed = [np.asarray(o, float) for o in fixed_obstacles]
    obstacles: list = list(fixed)
    tries = 0
    while len(obstacles) < len(fixed) + n_obstacles and tries < 200 * max(n_obstacles, 1):
        tries += 1
        w, h = rng.uniform(*obstacle_size, size=2)
        x = rng.uniform(1.0, width - 1.0 - w)
        y = rng.uniform(1.0, height - 1.0 - h)
        r = box(x, y, x + w, y + h)
        if r.intersects(dz) or any(r.intersects(k) for k in keep) or \
                any(r.buffer(1.0).intersects(Polygon(o)) for o in obstacles):
            continue
        obstacles.append(np.asarray(r.exterior.coords)[:-1])
    free = box(1.0, 1.0, width - 1.0, height - 1.0)
    if obstacles:
        free = free.difference(unary_union([Polygon(o) for o in obstacles]).buffer(1.0))
    free = free.difference(dz)

    def sample(n):
        pts = []
        x0, y0, x1, y1 = free.bounds
        while len(pts) < n:
            p = rng.uniform([x0, y0], [x1, y1])
            if free.contains(shapely.geometry.Point(p)):
                pts.append(p)
        return np.asarray(pts).reshape(-1, 2)

    victims = sample(n_victims)
    objs = sample(n_objects)
    heavy = rng.random(n_objects) < heavy_fraction
    masses = np.where(heavy, heavy_mass, light_mass)
    return MapSpec(width=width, height=height, obstacles=tuple(obstacles), victims=victims,
                   objects=np.column_stack([objs, masses]) if n_objects else np.zeros((0, 3)),
                   drop_zone=tuple(drop_zone), cell=cell)


def polygons_of(geom) -> list[Polygon]:
    """The polygons of a shapely geometry (Polygon, MultiPolygon or collection)."""
    if geom is None or geom.is_empty:
        return []
    if isinstance(geom, Polygon):
        return [geom]
    if isinstance(geom, MultiPolygon):
        return list(geom.geoms)
    return [g for g in getattr(geom, "geoms", []) if isinstance(g, Polygon) and not g.is_empty]
