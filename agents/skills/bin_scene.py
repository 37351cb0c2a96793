"""Meshes of the seed's five bin-picking shapes and synthetic depth scenes of them.

Seed 001 (Fig. 21) tests a cube, a rectangular block, a cone, a star and a sphere. The seed
gives no sizes; these are palm-sized parts a two-finger gripper with 8 cm stroke can hold:

=============  ===============================================  =========================
shape          size (m)                                         symmetry
=============  ===============================================  =========================
cube           edge 0.040                                       24 rotations
block          0.060 x 0.040 x 0.025                            4 rotations (D2)
cone           radius 0.025, height 0.050 (48 facets)           continuous about its axis
star           5-point star prism, radii 0.030 / 0.013, h 0.020 10 rotations
sphere         radius 0.022 (icosphere, 320 faces)              all rotations
lbracket       L-profile 0.06 x 0.04, arms 0.015/0.02, h 0.025  none (the asymmetric part)
chamfered      0.060 x 0.040 x 0.025 block, one 0.012 chamfer   none, but near-D2
=============  ===============================================  =========================

Mesh frames: the origin is the centre of the bounding box, faces wound counter-clockwise seen
from outside (outward normals). ``convex_parts`` lists a convex decomposition for physics
engines (the star's is five kites; the L's two boxes).

Synthetic scenes (for PPF tests and benchmarks, independent of pybullet): objects are dropped
at random poses into a bin of given size, overlapping allowed, and viewed by a pin-hole camera
with the seed's intrinsics (Table 2). The depth image is made by z-buffering dense surface
samples (objects) and by intersecting pixel rays with the bin floor analytically; the noise
model is the stereo one of the D435: ``sigma_z = z^2 * sigma_disp / (f * baseline)`` with
``sigma_disp = 0.08 px`` and ``baseline = 0.05 m``, plus flying pixels (depth edge pixels
blended between foreground and background) and 1 % random dropouts. Pose metrics ADD and
ADD-S (Hinterstoisser 2012) live here too.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from agents.skills.pointcloud import mesh_area, sample_mesh_area_weighted

__all__ = [
    "SHAPES",
    "ShapeMesh",
    "make_shape",
    "SEED_INTRINSICS",
    "SyntheticScene",
    "synthetic_bin_scene",
    "stereo_depth_noise",
    "add_error",
    "adds_error",
]

SHAPES: tuple[str, ...] = ("cube", "block", "cone", "star", "sphere")
EXTRA_SHAPES: tuple[str, ...] = ("lbracket", "chamfered")

#: Intrinsics of the seed's RealSense D435 at 640 x 480 (Table 2, eq. 7).
SEED_INTRINSICS = np.array([[611.0, 0.0, 313.0], [0.0, 610.0, 231.0], [0.0, 0.0, 1.0]])


@dataclass
class ShapeMesh:
    """A closed triangle mesh (m) with its name, colour and convex decomposition."""

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    color: tuple[float, float, float]
    convex_parts: list[np.ndarray] = field(default_factory=list)

    @property
    def diameter(self) -> float:
        """Largest distance between two vertices (m)."""
        v = self.vertices
        d = np.linalg.norm(v[:, None, :] - v[None, :, :], axis=-1)
        return float(d.max())


def _box(sx: float, sy: float, sz: float) -> tuple[np.ndarray, np.ndarray]:
    hx, hy, hz = sx / 2, sy / 2, sz / 2
    v = np.array([[x, y, z] for z in (-hz, hz) for y in (-hy, hy) for x in (-hx, hx)])
    f = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
                  [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]])
    return v, f


def _extrude(poly: np.ndarray, height: float, kernel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Prism over a counter-clockwise polygon that is star-shaped about ``kernel``."""
    n = len(poly)
    hz = height / 2
    bottom = np.column_stack([poly, np.full(n, -hz)])
    top = np.column_stack([poly, np.full(n, hz)])
    cb = np.array([[kernel[0], kernel[1], -hz]])
    ct = np.array([[kernel[0], kernel[1], hz]])
    v = np.vstack([bottom, top, cb, ct])
    ib, it = 2 * n, 2 * n + 1
    faces = []
    for i in range(n):
        j = (i + 1) % n
        faces.append([ib, j, i])              # bottom, seen from below
        faces.append([it, n + i, n + j])      # top
        faces.append([i, j, n + j])           # side
        faces.append([i, n + j, n + i])
    return v, np.array(faces)


def _icosphere(radius: float, subdiv: int) -> tuple[np.ndarray, np.ndarray]:
    t = (1 + 5 ** 0.5) / 2
    v = [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t],
         [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]]
    f = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
         [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
         [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]]
    verts = [np.array(p, float) / np.linalg.norm(p) for p in v]
    for _ in range(subdiv):
        cache: dict[tuple[int, int], int] = {}

        def mid(a: int, b: int) -> int:
            key = (min(a, b), max(a, b))
            if key not in cache:
                m = verts[a] + verts[b]
                verts.append(m / np.linalg.norm(m))
                cache[key] = len(verts) - 1
            return cache[key]

        nf = []
        for a, b, c in f:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            nf += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
        f = nf
    return np.array(verts) * radius, np.array(f)


def _cone(radius: float, height: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    ang = 2 * np.pi * np.arange(n) / n
    # bounding-box centre at the origin: base at -h/2, apex at +h/2
    base = np.column_stack([radius * np.cos(ang), radius * np.sin(ang), np.full(n, -height / 2)])
    v = np.vstack([base, [[0, 0, height / 2]], [[0, 0, -height / 2]]])
    apex, cb = n, n + 1
    f = []
    for i in range(n):
        j = (i + 1) % n
        f.append([i, j, apex])
        f.append([cb, j, i])
    return v, np.array(f)


def make_shape(name: str) -> ShapeMesh:
    """The mesh of one of :data:`SHAPES` (or ``lbracket``, ``chamfered``)."""
    if name == "cube":
        v, f = _box(0.04, 0.04, 0.04)
        return ShapeMesh(name, v, f, (0.85, 0.15, 0.15), [v])
    if name == "block":
        v, f = _box(0.06, 0.04, 0.025)
        return ShapeMesh(name, v, f, (0.15, 0.35, 0.85), [v])
    if name == "cone":
        v, f = _cone(0.025, 0.05, 48)
        return ShapeMesh(name, v, f, (0.95, 0.75, 0.1), [v[:-1]])
    if name == "sphere":
        v, f = _icosphere(0.022, 2)
        return ShapeMesh(name, v, f, (0.2, 0.75, 0.25), [v])
    if name == "star":
        k = 5
        ang = np.pi / 2 + np.pi * np.arange(2 * k) / k
        r = np.where(np.arange(2 * k) % 2 == 0, 0.030, 0.013)
        poly = np.column_stack([r * np.cos(ang), r * np.sin(ang)])
        v, f = _extrude(poly, 0.02, np.zeros(2))
        # centre the bounding box
        shift = (v.max(axis=0) + v.min(axis=0)) / 2
        v = v - shift
        parts = []
        for i in range(k):
            quad = np.array([[0, 0], poly[(2 * i - 1) % (2 * k)], poly[2 * i],
                             poly[(2 * i + 1) % (2 * k)]])
            q3 = np.vstack([np.column_stack([quad, np.full(4, -0.01)]),
                            np.column_stack([quad, np.full(4, 0.01)])]) - shift
            parts.append(q3)
        return ShapeMesh(name, v, f, (0.1, 0.8, 0.85), parts)
    if name == "lbracket":
        poly = np.array([[0, 0], [0.06, 0], [0.06, 0.015], [0.02, 0.015], [0.02, 0.04],
                         [0, 0.04]])
        v, f = _extrude(poly, 0.025, np.array([0.01, 0.0075]))
        shift = (v.max(axis=0) + v.min(axis=0)) / 2
        v = v - shift
        a, _ = _box(0.06, 0.015, 0.025)
        b, _ = _box(0.02, 0.04, 0.025)
        parts = [a + np.array([0.03, 0.0075, 0]) - shift * [1, 1, 0],
                 b + np.array([0.01, 0.02, 0]) - shift * [1, 1, 0]]
        return ShapeMesh(name, v, f, (0.6, 0.4, 0.2), parts)
    if name == "chamfered":
        poly = np.array([[0, 0], [0.06, 0], [0.06, 0.04], [0.012, 0.04], [0, 0.028]])
        v, f = _extrude(poly, 0.025, np.array([0.03, 0.02]))
        shift = (v.max(axis=0) + v.min(axis=0)) / 2
        v = v - shift
        return ShapeMesh(name, v, f, (0.3, 0.3, 0.35), [v[:-2]])
    raise ValueError(f"unknown shape {name!r}; allowed: {', '.join(SHAPES + EXTRA_SHAPES)}")


# ------------------------------------------------------------------------------ pose metrics

def _apply(T: np.ndarray, p: np.ndarray) -> np.ndarray:
    return p @ T[:3, :3].T + T[:3, 3]


def add_error(pose_est: np.ndarray, pose_gt: np.ndarray, model_points: np.ndarray) -> float:
    """ADD: mean distance (m) between model points under the two poses."""
    return float(np.linalg.norm(_apply(pose_est, model_points) - _apply(pose_gt, model_points),
                                axis=1).mean())


def adds_error(pose_est: np.ndarray, pose_gt: np.ndarray, model_points: np.ndarray) -> float:
    """ADD-S: mean distance (m) from each model point under the estimate to the closest model
    point under the truth — the symmetric-object form of ADD."""
    d, _ = cKDTree(_apply(pose_gt, model_points)).query(_apply(pose_est, model_points))
    return float(d.mean())


# --------------------------------------------------------------------------- synthetic scenes

def stereo_depth_noise(depth: np.ndarray, rng: np.random.Generator, fx: float = 611.0,
                       baseline: float = 0.05, sigma_disp: float = 0.08) -> np.ndarray:
    """Add the stereo depth noise ``sigma_z = z^2 sigma_disp / (fx * baseline)`` (m) to the
    valid pixels of ``depth`` (m)."""
    d = np.array(depth, dtype=np.float64)
    ok = d > 0
    sigma = d[ok] ** 2 * sigma_disp / (fx * baseline)
    d[ok] += rng.normal(0.0, 1.0, ok.sum()) * sigma
    return d


@dataclass
class SyntheticScene:
    """A rendered bin: depth (m, 0 = no data), camera intrinsics, the camera pose in the world
    (4x4, camera -> world), the objects' shapes and their true poses in the camera frame."""

    depth: np.ndarray
    K: np.ndarray
    cam_to_world: np.ndarray
    shapes: list[str]
    poses_cam: list[np.ndarray]
    labels: np.ndarray  # per pixel: object index, -1 floor, -2 no data
    visibility: np.ndarray  # per object: visible pixels / pixels it would cover alone


def look_at(eye: np.ndarray, target: np.ndarray, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Camera -> world transform of an OpenCV camera (x right, y down, z forward) at ``eye``
    looking at ``target``."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, float))
    if np.linalg.norm(x) < 1e-9:
        x = np.cross(z, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye
    return T


def synthetic_bin_scene(shapes: list[str | ShapeMesh], rng: np.random.Generator, *, bin_size: float = 0.16,
                        cam_height: float = 0.55, width: int = 640, height: int = 480,
                        K: np.ndarray | None = None, noise: bool = True,
                        flying_pixels: bool = True, dropout: float = 0.01,
                        samples_per_m2: float = 4.0e6) -> SyntheticScene:
    """Render a depth image of ``shapes`` lying at random poses in a square bin (world z = 0 is
    the floor), seen from ``cam_height`` above it by a slightly tilted camera.

    Objects are stacked in random order: each rests on the floor or on top of what is below it
    (a coarse height map), so they touch and overlap the way parts in a bin do. ``visibility``
    gives each object's visible fraction (before dropouts). An entry of ``shapes`` may be a
    :class:`ShapeMesh` instead of a name (e.g. a scanned part loaded from a mesh file).
    """
    K = SEED_INTRINSICS.copy() if K is None else np.asarray(K, float)
    eye = np.array([0.04, -0.06, cam_height])
    cam_to_world = look_at(eye, np.array([0.0, 0.0, 0.0]))
    world_to_cam = np.linalg.inv(cam_to_world)
    depth = np.full((height, width), np.inf)
    labels = np.full((height, width), -2, dtype=np.int64)
    # floor: intersect each pixel ray with z_world = 0
    vv, uu = np.mgrid[0:height, 0:width]
    rays = np.stack([(uu - K[0, 2]) / K[0, 0], (vv - K[1, 2]) / K[1, 1], np.ones_like(uu, float)],
                    axis=-1)
    rw = rays @ cam_to_world[:3, :3].T
    t = -eye[2] / rw[..., 2]
    hit = eye + t[..., None] * rw
    inside = (np.abs(hit[..., 0]) < bin_size / 2) & (np.abs(hit[..., 1]) < bin_size / 2) & (t > 0)
    depth[inside] = t[inside]           # ray z-component in camera frame is 1
    labels[inside] = -1
    # coarse height map for stacking
    cell = 0.01
    ncell = int(np.ceil(bin_size / cell))
    hmap = np.zeros((ncell, ncell))
    poses_cam: list[np.ndarray] = []
    own = np.zeros(len(shapes))
    stack_order = rng.permutation(len(shapes))
    poses_by_index: dict[int, np.ndarray] = {}
    for i in stack_order.tolist():
        mesh = shapes[i] if isinstance(shapes[i], ShapeMesh) else make_shape(shapes[i])
        R = Rotation.random(random_state=rng.integers(2 ** 31)).as_matrix()
        v = mesh.vertices @ R.T
        half = (v.max(axis=0) - v.min(axis=0)) / 2
        margin = bin_size / 2 - half[:2] - 0.005
        xy = rng.uniform(-np.maximum(margin, 0.0), np.maximum(margin, 0.0))
        lo = np.clip(((xy - half[:2] + bin_size / 2) / cell).astype(int), 0, ncell - 1)
        hi = np.clip(((xy + half[:2] + bin_size / 2) / cell).astype(int), 0, ncell - 1)
        base = hmap[lo[0]:hi[0] + 1, lo[1]:hi[1] + 1].max()
        # sink a little into what is below so that objects overlap in the image
        zc = base + half[2] - (0.3 * half[2] if base > 0 else 0.0)
        hmap[lo[0]:hi[0] + 1, lo[1]:hi[1] + 1] = np.maximum(
            hmap[lo[0]:hi[0] + 1, lo[1]:hi[1] + 1], zc + half[2])
        T_world = np.eye(4)
        T_world[:3, :3] = R
        T_world[:3, 3] = [xy[0], xy[1], zc]
        T_cam = world_to_cam @ T_world
        poses_by_index[i] = T_cam
        area = mesh_area(mesh.vertices, mesh.faces).sum()
        n = int(area * samples_per_m2)
        pts, _ = sample_mesh_area_weighted(mesh.vertices, mesh.faces, n, rng)
        pc = _apply(T_cam, pts)
        z = pc[:, 2]
        u = np.rint(pc[:, 0] / z * K[0, 0] + K[0, 2]).astype(int)
        w = np.rint(pc[:, 1] / z * K[1, 1] + K[1, 2]).astype(int)
        ok = (u >= 0) & (u < width) & (w >= 0) & (w < height) & (z > 0)
        u, w, z = u[ok], w[ok], z[ok]
        # z-buffer: the nearest sample per pixel
        flat = w * width + u
        order = np.lexsort((z, flat))
        flat, z = flat[order], z[order]
        first = np.r_[True, flat[1:] != flat[:-1]]
        flat, z = flat[first], z[first]
        own[i] = len(flat)
        cur = depth.reshape(-1)
        closer = z < cur[flat]
        cur[flat[closer]] = z[closer]
        labels.reshape(-1)[flat[closer]] = i
    poses_cam = [poses_by_index[i] for i in range(len(shapes))]
    seen = np.bincount(labels[labels >= 0], minlength=len(shapes))[: len(shapes)]
    visibility = seen / np.maximum(own, 1)
    depth[~np.isfinite(depth)] = 0.0
    if flying_pixels:
        # pixels on a depth edge take a blend of the two sides (stereo matching at borders)
        dpad = np.pad(depth, 1, mode="edge")
        right = dpad[1:-1, 2:]
        edge = (np.abs(right - depth) > 0.01) & (depth > 0) & (right > 0)
        blend = rng.random(edge.sum())
        depth[edge] = blend * depth[edge] + (1 - blend) * right[edge]
    if noise:
        depth = stereo_depth_noise(depth, rng, fx=K[0, 0])
    if dropout > 0:
        drop = rng.random(depth.shape) < dropout
        depth[drop] = 0.0
        labels[drop] = -2
    names = [s.name if isinstance(s, ShapeMesh) else s for s in shapes]
    return SyntheticScene(depth, K, cam_to_world, names, poses_cam, labels, visibility)
