"""Compiled loops of the PPF matcher (numba): voting, pose clustering, neighbour queries.

:func:`vote_references` (Drost et al. 2010, §4.4; seed 001 §4.4, eq. 6) gives each scene
reference point its hypothesis, the peak of its ``(m_r, alpha)`` accumulator:

1. the scene points within ``radius`` of the reference point come from the 27 cells around
   its cell in a :class:`GridIndex` of edge ``radius``: the pairs a KD-tree range query gives;
2. each pair's feature (eq. 4) is quantised and packed into a key exactly as
   ``PPFMatcher.fit`` packs the model's: float32 arithmetic in the same order as the numpy
   version it replaced, the angle bins from their cosines by the ``_AngleBins`` table with the
   ``arctan2`` bin near a bin edge;
3. the model pairs of that key vote for ``(m_r, alpha_m - alpha_s)``: the vote's bin is
   ``floor(a + t) mod n_angle`` with ``a = (alpha_m + pi) / d_angle`` and
   ``t = -alpha_s / d_angle``, both held as fixed-point codes (``ppf._SHIFT`` fraction bits),
   so a vote is one add, one shift, one wrap and one increment of an ``(n_model, n_angle)``
   int32 accumulator that stays in the cache;
4. the first maximum of the accumulator (row-major, as ``numpy.argmax``), tracked while
   voting, is the hypothesis.

:func:`greedy_clusters` is the seed's greedy pose clustering (§4.5); :class:`GridIndex`
answers the matcher's nearest-point queries within a bound (ICP correspondences, support in
the verification, the occlusion test's nearest direction) as ``cKDTree.query`` does;
:func:`smooth_segments` labels the scene's smooth segments as ``connected_components`` of the
near-and-parallel graph would.

Why compiled: the numpy voting expanded every vote into full-length temporaries (index,
gather, add, shift) and counted them with ``np.bincount`` into an int64 accumulator of twice
the size, folded afterwards; on a dense scene (7 600 sub-sampled points, 1 500 reference
points, 1.5 million pairs, 15.6 million votes) that was 0.85 s of CPU per scene, about half
of it the expansion and counting, a tenth the range query; the compiled loop takes ~0.2 s.
The KD-tree answered a bounded nearest-point query in ~0.6-1 us; the grid with a dense
cell-start table in a third to two thirds of that at these bounds. The matcher's poses and
scores are those of the numpy and KD-tree version, bit for bit, on the benchmark's 41 scenes
(ties between equidistant points could in principle resolve differently); the tests check the
votes against a direct Python loop over the pairs, the grid against ``cKDTree`` and the
segments against ``connected_components``. Each kernel releases the GIL; the callers run
chunks of work on a thread pool (:func:`parallel_chunks`). The compiled code is cached next
to this file (numba ``cache=True``): an install compiles once (~5-8 s on the first match), a
process loads the cache on its first match (~0.5 s).
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from numba import njit

__all__ = ["vote_references", "greedy_clusters", "smooth_segments", "cell_grid", "GridIndex",
           "parallel_chunks"]


def cell_grid(points: np.ndarray, edge: float) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                        np.ndarray]:
    """A uniform grid over ``points`` (m) with cells of ``edge`` (m): ``(order, keys, lo,
    dims)`` where ``order`` lists the points sorted by their cell's linear key ``keys`` (sorted),
    ``lo`` is the grid origin and ``dims`` the number of cells per axis (int64)."""
    lo = points.min(axis=0)
    cell = np.floor((points - lo) / edge).astype(np.int64)
    dims = cell.max(axis=0) + 1
    key = (cell[:, 0] * dims[1] + cell[:, 1]) * dims[2] + cell[:, 2]
    order = np.argsort(key, kind="stable")
    return order, key[order], lo, dims


@njit(nogil=True, cache=True)
def _angle_bin(c, dot, norm2, use_norm, table, scale, offset, ia):
    """The bin ``trunc(angle * ia)`` of an angle given by its cosine ``c`` (table lookup), or by
    ``arctan2`` when the table cell lies near a bin edge (``dot``, ``norm2``: the unnormalised
    dot product and the squared length, as in ``ppf._angle_from_dot``)."""
    j = np.int32(c * scale + offset)
    if j < 0:
        j = 0
    elif j > len(table) - 1:
        j = len(table) - 1
    b = table[j]
    if b >= 0:
        return np.int64(b)
    if use_norm:
        s = norm2 - dot * dot
        if s < np.float32(0.0):
            s = np.float32(0.0)
        return np.int64(np.arctan2(np.sqrt(s), dot) * ia)
    s = np.float32(1.0) - c * c
    if s < np.float32(0.0):
        s = np.float32(0.0)
    return np.int64(np.arctan2(np.sqrt(s), c) * ia)


@njit(nogil=True, cache=True)
def vote_references(r0, r1, pos, X, P, N, RY, RZ, start, lo, dims, edge, radius, dd, ia, na,
                    frac_bits, lut, lut_scale, lut_offset, space, first, count, model_keys,
                    row, frac, nm, best_v, best_mr, best_ab):
    """Hypotheses of reference points ``r0 .. r1 - 1`` (eq. 6), written into ``best_v``,
    ``best_mr`` and ``best_ab`` at the same positions.

    The scene arrays are in the order of a :class:`GridIndex` of edge >= ``radius`` (``start``,
    ``lo``, ``dims``, ``edge``: its cell-start table and grid), and ``pos[q]`` is reference
    ``q``'s position in it.
    ``X``: points (N, 3) float64 (the range test ``|d| <= radius``, as a KD-tree's); ``P``,
    ``N``: centred points and unit normals (N, 3) float32 (the features); ``RY``, ``RZ``: rows
    1 and 2 of each reference's alignment rotation (len(pos), 3) float32; ``dd``, ``ia``:
    inverse distance and angle steps (float32); ``first``, ``count``: the model's dense key
    table (empty: binary search in ``model_keys``); ``row[e]``: ``m_r * n_angle`` of model
    pair ``e``, ``frac[e]``: its ``floor(a) * 2^frac_bits`` plus the fraction of ``a`` as a
    ``frac_bits``-bit code (int32). ``best_v`` is 0 where no pair voted."""
    one = np.int64(1) << frac_bits
    acc = np.zeros(nm * na, dtype=np.int32)
    r2 = radius * radius
    fna = np.float32(na)
    use_table = len(first) > 0
    f32 = np.float32
    for q in range(r0, r1):
        r = pos[q]
        acc[:] = 0
        top = 0
        arg = 0
        cx = np.int64(np.floor((X[r, 0] - lo[0]) / edge))
        cy = np.int64(np.floor((X[r, 1] - lo[1]) / edge))
        cz = np.int64(np.floor((X[r, 2] - lo[2]) / edge))
        x0, x1, x2 = X[r, 0], X[r, 1], X[r, 2]
        p0, p1, p2 = P[r, 0], P[r, 1], P[r, 2]
        m0, m1, m2 = N[r, 0], N[r, 1], N[r, 2]
        y0, y1, y2 = RY[q, 0], RY[q, 1], RY[q, 2]
        w0, w1, w2 = RZ[q, 0], RZ[q, 1], RZ[q, 2]
        for ix in range(max(cx - 1, 0), min(cx + 2, dims[0])):
            for iy in range(max(cy - 1, 0), min(cy + 2, dims[1])):
                k0 = (ix * dims[1] + iy) * dims[2]
                z0, z1 = max(cz - 1, 0), min(cz + 1, dims[2] - 1)
                for j in range(start[k0 + z0], start[k0 + z1 + 1]):
                    e0 = X[j, 0] - x0
                    e1 = X[j, 1] - x1
                    e2 = X[j, 2] - x2
                    if e0 * e0 + e1 * e1 + e2 * e2 > r2 or j == r:
                        continue
                    d0 = P[j, 0] - p0
                    d1 = P[j, 1] - p1
                    d2 = P[j, 2] - p2
                    n2d = d0 * d0 + d1 * d1 + d2 * d2
                    c12 = m0 * N[j, 0] + m1 * N[j, 1] + m2 * N[j, 2]
                    if c12 < f32(-1.0):
                        c12 = f32(-1.0)
                    elif c12 > f32(1.0):
                        c12 = f32(1.0)
                    dot1 = m0 * d0 + m1 * d1 + m2 * d2
                    dot2 = N[j, 0] * d0 + N[j, 1] * d1 + N[j, 2] * d2
                    dn = np.sqrt(n2d)
                    key = np.int64(dn * dd)
                    inv = f32(1.0) / max(dn, f32(1e-30))
                    key = key * na + _angle_bin(dot1 * inv, dot1, n2d, True, lut, lut_scale,
                                                lut_offset, ia)
                    key = key * na + _angle_bin(dot2 * inv, dot2, n2d, True, lut, lut_scale,
                                                lut_offset, ia)
                    key = key * na + _angle_bin(c12, c12, f32(1.0), False, lut, lut_scale,
                                                lut_offset, ia)
                    if use_table:
                        if key > space:
                            key = space
                        e_lo = np.int64(first[key])
                        e_hi = e_lo + count[key]
                    else:
                        e_lo = np.searchsorted(model_keys, key)
                        e_hi = np.searchsorted(model_keys, key, side="right")
                    if e_hi == e_lo:
                        continue
                    ry = y0 * d0 + y1 * d1 + y2 * d2
                    rz = w0 * d0 + w1 * d1 + w2 * d2
                    # t = -alpha_s / d_angle mod n_angle as a fixed-point code; numpy's float
                    # mod is fmod, then + n for a negative remainder, and |t| <= n / 2 here, so
                    # fmod(t, n) is t itself
                    t = np.arctan2(rz, ry) * ia
                    if t < f32(0.0):
                        t = t + fna
                    ti = np.floor(t)
                    if ti > fna - f32(1.0):
                        ti = fna - f32(1.0)
                    tf = np.floor((t - ti) * f32(one))
                    if tf > f32(one - 1):
                        tf = f32(one - 1)
                    tcode = np.int64(ti) * one + np.int64(tf)
                    for e in range(e_lo, e_hi):
                        bn = (frac[e] + tcode) >> frac_bits
                        if bn >= na:
                            bn -= na
                        cell = row[e] + bn
                        v = acc[cell] + 1
                        acc[cell] = v
                        # the first maximum in row-major order (as numpy.argmax)
                        if v > top or (v == top and cell < arg):
                            top = v
                            arg = cell
        best_v[q] = max(top, 0)
        if top > 0:
            best_mr[q] = arg // na
            best_ab[q] = arg % na


@njit(nogil=True, cache=True)
def greedy_clusters(t, Rf, max_dist2, min_trace):
    """Greedy pose clustering (§4.5) of poses sorted best first: each pose joins the first
    cluster (in order of creation) whose first pose lies within ``sqrt(max_dist2)`` (m) and
    whose rotation ``R_h`` has ``trace(R_h^T R) > min_trace`` (``1 + 2 cos(max angle)``), or
    starts a new cluster. ``t``: (n, 3) translations, ``Rf``: (n, 9) row-major rotations.
    Returns the cluster label of each pose and the number of clusters."""
    n = len(t)
    label = np.empty(n, dtype=np.int64)
    heads = np.empty(n, dtype=np.int64)
    k = 0
    for i in range(n):
        label[i] = -1
        for c in range(k):
            h = heads[c]
            e0 = t[i, 0] - t[h, 0]
            e1 = t[i, 1] - t[h, 1]
            e2 = t[i, 2] - t[h, 2]
            if e0 * e0 + e1 * e1 + e2 * e2 >= max_dist2:
                continue
            tr = 0.0
            for a in range(9):
                tr += Rf[i, a] * Rf[h, a]
            if tr > min_trace:
                label[i] = c
                break
        if label[i] < 0:
            heads[k] = i
            label[i] = k
            k += 1
    return label, k


@njit(nogil=True, cache=True)
def _grid_nearest(X, start, lo, dims, edge, Q, radius, q0, q1, out_d, out_i):
    """Nearest grid point within ``radius`` (strictly closer) of each query ``Q[q0:q1]``: its
    distance and grid position, or ``inf`` and ``len(X)`` (as ``cKDTree.query``). ``start``:
    the first grid position of each cell key (one more entry at the end)."""
    n = len(X)
    span = max(1, np.int64(np.ceil(radius / edge)))
    r2 = radius * radius
    for q in range(q0, q1):
        best = np.inf
        arg = n
        fx = np.floor((Q[q, 0] - lo[0]) / edge)
        fy = np.floor((Q[q, 1] - lo[1]) / edge)
        fz = np.floor((Q[q, 2] - lo[2]) / edge)
        # far off the grid (or not finite: every comparison is False): no neighbour
        if not (-span - 1 <= fx <= dims[0] + span and -span - 1 <= fy <= dims[1] + span
                and -span - 1 <= fz <= dims[2] + span):
            out_d[q] = np.inf
            out_i[q] = n
            continue
        cx, cy, cz = np.int64(fx), np.int64(fy), np.int64(fz)
        z0 = max(cz - span, 0)
        z1 = min(cz + span, dims[2] - 1)
        if z0 <= z1:
            for ix in range(max(cx - span, 0), min(cx + span + 1, dims[0])):
                for iy in range(max(cy - span, 0), min(cy + span + 1, dims[1])):
                    k0 = (ix * dims[1] + iy) * dims[2]
                    for j in range(start[k0 + z0], start[k0 + z1 + 1]):
                        e0 = X[j, 0] - Q[q, 0]
                        e1 = X[j, 1] - Q[q, 1]
                        e2 = X[j, 2] - Q[q, 2]
                        d2 = e0 * e0 + e1 * e1 + e2 * e2
                        if d2 < best:
                            best = d2
                            arg = j
        if arg < n and best < r2:
            out_d[q] = np.sqrt(best)
            out_i[q] = arg
        else:
            out_d[q] = np.inf
            out_i[q] = n


#: Most cells a GridIndex keeps a dense start table for (its edge grows to fit).
_MAX_CELLS = 1 << 22


class GridIndex:
    """Nearest-neighbour queries within a distance bound over a fixed cloud, answered from
    a uniform grid (:func:`cell_grid`, a dense table of each cell's first point) by a
    compiled loop: the ``cKDTree.query(x, distance_upper_bound=r, workers=w)`` call of the
    matcher's ICP and verification, with the same answers (the nearest point strictly within
    ``r``, else ``inf`` and ``len(points)``), fast for the small bounds those use (a few
    cells of ``edge`` m around each query; the edge grows where the cloud would need more
    than ``_MAX_CELLS`` cells). Ties between equidistant points may resolve differently from
    a KD-tree."""

    def __init__(self, points: np.ndarray, edge: float) -> None:
        pts = np.ascontiguousarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0:
            raise ValueError(f"points must be a non-empty (N, 3) array, got {pts.shape}")
        if not np.all(np.isfinite(pts)):
            raise ValueError("points must be finite (a grid cannot hold NaN or infinity)")
        if not edge > 0:
            raise ValueError(f"edge must be > 0 (m), got {edge}")
        size = np.maximum(pts.max(axis=0) - pts.min(axis=0), 0.0)
        while np.prod(np.floor(size / edge) + 1) > _MAX_CELLS:
            edge *= 2
        self.n = len(pts)
        self.edge = float(edge)
        self.order, keys, self.lo, self.dims = cell_grid(pts, self.edge)
        self.start = np.searchsorted(keys, np.arange(int(np.prod(self.dims)) + 1))
        self.sorted = np.ascontiguousarray(pts[self.order])

    def query(self, x: np.ndarray, distance_upper_bound: float, workers: int = 1
              ) -> tuple[np.ndarray, np.ndarray]:
        """``(distances, indices)`` of the nearest point strictly within the bound."""
        Q = np.ascontiguousarray(x, dtype=float).reshape(-1, 3)
        d = np.empty(len(Q))
        i = np.empty(len(Q), dtype=np.int64)
        r = float(distance_upper_bound)

        def run(q0: int, q1: int) -> None:
            _grid_nearest(self.sorted, self.start, self.lo, self.dims, self.edge, Q, r, q0, q1,
                          d, i)

        parallel_chunks(run, len(Q), workers, min_chunk=4096)
        found = i < self.n
        i[found] = self.order[i[found]]
        return d, i


def parallel_chunks(fn, n: int, workers: int, min_chunk: int = 1) -> None:
    """``fn(i0, i1)`` over ``range(n)`` in contiguous chunks, on a thread pool when
    ``workers`` (-1: every core) and ``n`` allow; ``fn`` must release the GIL to gain."""
    cores = (os.cpu_count() or 1) if workers == -1 else max(1, workers)
    parts = min(cores * 4, max(1, n // max(1, min_chunk))) if cores > 1 else 1
    step = max(1, -(-n // parts))
    starts = range(0, n, step)
    if len(starts) > 1 and cores > 1:
        with ThreadPoolExecutor(min(cores, len(starts))) as pool:
            list(pool.map(lambda s: fn(s, min(n, s + step)), starts))
    else:
        for s in starts:
            fn(s, min(n, s + step))


@njit(nogil=True, cache=True)
def _find(parent, a):
    while parent[a] != a:
        parent[a] = parent[parent[a]]
        a = parent[a]
    return a


@njit(nogil=True, cache=True)
def _segment_labels(X, Nrm, start, lo, dims, edge, radius, min_cos):
    n = len(X)
    parent = np.arange(n)
    r2 = radius * radius
    for i in range(n):
        cx = np.int64(np.floor((X[i, 0] - lo[0]) / edge))
        cy = np.int64(np.floor((X[i, 1] - lo[1]) / edge))
        cz = np.int64(np.floor((X[i, 2] - lo[2]) / edge))
        z0 = max(cz - 1, 0)
        z1 = min(cz + 1, dims[2] - 1)
        for ix in range(max(cx - 1, 0), min(cx + 2, dims[0])):
            for iy in range(max(cy - 1, 0), min(cy + 2, dims[1])):
                k0 = (ix * dims[1] + iy) * dims[2]
                for j in range(start[k0 + z0], start[k0 + z1 + 1]):
                    if j <= i:
                        continue
                    e0 = X[j, 0] - X[i, 0]
                    e1 = X[j, 1] - X[i, 1]
                    e2 = X[j, 2] - X[i, 2]
                    if e0 * e0 + e1 * e1 + e2 * e2 > r2:
                        continue
                    if Nrm[i, 0] * Nrm[j, 0] + Nrm[i, 1] * Nrm[j, 1] + Nrm[i, 2] * Nrm[j, 2] \
                            <= min_cos:
                        continue
                    a = _find(parent, i)
                    b = _find(parent, j)
                    if a != b:
                        if a < b:
                            parent[b] = a
                        else:
                            parent[a] = b
    return parent


def smooth_segments(points: np.ndarray, normals: np.ndarray, radius: float,
                    min_cos: float) -> np.ndarray:
    """Connected components of the graph joining points (m) within ``radius`` (m) whose unit
    normals have a dot product above ``min_cos``: one label per point, numbered in order of
    each component's first point (as ``scipy.sparse.csgraph.connected_components``)."""
    grid = GridIndex(points, radius)
    X = grid.sorted
    Nrm = np.ascontiguousarray(np.asarray(normals, float)[grid.order])
    parent = _segment_labels(X, Nrm, grid.start, grid.lo, grid.dims, grid.edge, float(radius),
                             float(min_cos))
    while True:                                  # every grid point straight to its root
        up = parent[parent]
        if np.array_equal(up, parent):
            break
        parent = up
    root = np.empty(len(X), dtype=np.int64)      # in input order, as input indices
    root[grid.order] = grid.order[parent]
    _, first, lab = np.unique(root, return_index=True, return_inverse=True)
    # number the components by their first point
    rank = np.empty(len(first), dtype=np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(len(first))
    return rank[lab.reshape(-1)]
