"""The voting kernel of the PPF matcher (Drost et al. 2010, §4.4; seed 001 §4.4, eq. 6).

:func:`vote_references` gives each scene reference point its hypothesis, the peak of its
``(m_r, alpha)`` accumulator, with one compiled loop (numba) per block of reference points:

1. the scene points within ``radius`` of the reference point come from a uniform grid of cells
   of edge ``radius`` (the 27 cells around the reference's cell; cells sorted by a linear key,
   each found by binary search): the pairs a KD-tree range query gives;
2. each pair's feature (eq. 4) is quantised and packed into a key exactly as
   ``PPFMatcher.fit`` packs the model's: float32 arithmetic in the same order as the numpy
   version it replaced, the angle bins from their cosines by the ``_AngleBins`` table with the
   ``arctan2`` bin near a bin edge;
3. the model pairs of that key vote for ``(m_r, alpha_m - alpha_s)``: the vote's bin is
   ``floor(a + t) mod n_angle`` with ``a = (alpha_m + pi) / d_angle`` and
   ``t = -alpha_s / d_angle``, both held as fixed-point codes (``ppf._SHIFT`` fraction bits),
   so a vote is one add, one shift, one compare and one increment of an ``(n_model, n_angle)``
   int32 accumulator that stays in the cache;
4. the first maximum of the accumulator (row-major, as ``numpy.argmax``) is the hypothesis.

Why compiled: the numpy version expanded every vote into full-length temporaries (index,
gather, add, shift) and counted them with ``np.bincount`` into an int64 accumulator of twice
the size, folded afterwards; on a dense scene (7 600 sub-sampled points, 1 500 reference
points, 1.5 million pairs, 15.6 million votes) that was 0.85 s of CPU per scene, about half
of it the expansion and counting, a tenth the range query. The loop does the same arithmetic
without the temporaries; the hypotheses are those of the numpy version (``tests``: a direct
Python loop over the pairs gives the same accumulator peaks).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["vote_references", "cell_grid"]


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
        return np.int64(np.int8(np.arctan2(np.sqrt(s), dot) * ia))
    s = np.float32(1.0) - c * c
    if s < np.float32(0.0):
        s = np.float32(0.0)
    return np.int64(np.int8(np.arctan2(np.sqrt(s), c) * ia))


@njit(nogil=True, cache=True)
def vote_references(r0, r1, pos, X, P, N, RY, RZ, keys, lo, dims, edge, radius, dd, ia, na,
                    frac_bits, lut, lut_scale, lut_offset, space, first, count, model_keys,
                    code, nm, best_v, best_mr, best_ab):
    """Hypotheses of reference points ``r0 .. r1 - 1`` (eq. 6), written into ``best_v``,
    ``best_mr`` and ``best_ab`` at the same positions.

    The scene arrays are in :func:`cell_grid` order (``keys``: each point's sorted cell key;
    ``lo``, ``dims``, ``edge``: the grid), and ``pos[q]`` is reference ``q``'s position in it.
    ``X``: points (N, 3) float64 (the range test ``|d| <= radius``, as a KD-tree's); ``P``,
    ``N``: centred points and unit normals (N, 3) float32 (the features); ``RY``, ``RZ``: rows
    1 and 2 of each reference's alignment rotation (len(pos), 3) float32; ``dd``, ``ia``:
    inverse distance and angle steps (float32); ``first``, ``count``: the model's dense key
    table (empty: binary search in ``model_keys``); ``code``: ``PPFMatcher``'s packed
    ``(m_r, a)`` of each model pair. ``best_v`` is 0 where no pair voted."""
    one = np.int64(1) << frac_bits
    width = 2 * na
    acc = np.zeros(nm * width, dtype=np.int32)
    r2 = radius * radius
    fna = np.float32(na)
    use_table = len(first) > 0
    f32 = np.float32
    for q in range(r0, r1):
        r = pos[q]
        acc[:] = 0
        voted = False
        cx = np.int64(np.floor((X[r, 0] - lo[0]) / edge))
        cy = np.int64(np.floor((X[r, 1] - lo[1]) / edge))
        cz = np.int64(np.floor((X[r, 2] - lo[2]) / edge))
        x0, x1, x2 = X[r, 0], X[r, 1], X[r, 2]
        p0, p1, p2 = P[r, 0], P[r, 1], P[r, 2]
        m0, m1, m2 = N[r, 0], N[r, 1], N[r, 2]
        y0, y1, y2 = RY[q, 0], RY[q, 1], RY[q, 2]
        z0, z1, z2 = RZ[q, 0], RZ[q, 1], RZ[q, 2]
        for ix in range(max(cx - 1, 0), min(cx + 2, dims[0])):
            for iy in range(max(cy - 1, 0), min(cy + 2, dims[1])):
                k0 = (ix * dims[1] + iy) * dims[2]
                a = np.searchsorted(keys, k0 + max(cz - 1, 0))
                b = np.searchsorted(keys, k0 + min(cz + 1, dims[2] - 1) + 1)
                for j in range(a, b):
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
                    rz = z0 * d0 + z1 * d1 + z2 * d2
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
                    voted = True
                    for e in range(e_lo, e_hi):
                        acc[(code[e] + tcode) >> frac_bits] += 1
        if not voted:
            best_v[q] = 0.0
            continue
        # fold the two halves of each row (bins b and b + n_angle) and take the first maximum
        arg = 0
        top = -1
        for mr in range(nm):
            o = mr * width
            for c in range(na):
                v = acc[o + c] + acc[o + na + c]
                if v > top:
                    top = v
                    arg = mr * na + c
        best_v[q] = top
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
