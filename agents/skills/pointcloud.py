"""Point-cloud pre-processing for bin picking (seed 001, §4.1, §5.1, eqs. 9-10).

Units are metres throughout. Every function takes and returns plain numpy arrays: points
``(N, 3)`` float64, normals ``(N, 3)`` unit vectors, colours ``(N, 3)`` floats in [0, 1]
(the seed divides 8-bit colour by 255, §5.1.3).

Choices where the seed is silent:

* ``deproject`` drops pixels whose depth is zero, negative, NaN or infinite (the D435 reports
  "no data" as 0); an image without one valid pixel is an :class:`EmptyCloudError`.
* ``voxel_downsample`` replaces the points of each occupied voxel by their centroid (normals
  are averaged and re-normalised, colours averaged) — the Open3D convention.
* ``estimate_normals`` fits a plane to the ``k`` nearest neighbours (local PCA, smallest
  eigenvector of the covariance) and flips each normal towards the camera centre, which is the
  origin of the camera frame by default.
* ``normalise`` centres a cloud on its centroid and scales it so that the farthest point is at
  distance 1 ("centred and fit within a standard size", §4.1).
* ``sample_mesh_poisson_disk`` is weighted sample elimination (Yuksel 2015): it draws 5x more
  area-weighted samples and removes, one at a time, the sample whose neighbours crowd it most,
  until ``n`` remain. It returns exactly ``n`` well-spaced points (§5.1.2's "efficient iterative
  process").
* PLY: vertex elements with ``x y z`` and optionally ``nx ny nz`` and ``red green blue``
  (uchar), in ``ascii`` or ``binary_little_endian``; other elements after the vertices (faces)
  are ignored on reading.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

__all__ = [
    "EmptyCloudError",
    "PlyData",
    "deproject",
    "voxel_downsample",
    "uniform_downsample",
    "remove_statistical_outliers",
    "estimate_normals",
    "normalise",
    "mesh_area",
    "sample_mesh_area_weighted",
    "sample_mesh_poisson_disk",
    "read_ply",
    "write_ply",
]


class EmptyCloudError(ValueError):
    """A depth image or point cloud holds no usable point."""


def _as_points(points: np.ndarray, name: str = "points") -> np.ndarray:
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {p.shape}")
    return p


def _check_K(K: np.ndarray) -> np.ndarray:
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3):
        raise ValueError(f"K must be a 3x3 intrinsic matrix (eq. 7), got shape {K.shape}")
    if not (K[0, 0] > 0 and K[1, 1] > 0):
        raise ValueError(f"K must have positive focal lengths, got fx={K[0, 0]}, fy={K[1, 1]}")
    return K


def deproject(depth: np.ndarray, K: np.ndarray, *, return_pixels: bool = False):
    """Camera-frame points ``(N, 3)`` in metres from a depth image (eqs. 9-10).

    ``depth`` is ``(H, W)`` in metres (z along the optical axis); pixels with zero, negative or
    non-finite depth are dropped. ``x = (u - cx) / fx * z``, ``y = (v - cy) / fy * z``, with
    ``u`` the column and ``v`` the row. With ``return_pixels`` also returns the ``(N, 2)``
    integer ``(row, col)`` of each point, for looking up colours.
    """
    d = np.asarray(depth, dtype=np.float64)
    if d.ndim != 2:
        raise ValueError(f"depth must be a 2-D image (H, W), got shape {d.shape}")
    if d.size == 0:
        raise EmptyCloudError("depth image is empty (0 pixels)")
    K = _check_K(K)
    valid = np.isfinite(d) & (d > 0)
    if not valid.any():
        raise EmptyCloudError("depth image has no valid pixel (all zero, negative or NaN)")
    v, u = np.nonzero(valid)
    z = d[v, u]
    x = (u - K[0, 2]) / K[0, 0] * z
    y = (v - K[1, 2]) / K[1, 1] * z
    pts = np.column_stack([x, y, z])
    if return_pixels:
        return pts, np.column_stack([v, u])
    return pts


def voxel_downsample(points: np.ndarray, voxel_size: float, normals: np.ndarray | None = None,
                     colors: np.ndarray | None = None):
    """Centroid of each occupied voxel of edge ``voxel_size`` (m).

    Returns the ``(M, 3)`` points alone, or ``(points, normals, colors)`` when normals or colours
    are given (the missing one is ``None``). Output order is by voxel index (deterministic).
    """
    p = _as_points(points)
    if not voxel_size > 0:
        raise ValueError(f"voxel_size must be > 0 (metres), got {voxel_size}")
    if len(p) == 0:
        raise EmptyCloudError("cannot down-sample an empty cloud")
    keys = np.floor((p - p.min(axis=0)) / voxel_size).astype(np.int64)
    span = keys.max(axis=0) + 1
    if float(span[0]) * float(span[1]) * float(span[2]) < 2.0 ** 62:
        # one int64 per voxel, ordered as the rows (x, y, z) lexicographically
        packed = (keys[:, 0] * span[1] + keys[:, 1]) * span[2] + keys[:, 2]
        _, inverse, counts = np.unique(packed, return_inverse=True, return_counts=True)
    else:
        _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    m = len(counts)

    def mean(a: np.ndarray) -> np.ndarray:
        a = np.asarray(a, dtype=np.float64)
        out = np.column_stack([np.bincount(inverse, weights=a[:, c], minlength=m)
                               for c in range(a.shape[1])])
        return out / counts[:, None]

    out_p = mean(p)
    if normals is None and colors is None:
        return out_p
    out_n = out_c = None
    if normals is not None:
        n = _as_points(normals, "normals")
        if len(n) != len(p):
            raise ValueError(f"normals has {len(n)} rows, points has {len(p)}")
        out_n = mean(n)
        norm = np.linalg.norm(out_n, axis=1, keepdims=True)
        out_n = out_n / np.where(norm > 1e-12, norm, 1.0)
    if colors is not None:
        c = _as_points(colors, "colors")
        if len(c) != len(p):
            raise ValueError(f"colors has {len(c)} rows, points has {len(p)}")
        out_c = mean(c)
    return out_p, out_n, out_c


def uniform_downsample(points: np.ndarray, every_k: int) -> tuple[np.ndarray, np.ndarray]:
    """Every ``every_k``-th point, starting at the first: ``(points, indices)``."""
    p = _as_points(points)
    if not isinstance(every_k, (int, np.integer)) or every_k < 1:
        raise ValueError(f"every_k must be an integer >= 1, got {every_k!r}")
    idx = np.arange(0, len(p), int(every_k))
    return p[idx], idx


def remove_statistical_outliers(points: np.ndarray, k: int = 16, std_ratio: float = 2.0
                                ) -> tuple[np.ndarray, np.ndarray]:
    """Drop points whose mean distance to their ``k`` nearest neighbours exceeds the cloud's
    mean of that distance by more than ``std_ratio`` standard deviations.

    Returns ``(kept_points, keep_mask)``.
    """
    p = _as_points(points)
    if k < 1:
        raise ValueError(f"k must be >= 1, got {k}")
    if len(p) <= k:
        raise ValueError(f"need more than k={k} points for outlier removal, got {len(p)}")
    dist, _ = cKDTree(p).query(p, k=k + 1)
    mean_d = dist[:, 1:].mean(axis=1)
    keep = mean_d <= mean_d.mean() + std_ratio * mean_d.std()
    return p[keep], keep


def estimate_normals(points: np.ndarray, k: int = 16,
                     camera: np.ndarray | tuple[float, float, float] = (0.0, 0.0, 0.0)
                     ) -> np.ndarray:
    """Unit normals ``(N, 3)`` by local PCA over the ``k`` nearest neighbours, each flipped to
    point towards ``camera`` (the viewpoint, m; the camera-frame origin by default)."""
    p = _as_points(points)
    if k < 3:
        raise ValueError(f"k must be >= 3 to fit a plane, got {k}")
    if len(p) < 3:
        raise ValueError(f"need at least 3 points to estimate normals, got {len(p)}")
    k = min(k, len(p))
    _, idx = cKDTree(p).query(p, k=k)
    nb = p[idx]                                     # (N, k, 3)
    centred = nb - nb.mean(axis=1, keepdims=True)
    cov = np.einsum("nki,nkj->nij", centred, centred)
    _, vecs = np.linalg.eigh(cov)                   # ascending eigenvalues
    n = vecs[:, :, 0]
    view = np.asarray(camera, dtype=np.float64).reshape(1, 3) - p
    flip = np.einsum("ni,ni->n", n, view) < 0
    n[flip] *= -1
    return n


def normalise(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Centre on the centroid and scale so that the farthest point is at distance 1.

    Returns ``(normalised_points, centroid, scale)`` with ``points = normalised * scale +
    centroid``.
    """
    p = _as_points(points)
    if len(p) == 0:
        raise EmptyCloudError("cannot normalise an empty cloud")
    c = p.mean(axis=0)
    scale = float(np.linalg.norm(p - c, axis=1).max())
    if scale == 0:
        raise ValueError("cannot normalise a cloud whose points all coincide")
    return (p - c) / scale, c, scale


def _mesh_arrays(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    v = _as_points(vertices, "vertices")
    f = np.asarray(faces)
    if f.ndim != 2 or f.shape[1] != 3 or not np.issubdtype(f.dtype, np.integer):
        raise ValueError(f"faces must be an (F, 3) integer array, got shape {f.shape}, "
                         f"dtype {f.dtype}")
    if len(f) == 0:
        raise ValueError("mesh has no faces")
    if f.min() < 0 or f.max() >= len(v):
        raise ValueError(f"faces index vertices 0..{len(v) - 1}, got {f.min()}..{f.max()}")
    return v, f


def mesh_area(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area (m^2) of each triangle of the mesh."""
    v, f = _mesh_arrays(vertices, faces)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)


def sample_mesh_area_weighted(vertices: np.ndarray, faces: np.ndarray, n: int,
                              rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``n`` points uniformly on the surface of a triangle mesh (§5.1.1): triangles are drawn
    with probability proportional to their area, then a uniform point inside each by
    barycentric interpolation. Returns ``(points, normals)``; normals are the face normals
    (right-hand winding, so outward for a consistently wound closed mesh)."""
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    v, f = _mesh_arrays(vertices, faces)
    areas = mesh_area(v, f)
    total = areas.sum()
    if not total > 0:
        raise ValueError("mesh has no area (all triangles are degenerate)")
    tri = rng.choice(len(f), size=n, p=areas / total)
    r1 = np.sqrt(rng.random(n))
    r2 = rng.random(n)
    a, b, c = v[f[tri, 0]], v[f[tri, 1]], v[f[tri, 2]]
    pts = (1 - r1)[:, None] * a + (r1 * (1 - r2))[:, None] * b + (r1 * r2)[:, None] * c
    fn = np.cross(b - a, c - a)
    fn /= np.linalg.norm(fn, axis=1, keepdims=True)
    return pts, fn


def sample_mesh_poisson_disk(vertices: np.ndarray, faces: np.ndarray, n: int,
                             rng: np.random.Generator, oversample: int = 5
                             ) -> tuple[np.ndarray, np.ndarray]:
    """``n`` well-spaced surface points (§5.1.2, blue noise) by weighted sample elimination.

    Candidates are ``oversample * n`` area-weighted samples; each candidate's weight is
    ``sum_j (1 - d_ij / (2 r_max))^8`` over the candidates within ``2 r_max``, with ``r_max`` the
    disk radius of ``n`` points packed on the surface area. The heaviest candidate is removed and
    its neighbours' weights updated until ``n`` remain. Returns ``(points, normals)``.
    """
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    if oversample < 2:
        raise ValueError(f"oversample must be >= 2, got {oversample}")
    v, f = _mesh_arrays(vertices, faces)
    total = mesh_area(v, f).sum()
    if not total > 0:
        raise ValueError("mesh has no area (all triangles are degenerate)")
    cand, cn = sample_mesh_area_weighted(v, f, oversample * n, rng)
    r_max = np.sqrt(total / (2.0 * np.sqrt(3.0) * n))
    rad = 2.0 * r_max
    tree = cKDTree(cand)
    pairs = tree.query_pairs(rad, output_type="ndarray")
    d = np.linalg.norm(cand[pairs[:, 0]] - cand[pairs[:, 1]], axis=1)
    w_pair = (1.0 - d / rad) ** 8
    m = len(cand)
    weights = np.zeros(m)
    np.add.at(weights, pairs[:, 0], w_pair)
    np.add.at(weights, pairs[:, 1], w_pair)
    # adjacency in CSR form
    both_i = np.concatenate([pairs[:, 0], pairs[:, 1]])
    both_j = np.concatenate([pairs[:, 1], pairs[:, 0]])
    both_w = np.concatenate([w_pair, w_pair])
    order = np.argsort(both_i, kind="stable")
    nb_j, nb_w = both_j[order], both_w[order]
    start = np.searchsorted(both_i[order], np.arange(m + 1))
    alive = np.ones(m, dtype=bool)
    heap = [(-weights[i], i) for i in range(m)]
    heapq.heapify(heap)
    remaining = m
    while remaining > n:
        negw, i = heapq.heappop(heap)
        if not alive[i] or -negw != weights[i]:
            continue
        alive[i] = False
        remaining -= 1
        js, ws = nb_j[start[i]:start[i + 1]], nb_w[start[i]:start[i + 1]]
        for j, wj in zip(js.tolist(), ws.tolist()):
            if alive[j]:
                weights[j] -= wj
                heapq.heappush(heap, (-weights[j], j))
    return cand[alive], cn[alive]


# --------------------------------------------------------------------------------------- PLY

@dataclass
class PlyData:
    """The vertex data of a PLY file: points (m), optional unit normals, colours in [0, 1]."""

    points: np.ndarray
    normals: np.ndarray | None = None
    colors: np.ndarray | None = None


_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
    "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}


def write_ply(path: str | Path, points: np.ndarray, normals: np.ndarray | None = None,
              colors: np.ndarray | None = None, *, binary: bool = True) -> Path:
    """Write a PLY point cloud (``binary_little_endian`` or ``ascii``).

    Coordinates and normals are stored as ``double`` so that a round trip is exact; colours in
    [0, 1] are stored as ``uchar`` (x 255, rounded).
    """
    p = _as_points(points)
    cols = [("x", "f8"), ("y", "f8"), ("z", "f8")]
    fields = [p[:, 0], p[:, 1], p[:, 2]]
    if normals is not None:
        nrm = _as_points(normals, "normals")
        if len(nrm) != len(p):
            raise ValueError(f"normals has {len(nrm)} rows, points has {len(p)}")
        cols += [("nx", "f8"), ("ny", "f8"), ("nz", "f8")]
        fields += [nrm[:, 0], nrm[:, 1], nrm[:, 2]]
    if colors is not None:
        c = _as_points(colors, "colors")
        if len(c) != len(p):
            raise ValueError(f"colors has {len(c)} rows, points has {len(p)}")
        if c.min() < 0 or c.max() > 1:
            raise ValueError("colors must lie in [0, 1]")
        c8 = np.rint(c * 255).astype(np.uint8)
        cols += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
        fields += [c8[:, 0], c8[:, 1], c8[:, 2]]
    rec = np.empty(len(p), dtype=[(nm, "<" + t) for nm, t in cols])
    for (nm, _), a in zip(cols, fields):
        rec[nm] = a
    names = {"f8": "double", "u1": "uchar"}
    header = ["ply", f"format {'binary_little_endian' if binary else 'ascii'} 1.0",
              "comment robosphere point cloud", f"element vertex {len(p)}"]
    header += [f"property {names[t]} {nm}" for nm, t in cols]
    header.append("end_header")
    path = Path(path)
    with open(path, "wb") as fh:
        fh.write(("\n".join(header) + "\n").encode("ascii"))
        if binary:
            fh.write(rec.tobytes())
        else:
            lines = []
            for row in rec.tolist():
                lines.append(" ".join(repr(x) if isinstance(x, float) else str(x) for x in row))
            fh.write(("\n".join(lines) + ("\n" if lines else "")).encode("ascii"))
    return path


def read_ply(path: str | Path) -> PlyData:
    """Read the vertex element of a PLY file (ascii or binary_little_endian).

    Needs ``x y z``; ``nx ny nz`` and ``red green blue`` are read when present (colours are
    returned in [0, 1]). Raises :class:`ValueError` naming what is malformed.
    """
    raw = Path(path).read_bytes()
    end = raw.find(b"end_header")
    if not raw.startswith(b"ply") or end < 0:
        raise ValueError(f"{path}: not a PLY file (needs 'ply' ... 'end_header')")
    nl = raw.find(b"\n", end)
    body = raw[nl + 1:] if nl >= 0 else b""
    lines = raw[:end].decode("ascii", errors="replace").splitlines()
    fmt = None
    elements: list[tuple[str, int, list[tuple[str, str]]]] = []
    for line in lines[1:]:
        tok = line.split()
        if not tok or tok[0] in ("comment", "obj_info"):
            continue
        if tok[0] == "format":
            fmt = tok[1]
        elif tok[0] == "element":
            elements.append((tok[1], int(tok[2]), []))
        elif tok[0] == "property":
            if not elements:
                raise ValueError(f"{path}: property before any element")
            if tok[1] == "list":
                elements[-1][2].append((tok[-1], "list"))
            else:
                if tok[1] not in _PLY_TYPES:
                    raise ValueError(f"{path}: unknown PLY type {tok[1]!r}")
                elements[-1][2].append((tok[2], _PLY_TYPES[tok[1]]))
    if fmt not in ("ascii", "binary_little_endian"):
        raise ValueError(f"{path}: format {fmt!r} not supported; "
                         "allowed: ascii, binary_little_endian")
    if not elements or elements[0][0] != "vertex":
        raise ValueError(f"{path}: the first element must be 'vertex'")
    _, count, props = elements[0]
    if any(t == "list" for _, t in props):
        raise ValueError(f"{path}: list properties in the vertex element are not supported")
    names = [nm for nm, _ in props]
    for need in ("x", "y", "z"):
        if need not in names:
            raise ValueError(f"{path}: vertex element lacks property {need!r}")
    if fmt == "binary_little_endian":
        dt = np.dtype([(nm, "<" + t) for nm, t in props])
        if len(body) < dt.itemsize * count:
            raise ValueError(f"{path}: truncated binary body ({len(body)} bytes for {count} "
                             f"vertices of {dt.itemsize} bytes)")
        rec = np.frombuffer(body, dtype=dt, count=count)
        col = {nm: rec[nm].astype(np.float64) for nm in names}
    else:
        text = body.decode("ascii", errors="replace").split("\n")
        rows = [ln.split() for ln in text[:count]]
        if len(rows) < count or any(len(r) < len(names) for r in rows):
            raise ValueError(f"{path}: ascii body has fewer than {count} complete vertex rows")
        arr = np.array([r[:len(names)] for r in rows], dtype=np.float64).reshape(count,
                                                                                   len(names))
        col = {nm: arr[:, i] for i, nm in enumerate(names)}
    pts = np.column_stack([col["x"], col["y"], col["z"]])
    normals = colors = None
    if all(k in col for k in ("nx", "ny", "nz")):
        normals = np.column_stack([col["nx"], col["ny"], col["nz"]])
    if all(k in col for k in ("red", "green", "blue")):
        colors = np.column_stack([col["red"], col["green"], col["blue"]])
        if dict(props)["red"][0] in "ui":            # integer channels are 0..255
            colors = colors / 255.0                    # float channels are already 0..1
    return PlyData(pts, normals, colors)
