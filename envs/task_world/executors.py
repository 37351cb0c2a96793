"""From a robot's sub-task to motion: path planning, coverage lanes, visiting order, steering.

- :class:`GridPlanner` — shortest obstacle-free paths on the coverage grid (8-connected, no
  corner cutting, obstacles grown by the robot's radius plus a margin), by Dijkstra
  (``scipy.sparse.csgraph``), smoothed by line of sight. ``distances(p)`` is the geodesic
  distance field from a point: what a robot uses to refuse unreachable sub-tasks.
- :func:`boustrophedon` — lawn-mower lanes inside a (part) polygon minus the grown obstacles,
  spaced by the footprint (sensor width × ``overlap``, default :data:`LANE_OVERLAP`: the one value
  the negotiation layer prices lanes with, ``agents.robot.Robot.lane_overlap``), oriented along the longer side of the
  part's minimum rotated rectangle (fewer turns); the lane pieces are ordered greedily from the
  start (nearest end next), so a lane cut by an obstacle is finished piece by piece.
- :func:`tsp_order` — visiting order of points: nearest neighbour from the start, improved by
  2-opt (open path, the start fixed), each pass vectorised over the second cut with numpy.
- :func:`steer` — unicycle commands towards waypoints for all robots at once, with reactive
  obstacle avoidance from the range readings: rays shorter than a safety distance push the
  heading away from their side and slow the robot down.
"""

from __future__ import annotations

import numpy as np
import shapely
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from shapely import affinity
from shapely.geometry import LineString

from envs.task_world.mission_objects import MapSpec

__all__ = ["GridPlanner", "boustrophedon", "lanes_length", "tsp_order", "path_length", "steer", "covers_all",
           "LANE_OVERLAP"]

#: lanes lie at most ``LANE_OVERLAP`` × the swath apart (neighbouring swaths overlap by the rest)
LANE_OVERLAP = 0.9


class GridPlanner:
    """Geodesic paths on the map for a robot of ``clearance`` m (its radius plus a margin).

    ``rough_factor``: how much longer a metre of rough terrain (``MapSpec.rough``) takes than a
    metre of flat ground for this robot (its flat over its rough speed); ``inf`` keeps it off
    rough terrain altogether. Edge weights inside rough terrain are multiplied by it, so
    :meth:`distances` are flat-ground-equivalent metres (time × flat speed) and paths are the
    fastest, not the shortest; straight shortcuts are taken only where they avoid rough ground.
    """

    def __init__(self, spec: MapSpec, clearance: float, cell: float | None = None, *,
                 rough_factor: float = 1.0) -> None:
        self.spec = spec
        self.clearance = float(clearance)
        self.cell = float(cell or spec.cell)
        rf = float(rough_factor)
        if not (rf >= 1.0):
            raise ValueError(f"rough_factor must be >= 1 (flat speed / rough speed) or inf, got {rough_factor!r}")
        self.rough_factor = rf
        self.nx = int(np.ceil(spec.width / self.cell))
        self.ny = int(np.ceil(spec.height / self.cell))
        xs = (np.arange(self.nx) + 0.5) * self.cell
        ys = (np.arange(self.ny) + 0.5) * self.cell
        X, Y = np.meshgrid(xs, ys, indexing="xy")
        self.centres = np.stack([X.ravel(), Y.ravel()], axis=1)
        self.free = ~spec.in_obstacle(self.centres, self.clearance)
        self._grown = spec.obstacle_union()
        if not self._grown.is_empty:
            self._grown = self._grown.buffer(self.clearance)
        self._rough = spec.rough_union() if spec.rough and rf > 1.0 else None
        self.rough_cells = spec.in_rough(self.centres) if self._rough is not None else np.zeros(len(self.centres), bool)
        if not np.isfinite(rf) and self._rough is not None:
            self.free &= ~self.rough_cells
        self._graph = self._build_graph()
        self._cache: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def _build_graph(self):
        nx, ny = self.nx, self.ny
        idx = np.arange(nx * ny).reshape(ny, nx)
        free = self.free.reshape(ny, nx)
        slow = np.where(self.rough_cells, self.rough_factor if np.isfinite(self.rough_factor) else 1.0,
                        1.0).reshape(ny, nx)
        rows, cols, w = [], [], []
        for dj, di in ((0, 1), (1, 0), (1, 1), (1, -1)):
            j0, j1 = 0, ny - dj
            i0, i1 = max(0, -di), nx - max(0, di)
            a = idx[j0:j1, i0:i1]
            b = idx[j0 + dj:j1 + dj, i0 + di:i1 + di]
            ok = free[j0:j1, i0:i1] & free[j0 + dj:j1 + dj, i0 + di:i1 + di]
            if dj and di:  # diagonal: both orthogonal neighbours free (no corner cutting)
                ok &= free[j0 + dj:j1 + dj, i0:i1] & free[j0:j1, i0 + di:i1 + di]
            f = 0.5 * (slow[j0:j1, i0:i1] + slow[j0 + dj:j1 + dj, i0 + di:i1 + di])
            rows.append(a[ok])
            cols.append(b[ok])
            w.append(self.cell * (np.sqrt(2.0) if dj and di else 1.0) * f[ok])
        r, c, ww = (np.concatenate(v) for v in (rows, cols, w))
        n = nx * ny
        return coo_matrix((np.concatenate([ww, ww]), (np.concatenate([r, c]), np.concatenate([c, r]))),
                          shape=(n, n)).tocsr()

    def cell_of(self, p) -> int:
        """Index of the free cell nearest to point ``p`` (m)."""
        p = np.asarray(p, float)
        i = int(np.clip(p[0] // self.cell, 0, self.nx - 1))
        j = int(np.clip(p[1] // self.cell, 0, self.ny - 1))
        k = j * self.nx + i
        if self.free[k]:
            return k
        d = np.where(self.free, ((self.centres - p) ** 2).sum(axis=1), np.inf)
        return int(np.argmin(d))

    def _field(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        if k not in self._cache:
            if len(self._cache) > 64:
                self._cache.clear()
            dist, pred = dijkstra(self._graph, indices=k, return_predecessors=True)
            self._cache[k] = (dist, pred)
        return self._cache[k]

    def distances(self, p) -> np.ndarray:
        """Geodesic distance (m) from ``p`` to every grid cell centre (inf where unreachable)."""
        dist, _ = self._field(self.cell_of(p))
        return dist + np.linalg.norm(self.centres[self.cell_of(p)] - np.asarray(p, float))

    def distance_to(self, p, points) -> np.ndarray:
        """Geodesic distances (m) from ``p`` to each of ``points`` (K, 2); inf if unreachable.

        A point inside a (grown) obstacle is unreachable; otherwise its distance is that of its
        grid cell plus the straight bit from the cell centre (for up to 64 points, the exact
        straight-line distance where the segment keeps the clearance)."""
        pts = np.atleast_2d(np.asarray(points, float))
        if not len(pts):
            return np.zeros(0)
        field = self.distances(p)
        i = np.clip((pts[:, 0] // self.cell).astype(int), 0, self.nx - 1)
        j = np.clip((pts[:, 1] // self.cell).astype(int), 0, self.ny - 1)
        k = j * self.nx + i
        d = field[k] + np.linalg.norm(pts - self.centres[k], axis=1)
        if len(pts) <= 64:  # few points: exact straight-line distance where the way is clear
            p = np.asarray(p, float)
            straight = np.array([self.segment_free(p, q) for q in pts])
            d = np.where(straight, np.linalg.norm(pts - p, axis=1), np.minimum(d, field[k] + 1e9))
        blocked = self.spec.in_obstacle(pts, self.clearance) | ~self.free[k]
        return np.where(blocked, np.inf, d)

    def segment_free(self, a, b) -> bool:
        """True when the straight segment a-b keeps the clearance from obstacles and walls."""
        a = np.asarray(a, float)
        b = np.asarray(b, float)
        c = self.clearance
        W, H = self.spec.width, self.spec.height
        for p in (a, b):
            if p[0] < c - 1e-9 or p[1] < c - 1e-9 or p[0] > W - c + 1e-9 or p[1] > H - c + 1e-9:
                return False
        seg = None
        if self._rough is not None:
            seg = LineString([a, b])
            if self._rough.intersects(seg):
                return False
        if self._grown.is_empty:
            return True
        return not self._grown.intersects(seg if seg is not None else LineString([a, b]))

    def path(self, start, goal) -> np.ndarray | None:
        """Waypoints ``(K, 2)`` from start to goal (goal last), or None when unreachable."""
        start = np.asarray(start, float)
        goal = np.asarray(goal, float)
        if self.segment_free(start, goal):
            return goal[None, :].copy()
        ks, kg = self.cell_of(start), self.cell_of(goal)
        dist, pred = self._field(ks)
        if not np.isfinite(dist[kg]):
            return None
        cells = [kg]
        while cells[-1] != ks:
            cells.append(int(pred[cells[-1]]))
        pts = self.centres[cells[::-1]]
        pts = np.vstack([pts[1:], goal]) if len(pts) > 1 else goal[None]
        # line-of-sight smoothing: from each kept point jump to the farthest visible one
        out, cur, i = [], start, 0
        while i < len(pts):
            j = len(pts) - 1
            while j > i and not self.segment_free(cur, pts[j]):
                j -= 1
            out.append(pts[j])
            cur = pts[j]
            i = j + 1
        return np.asarray(out)


def boustrophedon(region, width: float, free_space=None, start=None, overlap: float = LANE_OVERLAP,
                  angle: float | None = None, lanes_in=None) -> list[np.ndarray]:
    """Coverage lanes for a footprint of ``width`` m over ``region`` (shapely, m).

    ``free_space``: where the robot centre may go (map minus grown obstacles); lanes are clipped
    to it. ``lanes_in``: the geometry whose extent places the lanes (default: the clipped area;
    pass the unclipped region so the outer lanes sit half a footprint from its real edge). Returns a list of ``(2, 2)`` lane pieces (start, end) in the order to sweep them from
    ``start``. Lanes are ``width * overlap`` apart, the first half a spacing inside the region.
    """
    if not (np.isfinite(width) and width > 0):
        raise ValueError(f"footprint width must be a positive number of metres, got {width!r}")
    if region is None or region.is_empty or region.area <= 0:
        return []
    area = region if free_space is None else region.intersection(free_space)
    if area.is_empty:
        return []
    if angle is None:
        mrr = region.minimum_rotated_rectangle
        if mrr.geom_type != "Polygon":
            return []
        rect = np.asarray(mrr.exterior.coords)
        e = np.diff(rect[:3], axis=0)
        longest = e[np.argmax(np.linalg.norm(e, axis=1))]
        angle = float(np.arctan2(longest[1], longest[0]))
    rot = affinity.rotate(area, -angle, origin=(0, 0), use_radians=True)
    x0, y0, x1, y1 = rot.bounds
    if lanes_in is not None:
        _, y0, _, y1 = affinity.rotate(lanes_in, -angle, origin=(0, 0), use_radians=True).bounds
    step = width * overlap
    h = y1 - y0
    if h <= width:
        ys = np.array([(y0 + y1) / 2])
    else:  # first and last lanes half a footprint inside, evenly spaced at most `step` apart
        n_lanes = int(np.ceil((h - width) / step - 1e-9)) + 1
        ys = np.linspace(y0 + width / 2, y1 - width / 2, n_lanes)
    pieces = []
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[c, -s], [s, c]])
    for y in ys:
        inter = rot.intersection(LineString([(x0 - 1, y), (x1 + 1, y)]))
        for g in getattr(inter, "geoms", [inter]):
            if g.is_empty or g.geom_type != "LineString" or g.length < 1e-6:
                continue
            xy = np.asarray(g.coords)[[0, -1]]
            pieces.append(xy @ R.T)
    if not pieces:
        p = np.asarray(area.representative_point().coords)
        return [np.vstack([p, p])]
    # greedy ordering: nearest end next, flipping the piece to enter at that end
    starts = np.array([p[0] for p in pieces])
    ends = np.array([p[1] for p in pieces])
    cur = np.asarray(start if start is not None else starts[0], float)
    left = np.ones(len(pieces), bool)
    out = []
    for _ in range(len(pieces)):
        ds = np.where(left, np.linalg.norm(starts - cur, axis=1), np.inf)
        de = np.where(left, np.linalg.norm(ends - cur, axis=1), np.inf)
        k, ke = int(np.argmin(ds)), int(np.argmin(de))
        if de[ke] < ds[k]:
            seg = pieces[ke][::-1]
            k = ke
        else:
            seg = pieces[k]
        left[k] = False
        out.append(seg)
        cur = seg[1]
    return out


def lanes_length(lanes: list[np.ndarray], start=None) -> float:
    """Length (m) of sweeping ``lanes`` in order, straight transfers included."""
    pts = [np.asarray(start, float)] if start is not None else []
    for seg in lanes:
        pts += [seg[0], seg[1]]
    if len(pts) < 2:
        return 0.0
    return path_length(np.asarray(pts))


def path_length(points: np.ndarray) -> float:
    """Length (m) of a polyline ``(K, 2)``."""
    p = np.asarray(points, float)
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) if len(p) > 1 else 0.0


def tsp_order(points, start=None, dist: np.ndarray | None = None, max_passes: int = 50) -> np.ndarray:
    """Visiting order (indices) of ``points`` (K, 2): nearest neighbour + 2-opt, open path.

    ``start`` (m) is a fixed first node that is not returned; ``dist`` may give a ``(K+1, K+1)``
    distance matrix (start first) such as geodesic distances; default Euclidean.
    """
    P = np.atleast_2d(np.asarray(points, float))
    K = len(P)
    if K == 0:
        return np.zeros(0, np.int64)
    s = np.asarray(start if start is not None else P[0], float)
    nodes = np.vstack([s, P])
    D = dist if dist is not None else np.linalg.norm(nodes[:, None] - nodes[None], axis=-1)
    if D.shape != (K + 1, K + 1):
        raise ValueError(f"dist must be ({K + 1}, {K + 1}) with the start first, got {D.shape}")
    D = np.where(np.isfinite(D), D, 1e9)
    tour = [0]
    left = np.ones(K + 1, bool)
    left[0] = False
    for _ in range(K):
        d = np.where(left, D[tour[-1]], np.inf)
        nxt = int(np.argmin(d))
        tour.append(nxt)
        left[nxt] = False
    t = np.array(tour)
    # 2-opt on the open path: reverse t[i+1..j]; edge (t[j], t[j+1]) absent when j is last
    for _ in range(max_passes):
        improved = False
        for i in range(0, K - 1):
            a, b = t[i], t[i + 1]
            js = np.arange(i + 2, K + 1)
            c = t[js]
            nxt = np.where(js + 1 <= K, t[np.minimum(js + 1, K)], -1)
            old = D[a, b] + np.where(nxt >= 0, D[c, np.maximum(nxt, 0)], 0.0)
            new = D[a, c] + np.where(nxt >= 0, D[b, np.maximum(nxt, 0)], 0.0)
            gain = old - new
            k = int(np.argmax(gain))
            if gain[k] > 1e-9:
                j = int(js[k])
                t[i + 1:j + 1] = t[i + 1:j + 1][::-1]
                improved = True
        if not improved:
            break
    return t[1:] - 1


def steer(pos: np.ndarray, heading: np.ndarray, target: np.ndarray, speed: np.ndarray, turn_rate: np.ndarray,
          ranges: np.ndarray, rel_angles: np.ndarray, sensor_range: np.ndarray, safe: np.ndarray,
          slow_radius: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Forward speed (m/s) and yaw rate (rad/s) that drive each robot to ``target`` (N, 2).

    Heading error e: yaw = 2·e (clipped to the turn rate); forward = speed · max(cos e, 0),
    slowed within ``slow_radius`` of the target. Avoidance: each ray k with reading r_k < safe
    adds ``-sign(angle_k) · (1 - r_k / safe)`` to the turn (scaled by the turn rate; a ray dead
    ahead turns towards the side whose rays read farther, left on a tie) and the forward speed is scaled by the nearest frontal reading / safe.
    ``ranges`` and ``rel_angles`` are (N, K), padded with sensor_range / 0 where a robot has
    fewer rays.
    """
    d = target - pos
    dist = np.linalg.norm(d, axis=1)
    want = np.arctan2(d[:, 1], d[:, 0])
    err = (want - heading + np.pi) % (2 * np.pi) - np.pi
    omega = 2.0 * err
    v = speed * np.maximum(np.cos(err), 0.0) ** 2
    if slow_radius is not None:
        v = v * np.clip(dist / np.maximum(slow_radius, 1e-9), 0.2, 1.0)
    close = np.clip(1.0 - ranges / safe[:, None], 0.0, 1.0)
    side = np.where(rel_angles >= 0, -1.0, 1.0)
    # a ray dead ahead pushes towards the side whose rays read farther
    lft = np.where(rel_angles > 1e-9, ranges, 0.0).sum(axis=1)
    rgt = np.where(rel_angles < -1e-9, ranges, 0.0).sum(axis=1)
    side = np.where(np.abs(rel_angles) < 1e-9, np.where(lft >= rgt, 1.0, -1.0)[:, None], side)
    frontal = np.abs(rel_angles) <= np.pi / 3
    push = (close * side * frontal).sum(axis=1)
    omega = omega + 1.5 * turn_rate * push
    front = np.where(frontal, ranges, np.inf).min(axis=1)
    v = v * np.clip(front / safe, 0.15, 1.0)
    v = np.where(dist < 1e-6, 0.0, v)
    return v, np.clip(omega, -turn_rate, turn_rate)


def covers_all(lanes: list[np.ndarray], region, width: float) -> bool:
    """True when the lanes' footprint (buffer width/2) covers ``region`` up to 1e-6 of its area."""
    if not lanes:
        return region.is_empty
    swath = shapely.union_all([LineString(seg).buffer(width / 2.0) for seg in lanes])
    return region.difference(swath).area <= 1e-6 * max(region.area, 1.0)
