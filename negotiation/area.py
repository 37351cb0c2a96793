"""Area task (search and rescue, mapping): a region split into parallel strips.

Choices (the slides show areas split by vertices, Fig. 1a; the issue allows cut parameters):

- **The region** is a polygon, optionally *with holes* (obstacles: the free space of a map), or
  a MultiPolygon of such polygons (free space cut into components, e.g. by obstacles touching
  the border). It is given as an exterior ring ``[[x, y], ...]`` plus ``holes=[ring, ...]``, or
  as a shapely Polygon / MultiPolygon. Only the region itself is priced as area: holes and the
  gaps between components hold no work.
- **Offers are cut parameters** (:mod:`negotiation.sweep`): a sweep angle ``theta`` in
  [0, 2π), area fractions ``f_i`` and order keys. The region is cut by R - 1 lines
  perpendicular to ``u = (cos θ, sin θ)``; the piece between consecutive cuts goes to the
  next seat in key order (with holes or several components a piece may have several parts).
  Strips keep every offer a disjoint cover (checked with shapely in the tests), and are what a
  lawn-mower coverage pattern sweeps anyway.
- **Exact dims**: cut offsets come from the exact area of the region on one side of a line,
  computed for a whole population at once with Green's theorem on the clipped edges of every
  ring (exteriors counter-clockwise, holes clockwise, so holes subtract; origin moved onto the
  cut line, so the cut segments contribute nothing). Between consecutive projections of *any*
  ring vertex the chord length is linear in the offset (a sum of linear pieces, one per
  crossing edge), so the area below is quadratic there and is inverted interval by interval.
  So dim(T_i) = f_i · area(T) to ~1e-9 relative.
- **Elements**: a square grid of about ``n_samples`` points inside the region (never in a
  hole), each weighing area / M. Overlaps between offers and the travel distance to a strip
  (nearest grid point) come from them — accurate to about one grid spacing ``sqrt(area / M)``.
- **Utility inputs**: reward = ``value_per_m2`` × area; sweep = area (coverage time
  area / (speed · sensor_width)); travel = distance from the robot to the nearest element of
  its strip (elements lie in the free region only): straight-line by default, or the public
  ``travel_metric(position, points) -> (M,) m`` given to the task (e.g. geodesic distances
  around a map's obstacles; a non-finite or shorter-than-straight answer falls back to the
  straight line), cached per position. Lane turns depend on the robot's private sensor width, so they are not in
  ``path_m``; :meth:`AreaTask.lane_extent` gives the public part of that price (the strip's
  extent across its lanes, m). With ``lanes=True`` (the mission, whose executor drives
  boustrophedon lanes) :meth:`AreaTask.part_stats` states it as ``PartStats.lane_extent_m``, and
  each robot prices its lane count, lane links and turns privately
  (:func:`agents.utility.evaluate_part`); the default ``False`` keeps the plain swath price.
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon

from agents.utility import PartStats
from negotiation.sweep import SweepTask

__all__ = ["AreaTask", "area_below"]

_ALLOWED = ("an exterior ring [[x, y], ...] (>= 3 finite vertices, simple, positive area) with optional "
            "holes=[ring, ...] strictly inside it and not overlapping each other, or a valid shapely "
            "Polygon / MultiPolygon")


def area_below(edges_a: np.ndarray, edges_b: np.ndarray, u: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Area (m^2) of the region with directed edges ``a -> b`` (E, 2) in the half-plane
    ``p·u <= s``, for K lines at once (``u`` (K, 2) unit vectors, ``s`` (K,)).

    The edges may come from several closed rings: exteriors counter-clockwise, holes clockwise
    (holes then subtract). Green's theorem: area = ½ Σ cross(a', b') over the edges clipped to
    the half-plane, in a frame whose origin lies on the line (the cut segments then add zero).
    """
    o = s[:, None] * u                                  # (K, 2) a point on each line
    a = edges_a[None, :, :] - o[:, None, :]             # (K, E, 2)
    b = edges_b[None, :, :] - o[:, None, :]
    da = np.einsum("ked,kd->ke", a, u)
    db = np.einsum("ked,kd->ke", b, u)
    denom = da - db
    t = np.where(np.abs(denom) > 0, da / np.where(np.abs(denom) > 0, denom, 1.0), 0.0)
    p = a + t[..., None] * (b - a)
    a2 = np.where((da <= 0)[..., None], a, p)
    b2 = np.where((db <= 0)[..., None], b, p)
    cross = a2[..., 0] * b2[..., 1] - a2[..., 1] * b2[..., 0]
    cross = np.where((da > 0) & (db > 0), 0.0, cross)
    return 0.5 * cross.sum(axis=1)


def _ring(v, what: str) -> np.ndarray:
    try:
        r = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a list of [x, y] pairs of numbers; allowed: {_ALLOWED}") from None
    if r.ndim != 2 or r.shape[1] != 2 or len(r) < 3:
        raise ValueError(f"{what} must be >= 3 [x, y] vertices, got shape {r.shape}")
    if not np.all(np.isfinite(r)):
        raise ValueError(f"{what} vertices must be finite")
    p = Polygon(r)
    if not p.is_valid or p.area <= 0:
        raise ValueError(f"{what} must be simple with positive area: {shapely.is_valid_reason(p)}")
    return r


def _region(polygon, holes) -> Polygon | MultiPolygon:
    """The validated region (see the module docstring for what is allowed)."""
    if isinstance(polygon, shapely.Geometry):
        if holes is not None and len(holes):
            raise ValueError("area holes go either inside the shapely polygon or in holes= with a ring, not both")
        if not isinstance(polygon, (Polygon, MultiPolygon)):
            raise ValueError(f"area region must be a Polygon or MultiPolygon, got {polygon.geom_type}; allowed: {_ALLOWED}")
        if polygon.is_empty or not np.all(np.isfinite(shapely.get_coordinates(polygon))):
            raise ValueError("area region must be non-empty with finite vertices")
        if not polygon.is_valid or polygon.area <= 0:
            raise ValueError(f"area region must be valid with positive area: {shapely.is_valid_reason(polygon)}")
        return polygon
    ext = _ring(polygon, "area polygon")
    if holes is None or len(holes) == 0:
        return Polygon(ext)
    if isinstance(holes, np.ndarray) and holes.ndim == 2:
        raise ValueError("area holes must be a list of rings [[[x, y], ...], ...], got a single ring")
    shell = Polygon(ext)
    rings = []
    for k, h in enumerate(holes):
        r = _ring(h, f"area hole {k}")
        hp = Polygon(r)
        if not shell.contains(hp):
            raise ValueError(f"area hole {k} is not strictly inside the exterior ring; allowed: {_ALLOWED}")
        if hp.boundary.intersection(shell.boundary).length > 0:
            raise ValueError(f"area hole {k} shares an edge with the exterior ring (touching at single points "
                             f"is allowed; cut such an obstacle out of the exterior instead)")
        rings.append(r)
    poly = Polygon(ext, rings)
    if not poly.is_valid:
        raise ValueError(f"area holes must not overlap each other: {shapely.is_valid_reason(poly)}; allowed: {_ALLOWED}")
    return poly


def _components(geom) -> list[Polygon]:
    return [geom] if isinstance(geom, Polygon) else [g for g in geom.geoms if not g.is_empty]


class AreaTask(SweepTask):
    """A region (m) split into strips: ``polygon`` an exterior ring [[x, y], ...] with optional
    ``holes`` [ring, ...], or a shapely Polygon (holes included) / MultiPolygon."""

    type = "area"
    dim_unit = "m^2"
    phi_range = (0.0, 2.0 * np.pi)
    #: most (line, edge) pairs one ``area_below`` call holds in memory (chunked beyond)
    _chunk = 2_000_000
    #: largest bounding-box area / region area: the element grid covers the bounding box with
    #: about ``n_samples * ratio`` cells, so a long diagonal sliver is refused, not sampled
    max_box_ratio = 400

    def __init__(self, polygon, *, holes=None, value_per_m2: float = 1.0, deadline_s: float | None = None,
                 horizon_s: float | None = None, n_samples: int = 1600, travel_metric=None,
                 lanes: bool = False, sweep_angles=None) -> None:
        super().__init__(deadline_s=deadline_s, horizon_s=horizon_s)
        if not isinstance(lanes, (bool, np.bool_)):
            raise ValueError(f"area lanes must be true or false, got {lanes!r}")
        self.lanes = bool(lanes)
        if sweep_angles is not None:
            try:
                ang = np.mod(np.asarray(sweep_angles, dtype=float).reshape(-1), 2 * np.pi)
            except (TypeError, ValueError):
                raise ValueError(f"area sweep_angles must be a list of angles (rad), got {sweep_angles!r}") from None
            if not len(ang) or not np.all(np.isfinite(ang)):
                raise ValueError(f"area sweep_angles must be a non-empty list of finite angles (rad), got {sweep_angles!r}")
            sweep_angles = np.unique(ang)
        self.sweep_angles = sweep_angles
        if isinstance(polygon, (list, tuple)) and polygon and isinstance(polygon[0], dict):
            polygon = _from_json_components(polygon)
        region = _region(polygon, holes)
        if not (np.isfinite(value_per_m2) and value_per_m2 >= 0):
            raise ValueError(f"value_per_m2 must be finite and >= 0, got {value_per_m2}")
        if int(n_samples) < 16:
            raise ValueError(f"n_samples must be >= 16, got {n_samples}")
        comps = [shapely.geometry.polygon.orient(p, 1.0) for p in _components(region)]
        self.polygon = comps[0] if isinstance(region, Polygon) else MultiPolygon(comps)
        self.value_per_m2 = float(value_per_m2)
        if travel_metric is not None and not callable(travel_metric):
            raise ValueError(f"travel_metric must be a function (position, points) -> distances, got {travel_metric!r}")
        self.travel_metric = travel_metric
        self._dist_cache: dict = {}
        ea, eb = [], []
        for p in comps:                      # exteriors counter-clockwise, holes clockwise
            for ring in [p.exterior, *p.interiors]:
                r = np.asarray(ring.coords)[:-1]
                ea.append(r)
                eb.append(np.roll(r, -1, axis=0))
        self._ea = np.concatenate(ea)
        self._eb = np.concatenate(eb)
        self._area = float(self.polygon.area)
        h = np.sqrt(self._area / int(n_samples))
        x0, y0, x1, y1 = self.polygon.bounds
        box = (x1 - x0) * (y1 - y0)
        if not box <= self.max_box_ratio * self._area:  # the grid below would not fit in memory
            raise ValueError(f"area region is too thin for its bounding box: {self._area:.6g} m² "
                             f"inside a {box:.6g} m² box (at most {self.max_box_ratio} times "
                             "the area); split it into several regions")
        gx = np.arange(x0 + h / 2, x1, h)
        gy = np.arange(y0 + h / 2, y1, h)
        G = np.stack(np.meshgrid(gx, gy, indexing="xy"), axis=-1).reshape(-1, 2)
        inside = shapely.contains_xy(self.polygon, G[:, 0], G[:, 1])
        pts = G[inside]
        if len(pts) == 0:
            pts = np.asarray(self.polygon.representative_point().coords)
        self.points = pts
        self.spacing = float(h)
        self._weights = np.full(len(pts), self._area / len(pts))

    @property
    def holes(self) -> list[np.ndarray]:
        """The interior rings (m) of every component, clockwise."""
        return [np.asarray(r.coords)[:-1] for p in _components(self.polygon) for r in p.interiors]

    def total(self) -> float:
        return self._area

    @property
    def element_weights(self) -> np.ndarray:
        return self._weights

    def _unit(self, X: np.ndarray) -> np.ndarray:
        th = X[:, 0]
        return np.stack([np.cos(th), np.sin(th)], axis=1)

    def _area_below(self, u: np.ndarray, s: np.ndarray) -> np.ndarray:
        step = max(1, self._chunk // max(len(self._ea), 1))
        if len(s) <= step:
            return area_below(self._ea, self._eb, u, s)
        return np.concatenate([area_below(self._ea, self._eb, u[k:k + step], s[k:k + step])
                               for k in range(0, len(s), step)])

    def cut_offsets(self, X, R: int) -> np.ndarray:
        """``(pop, R - 1)`` offsets s (m along u) of the inner cuts, exactly (read-only array).

        Between consecutive projections of the vertices of all rings the area below a cut is
        quadratic in s (the chord length is linear there), so it is sampled at every vertex
        level and midpoint, and each target area is found by solving that interval's quadratic.
        The same population asked twice in a row (travel, then lane extent) is solved once.
        """
        X = np.ascontiguousarray(np.atleast_2d(X), dtype=float)
        key = (R, X.shape, X.tobytes())
        cache = getattr(self, "_cut_cache", None)
        if cache is not None and cache[0] == key:
            return cache[1]
        cuts = self._cut_offsets(X, R)
        cuts.setflags(write=False)
        self._cut_cache = (key, cuts)
        return cuts

    def _cut_offsets(self, X: np.ndarray, R: int) -> np.ndarray:
        u = self._unit(X)
        c = self.cumulative(X, R)[:, 1:-1]                   # (pop, R-1) target fractions
        pop, k = c.shape
        if k == 0:
            return np.zeros((pop, 0))
        V = len(self._ea)
        sb = np.sort(u @ self._ea.T, axis=1)                 # (pop, V) breakpoints
        sm = 0.5 * (sb[:, 1:] + sb[:, :-1])                  # (pop, V-1) midpoints
        levels = np.concatenate([sb, sm], axis=1)
        A = self._area_below(np.repeat(u, 2 * V - 1, axis=0), levels.ravel()).reshape(pop, 2 * V - 1)
        Ab, Am = A[:, :V], A[:, V:]
        Ab[:, 0], Ab[:, -1] = 0.0, self._area
        Ab = np.maximum.accumulate(Ab, axis=1)               # monotone against rounding
        a = c * self._area                                   # (pop, k)
        j = np.clip((Ab[:, None, :] < a[:, :, None]).sum(axis=2) - 1, 0, V - 2)
        s0 = np.take_along_axis(sb, j, 1)
        h = np.take_along_axis(sb, j + 1, 1) - s0
        A0 = np.take_along_axis(Ab, j, 1)
        A1 = np.take_along_axis(Ab, j + 1, 1)
        AM = np.take_along_axis(Am, j, 1)
        hs = np.where(h > 0, h, 1.0)
        cq = 2.0 * (A1 - 2.0 * AM + A0) / hs**2
        b = (A1 - A0) / hs - cq * hs
        q = np.maximum(a - A0, 0.0)
        den = b + np.sqrt(np.maximum(b * b + 4.0 * cq * q, 0.0))
        t = np.where(den > 0, 2.0 * q / np.where(den > 0, den, 1.0), 0.0)
        t = np.where(h > 0, np.clip(t, 0.0, h), 0.0)
        return s0 + t

    def canonical(self, raw, R: int, pin=None, shares=None) -> np.ndarray:
        """As :meth:`SweepTask.canonical`; with ``sweep_angles`` the angle snaps to the nearest
        allowed one (public: a mission may sweep along its map's axes only)."""
        X = super().canonical(raw, R, pin, shares)
        if self.sweep_angles is not None:
            d = np.abs(np.angle(np.exp(1j * (X[:, :1] - self.sweep_angles[None, :]))))
            X[:, 0] = self.sweep_angles[np.argmin(d, axis=1)]
        return X

    def _element_coords(self, X, R):
        X = np.ascontiguousarray(np.atleast_2d(X), dtype=float)
        key = (R, X.shape, X.tobytes())
        cache = getattr(self, "_coords_cache", None)
        if cache is not None and cache[0] == key:        # one population asked by several stats
            return cache[1]
        u = self._unit(X)
        coords = u @ self.points.T
        coords.setflags(write=False)
        out = (coords, self.cut_offsets(X, R))
        self._coords_cache = (key, out)
        return out

    def part_stats(self, X, R: int, i: int, position) -> PartStats:
        X = np.atleast_2d(X)
        d = self.dims(X, R)[:, i]
        zero = np.zeros(len(X))
        travel = self._travel(X, R, i, position, self.points, self.element_distances(position))
        extent = self.lane_extent(X, R, i) if self.lanes else None
        return PartStats(dim=d, reward=self.value_per_m2 * d, travel_m=travel, path_m=zero, sweep_m2=d,
                         lane_extent_m=extent)

    def element_distances(self, position) -> np.ndarray:
        """``(M,)`` travel distance (m) from ``position`` to every element (see module docstring)."""
        key = (float(position[0]), float(position[1]))
        if key not in self._dist_cache:
            p = np.asarray(key)
            d = np.hypot(self.points[:, 0] - p[0], self.points[:, 1] - p[1])
            if self.travel_metric is not None:
                g = np.asarray(self.travel_metric(p, self.points), dtype=float).reshape(-1)
                if g.shape == d.shape:
                    d = np.where(np.isfinite(g), np.maximum(g, d), d)
            if len(self._dist_cache) >= 64:
                self._dist_cache.clear()
            self._dist_cache[key] = d
        return self._dist_cache[key]

    def lane_extent(self, X, R: int, i: int) -> np.ndarray:
        """``(pop,)`` extent (m) of part i across its coverage lanes; 0 for empty parts.

        The executor (:func:`envs.task_world.executors.boustrophedon`) runs lanes along the
        longer side of a part, so the lanes stack across the shorter one: this is
        ``min(width along u, length across u)`` of the strip, the width from the cut offsets
        clipped to the region's extent along ``u`` (exact), the length from the part's elements
        (± one sample spacing). A robot with footprint ``w`` sweeps about
        ``ceil((extent - w) / (overlap · w)) + 1`` lanes, one turn between consecutive lanes.
        """
        X = np.atleast_2d(X)
        u = self._unit(X)
        v = np.stack([-u[:, 1], u[:, 0]], axis=1)
        cuts = self.cut_offsets(X, R)
        proj = u @ self._ea.T
        lo_all, hi_all = proj.min(axis=1, keepdims=True), proj.max(axis=1, keepdims=True)
        edges = np.concatenate([lo_all, cuts, hi_all], axis=1)         # (pop, R + 1) in sweep order
        p = np.argmax(self.order(X, R) == i, axis=1)                   # position of seat i
        lo = np.take_along_axis(edges, p[:, None], 1)[:, 0]
        hi = np.take_along_axis(edges, p[:, None] + 1, 1)[:, 0]
        width = np.clip(hi, lo_all[:, 0], hi_all[:, 0]) - np.clip(lo, lo_all[:, 0], hi_all[:, 0])
        mine = self.labels(X, R) == i
        t = v @ self.points.T                                          # (pop, M)
        tmax = np.where(mine, t, -np.inf).max(axis=1)
        tmin = np.where(mine, t, np.inf).min(axis=1)
        length = np.where(mine.any(axis=1), tmax - tmin + self.spacing, 0.0)
        ext = np.minimum(np.maximum(width, 0.0), length)
        return np.where(self.dims(X, R)[:, i] > 0, ext, 0.0)

    def split(self, x, R: int) -> list:
        """The R parts of offer x as shapely geometries (seat order), holes excluded."""
        x = np.asarray(x, dtype=float)
        u = self._unit(x[None])[0]
        cuts = self.cut_offsets(x[None], R)[0]
        order = self.order(x[None], R)[0]
        big = 4.0 * (max(abs(b) for b in self.polygon.bounds) + 1.0)
        edges = np.concatenate([[-big], cuts, [big]])
        rot = np.array([[u[0], -u[1]], [u[1], u[0]]])        # local (along u, across) -> world
        parts: list = [None] * R
        for p in range(R):
            lo, hi = edges[p], edges[p + 1]
            strip = np.array([[lo, -big], [hi, -big], [hi, big], [lo, big]]) @ rot.T
            parts[order[p]] = self.polygon.intersection(Polygon(strip))
        return parts

    def describe_part(self, x, R: int, i: int) -> dict:
        x = np.asarray(x, dtype=float)
        cuts = self.cut_offsets(x[None], R)[0]
        order = self.order(x[None], R)[0].tolist()
        p = order.index(i)
        edges = [-np.inf] + cuts.tolist() + [np.inf]
        return {"theta": float(x[0]), "fraction": float(x[1 + i]),
                "from_m": None if p == 0 else float(edges[p]),
                "to_m": None if p == R - 1 else float(edges[p + 1])}

    def to_json(self) -> dict:
        """Public data: ``polygon`` (exterior ring) and ``holes`` for one polygon; for several
        components ``polygon`` is a list of ``{"polygon": ring, "holes": [...]}`` (also accepted
        by the constructor); ``lanes: true`` when the parts state their lane extent."""
        comps = [{"polygon": np.asarray(p.exterior.coords)[:-1].tolist(),
                  "holes": [np.asarray(r.coords)[:-1].tolist() for r in p.interiors]}
                 for p in _components(self.polygon)]
        geo = comps[0] if isinstance(self.polygon, Polygon) else {"polygon": comps, "holes": []}
        return {**super().to_json(), **geo, "value_per_m2": self.value_per_m2,
                **({"lanes": True} if self.lanes else {})}

    def distance_to(self, position) -> float:
        """Distance (m) from a point to the region (0 inside; a point in a hole is outside); with
        a ``travel_metric``, the travel distance to the nearest element from outside."""
        straight = float(self.polygon.distance(shapely.geometry.Point(position)))
        if self.travel_metric is None or straight == 0.0:
            return straight
        return max(straight, float(self.element_distances(position).min()))


def _from_json_components(comps) -> MultiPolygon:
    polys = []
    for k, c in enumerate(comps):
        if not isinstance(c, dict) or "polygon" not in c or set(c) - {"polygon", "holes"}:
            raise ValueError(f"area component {k} must be {{'polygon': ring, 'holes': [ring, ...]}}, got {c!r}")
        polys.append(_region(c["polygon"], c.get("holes")))
    mp = MultiPolygon(polys)
    if not mp.is_valid:
        raise ValueError(f"area components must not overlap: {shapely.is_valid_reason(mp)}")
    return mp
