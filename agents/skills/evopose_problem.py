"""The EvoPose pose problem: camera, chromosome, projection and the fitness of equation (11).

Seed: Rossi, Abderrahim & Díaz, "Tracking moving optima", Evolutionary Computation 16(1), 2008,
section 4 ("The Pose Problem"), and the EvoPose slides of ``000_84c9ecc16b59097e.txt``.

Conventions (the seed names the six genes but not the angle order; chosen here and kept
everywhere in robosphere):

- **Chromosome** ``s = (Tx, Ty, Tz, alpha, beta, gamma)``: translation of the object origin in
  the camera frame (metres; the camera sits at the origin looking along +Z, X right, Y down as
  in OpenCV) and three rotation angles in radians.
- **Rotation** ``R = Rz(gamma) @ Ry(beta) @ Rx(alpha)``: rotate the model about the camera's
  fixed X axis by alpha, then about fixed Y by beta, then about fixed Z by gamma (extrinsic
  x-y-z, equal to intrinsic z-y'-x''; scipy's ``Rotation.from_euler("xyz", ...)``). Angles are
  periodic; :func:`wrap_angles` folds them into ``[-pi, pi)``.
- **Projection**: a model point ``X`` goes to camera coordinates ``x = R X + t`` and to pixels
  ``K x / x_z``. Points with ``x_z <= z_min`` (behind or on the camera plane) have no image;
  their distance to every image point is ``behind_px`` (a large constant), so a pose that puts
  the model behind the camera is never good.
- **Fitness, equation (11)**: ``d(s) = sum_i min_j |p_i - m_j(s)|`` over image points ``p_i``
  and projected model points ``m_j(s)``, in pixels; ``|P|*|M|`` distances per individual,
  computed for a whole population at once (numpy; :func:`fitness_eq11_torch` does the same on a
  torch device — a GPU when present).
- **Robust fitness** (the seed says the mean distance alone has poor local minima when false
  positives are spread in the image): each nearest distance is truncated at ``tau`` pixels, so a
  false positive costs at most ``tau`` whatever the pose, and the model-to-image direction
  ``sum_j min(min_i |m_j(s) - p_i|, tau)`` is added with weight ``w_model``, so a pose that
  piles the whole model onto a few image points is penalised. ``tau`` anneals geometrically
  from ``tau_start`` to ``tau_end`` during a run (wide basin first, precise fit last); see
  :func:`annealed_tau`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "BEHIND_PX",
    "MIN_IMAGE_POINTS",
    "PoseProblem",
    "annealed_tau",
    "chromosome_from_pose",
    "fitness_eq11",
    "finite_array",
    "fitness_eq11_torch",
    "hull_visibility",
    "make_intrinsics",
    "mutual_fitness",
    "nearest_distances",
    "pose_from_chromosome",
    "project",
    "robust_fitness",
    "rotation_matrices",
    "validate_image_points",
    "validate_intrinsics",
    "validate_model_points",
    "wrap_angles",
]

#: Distance (px) charged between an image point and a model point behind the camera.
BEHIND_PX = 1.0e4
#: Smallest depth (m) a model point may have to be projected.
Z_MIN = 1.0e-3
#: Fewest image points a pose can be estimated from: fewer than 3 points leave a continuum of
#: poses that fit them exactly (with 3, P3P has finitely many).
MIN_IMAGE_POINTS = 3


# ----------------------------------------------------------------------------- validation
def finite_array(value, name: str, shape: tuple[int, ...], *, described: str | None = None,
                 rows: str = "", finite: str = "") -> np.ndarray:
    """``value`` as a float array of ``shape`` with finite entries, or ``ValueError`` naming
    ``name``: not numbers (``described`` says what it should be, default the shape), another
    shape (``rows`` adds what the rows are), NaN or inf (``finite`` adds to the message)."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a {described or shape} array of numbers: {exc}") from None
    if a.shape != shape:
        raise ValueError(f"{name} must have shape {shape}{rows}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite{finite}")
    return a


def validate_intrinsics(K) -> np.ndarray:
    """``K`` as a float (3, 3) pinhole matrix, or ``ValueError`` saying what is wrong.

    Allowed: finite, ``K[0,0] > 0`` and ``K[1,1] > 0`` (focal lengths in px), bottom row
    ``[0, 0, 1]``.
    """
    k = finite_array(K, "K", (3, 3), described="3x3", finite=" (no NaN or inf)")
    if k[0, 0] <= 0 or k[1, 1] <= 0:
        raise ValueError(f"K focal lengths must be > 0, got fx={k[0, 0]}, fy={k[1, 1]}")
    if not np.allclose(k[2], [0.0, 0.0, 1.0]):
        raise ValueError(f"K bottom row must be [0, 0, 1], got {k[2].tolist()}")
    cond = np.linalg.cond(k)
    if not np.isfinite(cond) or cond > 1e12:
        raise ValueError(f"K is singular or nearly so (condition number {cond:.3g}): pixels cannot "
                         "be mapped back to rays")
    return k


def validate_model_points(model_points) -> np.ndarray:
    """Model points as a float (M, 3) array; refuses fewer than 3 points, NaN/inf, two points
    at the same place (closer than 1e-9 of the model's size: a corner listed twice makes the
    nearest-point fitness count it twice) and collinear point sets, which do not fix a pose."""
    try:
        m = np.asarray(model_points, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"model_points must be an (M, 3) array of numbers: {exc}") from None
    if m.ndim != 2 or m.shape[1] != 3:
        raise ValueError(f"model_points must have shape (M, 3), got {m.shape}")
    if m.shape[0] < 3:
        raise ValueError(f"model_points needs at least 3 points to fix a pose, got {m.shape[0]}")
    if not np.all(np.isfinite(m)):
        raise ValueError("model_points contains NaN or inf")
    c = m - m.mean(axis=0)
    sv = np.linalg.svd(c, compute_uv=False)
    if sv[0] <= 1e-12 or sv[1] <= 1e-9 * sv[0]:
        raise ValueError("model_points are collinear (or all coincident): a pose about their "
                         "line is undetermined; give at least 3 non-collinear points")
    d = np.sqrt(((m[:, None, :] - m[None, :, :]) ** 2).sum(-1))
    d[np.diag_indices(len(m))] = np.inf
    if d.min() <= 1e-9 * sv[0]:
        i, j = np.unravel_index(int(np.argmin(d)), d.shape)
        raise ValueError(f"model_points has coincident points (rows {min(i, j)} and {max(i, j)} "
                         f"at {m[i].tolist()}): give each corner once")
    return m


def validate_image_points(image_points, min_points: int = 1) -> np.ndarray:
    """Image points as a float (P, 2) array in pixels; refuses an empty image, fewer than
    ``min_points`` points (a pose solve asks for :data:`MIN_IMAGE_POINTS`) and NaN/inf."""
    try:
        p = np.asarray(image_points, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"image_points must be a (P, 2) array of numbers: {exc}") from None
    if p.ndim == 1 and p.size == 0:
        p = p.reshape(0, 2)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"image_points must have shape (P, 2), got {p.shape}")
    if p.shape[0] == 0:
        raise ValueError("image_points is empty: there is nothing to fit (need at least 1 point)")
    if not np.all(np.isfinite(p)):
        bad = int(np.argwhere(~np.all(np.isfinite(p), axis=1))[0, 0])
        raise ValueError(f"image_points contains NaN or inf (row {bad}: {p[bad].tolist()})")
    if p.shape[0] < min_points:
        raise ValueError(f"image_points has {p.shape[0]} points, fewer than the {min_points} a pose "
                         "needs: fewer points leave a continuum of poses that fit them exactly")
    return p


def make_intrinsics(f: float, cx: float = 0.0, cy: float = 0.0, fy: float | None = None) -> np.ndarray:
    """Pinhole intrinsics ``[[f, 0, cx], [0, fy, cy], [0, 0, 1]]`` (pixels)."""
    return validate_intrinsics([[f, 0.0, cx], [0.0, f if fy is None else fy, cy], [0.0, 0.0, 1.0]])


# ------------------------------------------------------------------------------ geometry
def wrap_angles(a):
    """Angles (rad) folded into ``[-pi, pi)``."""
    return np.mod(np.asarray(a, dtype=float) + np.pi, 2.0 * np.pi) - np.pi


def rotation_matrices(angles) -> np.ndarray:
    """``R = Rz(gamma) Ry(beta) Rx(alpha)`` for each row ``(alpha, beta, gamma)``; (N, 3, 3)."""
    a = np.atleast_2d(np.asarray(angles, dtype=float))
    ca, sa = np.cos(a[:, 0]), np.sin(a[:, 0])
    cb, sb = np.cos(a[:, 1]), np.sin(a[:, 1])
    cg, sg = np.cos(a[:, 2]), np.sin(a[:, 2])
    R = np.empty((a.shape[0], 3, 3))
    R[:, 0, 0] = cg * cb
    R[:, 0, 1] = cg * sb * sa - sg * ca
    R[:, 0, 2] = cg * sb * ca + sg * sa
    R[:, 1, 0] = sg * cb
    R[:, 1, 1] = sg * sb * sa + cg * ca
    R[:, 1, 2] = sg * sb * ca - cg * sa
    R[:, 2, 0] = -sb
    R[:, 2, 1] = cb * sa
    R[:, 2, 2] = cb * ca
    return R


def chromosome_from_pose(R, t) -> np.ndarray:
    """The chromosome ``(Tx, Ty, Tz, alpha, beta, gamma)`` of rotation ``R`` and translation ``t``."""
    R = np.asarray(R, dtype=float)
    beta = np.arcsin(np.clip(-R[2, 0], -1.0, 1.0))
    if abs(np.cos(beta)) > 1e-9:
        alpha = np.arctan2(R[2, 1], R[2, 2])
        gamma = np.arctan2(R[1, 0], R[0, 0])
    else:  # gimbal lock: put the whole rotation about the common axis into gamma
        alpha = 0.0
        gamma = np.arctan2(-R[0, 1], R[1, 1])
    return np.concatenate([np.asarray(t, dtype=float).reshape(3), [alpha, beta, gamma]])


def pose_from_chromosome(s) -> tuple[np.ndarray, np.ndarray]:
    """``(R (3, 3), t (3,))`` of one chromosome."""
    s = np.asarray(s, dtype=float).reshape(6)
    return rotation_matrices(s[3:6])[0], s[:3].copy()


def project(pop, model_points, K, z_min: float = Z_MIN) -> tuple[np.ndarray, np.ndarray]:
    """Project the model for every chromosome: pixels ``(N, M, 2)`` and a front mask ``(N, M)``.

    Pixels of points with depth ``<= z_min`` are NaN (no image).
    """
    pop = np.atleast_2d(np.asarray(pop, dtype=float))
    R = rotation_matrices(pop[:, 3:6])
    cam = np.einsum("nij,mj->nmi", R, model_points) + pop[:, None, :3]
    z = cam[..., 2]
    front = z > z_min
    zs = np.where(front, z, 1.0)
    u = K[0, 0] * cam[..., 0] / zs + K[0, 1] * cam[..., 1] / zs + K[0, 2]
    v = K[1, 1] * cam[..., 1] / zs + K[1, 2]
    uv = np.stack([u, v], axis=-1)
    uv[~front] = np.nan
    return uv, front


def _squared_distance_table(pop, model_points, image_points, K) -> np.ndarray:
    """``|p_i - m_j(s)|^2`` for each individual, image point and model point: (N, P, M), px^2."""
    uv, front = project(pop, model_points, K)
    du = image_points[None, :, None, 0] - uv[:, None, :, 0]
    dv = image_points[None, :, None, 1] - uv[:, None, :, 1]
    d2 = du * du + dv * dv
    return np.where(front[:, None, :], d2, BEHIND_PX * BEHIND_PX)


def nearest_distances(pop, model_points, image_points, K) -> tuple[np.ndarray, np.ndarray]:
    """Per individual: each image point's distance to its nearest projected model point
    ``(N, P)`` and each model point's distance to its nearest image point ``(N, M)``, px.
    (The minimum is taken over squared distances, so only the minima need a square root.)"""
    d2 = _squared_distance_table(pop, model_points, image_points, K)
    return np.sqrt(d2.min(axis=2)), np.sqrt(d2.min(axis=1))


def fitness_eq11(pop, model_points, image_points, K) -> np.ndarray:
    """Equation (11), ``d(s) = sum_i min_j |p_i - m_j(s)|`` in pixels, for each row of ``pop``.

    ``pop`` is (N, 6) chromosomes; returns (N,). Cost: N * |P| * |M| distances.
    """
    d_img, _ = nearest_distances(pop, model_points, image_points, K)
    return d_img.sum(axis=1)


_HULLS: dict = {}


def hull_visibility(pop, model_points) -> np.ndarray:
    """Which model points face the camera at each chromosome, (N, M) bool: a point on the
    model's convex hull is seen when one of the hull facets that hold it faces the camera
    (self-occlusion of a convex object); a point inside the hull (a thin part's corner, such as
    the satellite's inner panel corners) and every point of a flat or degenerate model count
    as seen, since the hull cannot tell what hides them. (Until 2026-12-24 points inside the
    hull counted as never seen: the satellite's 4 inner panel corners were charged nothing and
    matched nothing, so the truth of a noise-free satellite image scored about 180 px^2 under
    the squared mutual score; on the 324 ``pose_grid`` scenes the change moved 17 satellite
    answers, most nearer the truth, and solved as many scenes as before.)"""
    from scipy.spatial import ConvexHull, QhullError

    m = np.asarray(model_points, dtype=float)
    key = m.tobytes()
    if key not in _HULLS:
        try:
            h = ConvexHull(m)
            inc = np.zeros((len(h.simplices), len(m)), dtype=bool)
            inc[np.repeat(np.arange(len(h.simplices)), 3), h.simplices.ravel()] = True
            inside = np.ones(len(m), dtype=bool)
            inside[h.vertices] = False
            _HULLS[key] = (h.equations[:, :3].copy(), m[h.simplices].mean(axis=1), inc, inside)
        except (QhullError, ValueError):
            _HULLS[key] = None
        if len(_HULLS) > 64:
            _HULLS.pop(next(iter(_HULLS)))
    hull = _HULLS[key]
    pop = np.atleast_2d(np.asarray(pop, dtype=float))
    if hull is None:
        return np.ones((len(pop), len(m)), dtype=bool)
    normals, centres, inc, inside = hull
    R = rotation_matrices(pop[:, 3:6])
    n_c = np.einsum("nij,fj->nfi", R, normals)
    c_c = np.einsum("nij,fj->nfi", R, centres) + pop[:, None, :3]
    facing = (n_c * c_c).sum(-1) < 0.0  # (N, F)
    return ((facing.astype(np.int32) @ inc.astype(np.int32)) > 0) | inside


def robust_fitness(pop, model_points, image_points, K, tau: float, w_model: float = 1.0,
                   visible_only: bool = False) -> np.ndarray:
    """Robust variant of (11): ``sum_i min(d_i, tau) + w_model * sum_j min(e_j, tau)`` (px).

    ``d_i`` is image point i's nearest projected model point distance, ``e_j`` model point j's
    nearest image point distance (the model-to-image direction); ``tau > 0`` truncates both.
    ``visible_only``: the model-to-image sum runs over the points that face the camera
    (:func:`hull_visibility`) only, so a pose is not charged for the corners it hides.
    """
    if not tau > 0:
        raise ValueError(f"tau must be > 0 px, got {tau}")
    d_img, d_mod = nearest_distances(pop, model_points, image_points, K)
    f = np.minimum(d_img, tau).sum(axis=1)
    if w_model:
        e = np.minimum(d_mod, tau)
        if visible_only:
            e = np.where(hull_visibility(pop, model_points), e, 0.0)
        f = f + w_model * e.sum(axis=1)
    return f


def mutual_fitness(pop, model_points, image_points, K, tau: float, visible_only: bool = True,
                   squared: bool = False) -> np.ndarray:
    """A one-to-one variant of the robust fitness, for ranking finished candidates (px):
    ``sum_i c_i + sum_j c'_j`` where an image point i and a (visible, with ``visible_only``)
    model point j that are each other's nearest and closer than ``tau`` cost their distance
    (once, on the image side) and every other image point and visible model point costs
    ``tau``. Unlike :func:`robust_fitness` a pose cannot pile several model corners onto one
    image point (or one corner onto several points) for free: only mutually nearest pairs
    count as matches."""
    if not tau > 0:
        raise ValueError(f"tau must be > 0 px, got {tau}")
    pop = np.atleast_2d(np.asarray(pop, dtype=float))
    d = np.sqrt(_squared_distance_table(pop, model_points, image_points, K))  # (N, P, M)
    vis = hull_visibility(pop, model_points) if visible_only else np.ones(d.shape[::2], dtype=bool)
    d = np.where(vis[:, None, :], d, np.inf)
    j = d.argmin(axis=2)  # (N, P)
    i_of_j = d.argmin(axis=1)  # (N, M)
    dij = np.take_along_axis(d, j[..., None], 2)[..., 0]
    mutual = (np.take_along_axis(i_of_j, j, 1) == np.arange(d.shape[1])[None]) & (dij < tau)
    n_pairs = mutual.sum(axis=1)
    if squared:
        cost_img = np.where(mutual, dij * dij, tau * tau).sum(axis=1)
        return cost_img + tau * tau * (vis.sum(axis=1) - n_pairs)
    cost_img = np.where(mutual, dij, tau).sum(axis=1)
    return cost_img + tau * (vis.sum(axis=1) - n_pairs)


def fitness_eq11_torch(pop, model_points, image_points, K, device=None, tau: float | None = None,
                       w_model: float = 0.0) -> np.ndarray:
    """Equation (11) (or, with ``tau``, the robust variant) computed with torch on ``device``.

    ``device`` defaults to CUDA when available, else CPU. Same conventions and result (to
    float64 rounding) as :func:`fitness_eq11` / :func:`robust_fitness`; returns numpy (N,).
    """
    import torch

    if device is None:
        device = "cuda" if torch.cuda.is_available() else "cpu"
    dt = torch.float64
    s = torch.as_tensor(np.atleast_2d(pop), dtype=dt, device=device)
    X = torch.as_tensor(model_points, dtype=dt, device=device)
    P = torch.as_tensor(image_points, dtype=dt, device=device)
    Kt = torch.as_tensor(K, dtype=dt, device=device)
    ca, sa = torch.cos(s[:, 3]), torch.sin(s[:, 3])
    cb, sb = torch.cos(s[:, 4]), torch.sin(s[:, 4])
    cg, sg = torch.cos(s[:, 5]), torch.sin(s[:, 5])
    R = torch.stack([
        torch.stack([cg * cb, cg * sb * sa - sg * ca, cg * sb * ca + sg * sa], -1),
        torch.stack([sg * cb, sg * sb * sa + cg * ca, sg * sb * ca - cg * sa], -1),
        torch.stack([-sb, cb * sa, cb * ca], -1),
    ], 1)
    cam = torch.einsum("nij,mj->nmi", R, X) + s[:, None, :3]
    z = cam[..., 2]
    front = z > Z_MIN
    zs = torch.where(front, z, torch.ones_like(z))
    u = Kt[0, 0] * cam[..., 0] / zs + Kt[0, 1] * cam[..., 1] / zs + Kt[0, 2]
    v = Kt[1, 1] * cam[..., 1] / zs + Kt[1, 2]
    uv = torch.stack([u, v], -1)
    d = torch.cdist(P.unsqueeze(0).expand(uv.shape[0], -1, -1), uv,
                    compute_mode="donot_use_mm_for_euclid_dist")
    d = torch.where(front[:, None, :], d, torch.full_like(d, BEHIND_PX))
    d_img = d.min(dim=2).values
    if tau is None:
        return d_img.sum(dim=1).cpu().numpy()
    f = torch.clamp(d_img, max=tau).sum(dim=1)
    if w_model:
        f = f + w_model * torch.clamp(d.min(dim=1).values, max=tau).sum(dim=1)
    return f.cpu().numpy()


def annealed_tau(progress: float, tau_start: float, tau_end: float) -> float:
    """Truncation threshold (px) at ``progress`` in [0, 1] of a run: geometric from
    ``tau_start`` to ``tau_end``."""
    p = min(max(float(progress), 0.0), 1.0)
    return float(tau_start * (tau_end / tau_start) ** p)


@dataclass
class PoseProblem:
    """One pose problem: model (M, 3) in the object frame (m), image (P, 2) in px, intrinsics K.

    ``robust`` selects the robust fitness (truncation at an annealed ``tau``, plus the
    model-to-image direction with weight ``w_model``); otherwise equation (11). ``backend`` is
    ``"numpy"`` or ``"torch"``.
    """

    model_points: np.ndarray
    image_points: np.ndarray
    K: np.ndarray
    robust: bool = True
    tau_start: float = 60.0
    tau_end: float = 4.0
    w_model: float = 1.0
    backend: str = "numpy"
    visible_only: bool = False

    def __post_init__(self) -> None:
        self.model_points = validate_model_points(self.model_points)
        self.image_points = validate_image_points(self.image_points)
        self.K = validate_intrinsics(self.K)
        if self.backend not in ("numpy", "torch"):
            raise ValueError(f"backend must be 'numpy' or 'torch', got {self.backend!r}")
        if not (self.tau_start > 0 and self.tau_end > 0 and self.tau_end <= self.tau_start):
            raise ValueError(f"need 0 < tau_end <= tau_start (px), got tau_start={self.tau_start}, "
                             f"tau_end={self.tau_end}")
        if not self.w_model >= 0:
            raise ValueError(f"w_model must be >= 0, got {self.w_model}")

    def evaluate(self, pop, progress: float = 1.0) -> np.ndarray:
        """The search fitness of each row of ``pop`` at run ``progress`` in [0, 1] (px)."""
        if not self.robust:
            return self.eq11(pop)
        tau = annealed_tau(progress, self.tau_start, self.tau_end)
        if self.backend == "torch":
            return fitness_eq11_torch(pop, self.model_points, self.image_points, self.K,
                                      tau=tau, w_model=self.w_model)
        return robust_fitness(pop, self.model_points, self.image_points, self.K, tau, self.w_model,
                              self.visible_only)

    def eq11(self, pop) -> np.ndarray:
        """Equation (11) for each row of ``pop`` (px)."""
        if self.backend == "torch":
            return fitness_eq11_torch(pop, self.model_points, self.image_points, self.K)
        return fitness_eq11(pop, self.model_points, self.image_points, self.K)
