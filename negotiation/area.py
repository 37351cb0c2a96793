"""Area task (search and rescue, mapping): a polygon split into parallel strips.

Choices (the slides show areas split by vertices, Fig. 1a; the issue allows cut parameters):

- **Offers are cut parameters** (:mod:`negotiation.sweep`): a sweep angle ``theta`` in
  [0, 2π), area fractions ``f_i`` and order keys. The polygon is cut by R - 1 lines
  perpendicular to ``u = (cos θ, sin θ)``; the piece between consecutive cuts goes to the
  next seat in key order. Strips keep every offer a disjoint cover (checked with shapely in
  the tests), and are what a lawn-mower coverage pattern sweeps anyway.
- **Exact dims**: cut offsets come from the exact area of the polygon on one side of a line
  (piecewise quadratic in the offset, inverted interval by interval), computed for a whole population at once with Green's theorem on the clipped
  edges (origin moved onto the cut line, so the cut segments contribute nothing). So
  dim(T_i) = f_i · area(T) to ~1e-9 relative.
- **Elements**: a square grid of about ``n_samples`` points inside the polygon, each weighing
  area / M. Overlaps between offers and the travel distance to a strip (nearest grid point)
  come from them — accurate to about one grid spacing ``sqrt(area / M)``.
- **Utility inputs**: reward = ``value_per_m2`` × area; sweep = area (coverage time
  area / (speed · sensor_width)); travel = distance from the robot to its strip.
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import Polygon

from agents.utility import PartStats
from negotiation.sweep import SweepTask

__all__ = ["AreaTask", "area_below"]


def area_below(edges_a: np.ndarray, edges_b: np.ndarray, u: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Area (m^2) of the polygon with directed edges ``a -> b`` (E, 2) in the half-plane
    ``p·u <= s``, for K lines at once (``u`` (K, 2) unit vectors, ``s`` (K,)).

    Green's theorem: area = ½ Σ cross(a', b') over the edges clipped to the half-plane, in a
    frame whose origin lies on the line (the cut segments then add zero).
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


class AreaTask(SweepTask):
    """A polygonal area (m), split into strips. ``polygon``: [[x, y], ...] exterior ring."""

    type = "area"
    dim_unit = "m^2"
    phi_range = (0.0, 2.0 * np.pi)

    def __init__(self, polygon, *, value_per_m2: float = 1.0, deadline_s: float | None = None,
                 horizon_s: float | None = None,
                 n_samples: int = 1600) -> None:
        super().__init__(deadline_s=deadline_s, horizon_s=horizon_s)
        try:
            v = np.asarray(polygon, dtype=float)
        except (TypeError, ValueError):
            raise ValueError("area polygon must be a list of [x, y] pairs of numbers") from None
        if v.ndim != 2 or v.shape[1] != 2 or len(v) < 3:
            raise ValueError(f"area polygon must be >= 3 [x, y] vertices, got shape {v.shape}")
        if not np.all(np.isfinite(v)):
            raise ValueError("area polygon vertices must be finite")
        poly = Polygon(v)
        if not poly.is_valid or poly.area <= 0:
            raise ValueError(f"area polygon must be simple with positive area: {shapely.is_valid_reason(poly)}")
        if not (np.isfinite(value_per_m2) and value_per_m2 >= 0):
            raise ValueError(f"value_per_m2 must be finite and >= 0, got {value_per_m2}")
        if int(n_samples) < 16:
            raise ValueError(f"n_samples must be >= 16, got {n_samples}")
        self.polygon = shapely.geometry.polygon.orient(poly, 1.0)
        self.value_per_m2 = float(value_per_m2)
        ring = np.asarray(self.polygon.exterior.coords)[:-1]
        self._ea = ring
        self._eb = np.roll(ring, -1, axis=0)
        self._area = float(self.polygon.area)
        h = np.sqrt(self._area / int(n_samples))
        x0, y0, x1, y1 = self.polygon.bounds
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

    def total(self) -> float:
        return self._area

    @property
    def element_weights(self) -> np.ndarray:
        return self._weights

    def _unit(self, X: np.ndarray) -> np.ndarray:
        th = X[:, 0]
        return np.stack([np.cos(th), np.sin(th)], axis=1)

    def cut_offsets(self, X, R: int) -> np.ndarray:
        """``(pop, R - 1)`` offsets s (m along u) of the inner cuts, exactly.

        Between consecutive vertex projections the area below a cut is quadratic in s (the
        chord length is linear there), so it is sampled at every vertex level and midpoint,
        and each target area is found by solving that interval's quadratic.
        """
        X = np.atleast_2d(X)
        u = self._unit(X)
        c = self.cumulative(X, R)[:, 1:-1]                   # (pop, R-1) target fractions
        pop, k = c.shape
        if k == 0:
            return np.zeros((pop, 0))
        V = len(self._ea)
        sb = np.sort(u @ self._ea.T, axis=1)                 # (pop, V) breakpoints
        sm = 0.5 * (sb[:, 1:] + sb[:, :-1])                  # (pop, V-1) midpoints
        levels = np.concatenate([sb, sm], axis=1)
        A = area_below(self._ea, self._eb, np.repeat(u, 2 * V - 1, axis=0), levels.ravel()).reshape(pop, 2 * V - 1)
        Ab, Am = A[:, :V], A[:, V:]
        Ab[:, 0], Ab[:, -1] = 0.0, self._area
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

    def _element_coords(self, X, R):
        u = self._unit(X)
        return u @ self.points.T, self.cut_offsets(X, R)

    def part_stats(self, X, R: int, i: int, position) -> PartStats:
        X = np.atleast_2d(X)
        d = self.dims(X, R)[:, i]
        zero = np.zeros(len(X))
        return PartStats(dim=d, reward=self.value_per_m2 * d, travel_m=self._travel(X, R, i, position, self.points),
                         path_m=zero, sweep_m2=d)

    def split(self, x, R: int) -> list:
        """The R parts of offer x as shapely geometries (seat order)."""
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
        return {**super().to_json(), "polygon": np.asarray(self.polygon.exterior.coords)[:-1].tolist(),
                "value_per_m2": self.value_per_m2}

    def distance_to(self, position) -> float:
        """Distance (m) from a point to the area (0 inside)."""
        return float(self.polygon.distance(shapely.geometry.Point(position)))
