"""SoftPOSIT, implemented here as EvoPose's classic peer: simultaneous pose and correspondence
by softassign and POSIT under deterministic annealing.

Paper: P. David, D. DeMenthon, R. Duraiswami and H. Samet, "SoftPOSIT: Simultaneous Pose and
Correspondence Determination", International Journal of Computer Vision 59(3), 259-284, 2004.
Written from the paper's description (and the parameter values of the authors' demonstration
code); no code of theirs is used.

Notation (the paper's): model points ``P_k`` (k = 1..M) in the object frame, homogeneous
``S_k = (P_k, 1)``; image points ``p_j = (x_j, y_j)`` (j = 1..N) in normalised coordinates
(principal point subtracted, divided by the focal length ``f``); pose ``R`` (rows ``R1, R2,
R3``), ``T = (Tx, Ty, Tz)``, scale ``s = f / Tz`` with ``f = 1``.

- **POSIT's perspective correction** (sec. 3): with ``w_k = R3 . P_k / Tz + 1`` the
  perspective image ``p`` of ``P_k`` satisfies ``w_k x = Q1 . S_k`` and ``w_k y = Q2 . S_k``,
  ``Q1 = s (R1, Tx)``, ``Q2 = s (R2, Ty)``: the scaled orthographic projection (SOP) of the
  point equals its "corrected" image ``w_k p``.
- **Objective** (sec. 4): ``E = sum_jk m_jk (d_jk^2 - alpha)``, ``d_jk^2 = (Q1 . S_k -
  w_k x_j)^2 + (Q2 . S_k - w_k y_j)^2`` (here scaled by ``f^2``, so in pixels^2), over an
  assignment matrix ``m`` with a slack row and a slack column (an image point assigned to the
  slack column is clutter; a model point assigned to the slack row is not seen). ``alpha`` is
  the largest squared distance still worth a match: ``9.21 sigma^2 + 1`` px^2 (the 99 %
  point of a chi-square with 2 degrees of freedom for pixel noise ``sigma``, as the authors'
  code sets it).
- **Softassign** (sec. 5): ``m_jk = gamma exp(-beta (d_jk^2 - alpha))``, slack entries
  ``gamma`` (``gamma = 1 / (max(N, M) + 1)``), then Sinkhorn's alternating row and column
  normalisation, which leaves the slack row and column themselves unnormalised.
- **Pose update** (sec. 5, the least-squares solution of ``dE/dQ = 0``): ``L = sum_k m'_k S_k
  S_k^T`` with ``m'_k = sum_j m_jk``; ``Q1 = L^-1 sum_jk m_jk w_k x_j S_k``, ``Q2 = L^-1
  sum_jk m_jk w_k y_j S_k``; ``R1, R2`` are the nearest orthonormal pair to ``Q1[:3], Q2[:3]``
  (SVD, as the authors' code does), ``R3 = R1 x R2``, ``Tz = 2 / (|Q1[:3]| + |Q2[:3]|)`` from
  the singular values, ``Tx = Q1[3] Tz``, ``Ty = Q2[3] Tz``; then the ``w_k`` are updated.
- **Deterministic annealing** (sec. 6, the algorithm's pseudocode): ``beta`` from ``beta0 =
  2e-4`` (nothing known of the pose) up by a factor 1.05 per iteration to ``beta_final =
  0.5``, one softassign + POSIT step per iteration; a start stops early when the pose has
  converged (assignment-weighted rms distance below ``sqrt(alpha) / 2``) after at least 20
  iterations.
- **Random starts** (sec. 7): SoftPOSIT is local, so the paper runs it from random initial
  poses and keeps the first whose number of matched model points reaches a fraction ``rho`` of
  the points that could be matched. A start ends early once its pose has converged (the rule
  above), often while ``beta`` is still small and the assignment still fuzzy, so the matches
  are counted on the final pose itself (the authors' code leaves that check to the caller):
  mutually nearest image/model pairs within ``sqrt(alpha)`` px under full perspective; here ``rho = 0.8`` of ``min(N, M)`` and at most ``max_starts`` starts (default 64,
  run 16 at a time, vectorised), keeping the start with the most matches (ties: the smallest
  weighted distance). Initial poses: a uniformly random rotation, the object's origin on the
  ray through the image points' centroid, at a depth uniform in ``[z0 / 2, 2 z0]`` where ``z0
  = f D / e`` (``D`` the model's size, ``e`` the image points' extent).

Deviation from the paper: none in the iteration; the acceptance fraction, the number of starts
and the initial depth range are this benchmark's choices (the paper leaves them to the user).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = ["SoftPositConfig", "SoftPositResult", "softposit"]


@dataclass(frozen=True)
class SoftPositConfig:
    """Parameters (defaults: the paper's / the authors' code; see the module docstring)."""

    beta0: float = 2.0e-4
    beta_final: float = 0.5
    beta_update: float = 1.05
    noise_std_px: float = 1.0
    min_beta_count: int = 20
    sinkhorn_iters: int = 30
    sinkhorn_tol: float = 1e-3
    max_starts: int = 64
    batch: int = 16
    accept_fraction: float = 0.8


@dataclass
class SoftPositResult:
    rotation: np.ndarray
    translation: np.ndarray
    matches: int
    starts: int
    wall_s: float


def _sinkhorn(m: np.ndarray, iters: int, tol: float) -> np.ndarray:
    """Alternating row/column normalisation of (B, N+1, M+1) with slack row/column left as is."""
    for _ in range(iters):
        prev = m
        m = m.copy()
        m[:, :-1, :] /= m[:, :-1, :].sum(axis=2, keepdims=True)
        m[:, :, :-1] /= m[:, :, :-1].sum(axis=1, keepdims=True)
        if np.abs(m - prev).max() < tol:
            break
    return m


def _n_matches(m: np.ndarray) -> np.ndarray:
    """Per batch row: entries (j, k), both non-slack, largest in their row and their column."""
    core = m[:, :-1, :-1]
    row_max = m[:, :-1, :].max(axis=2, keepdims=True)
    col_max = m[:, :, :-1].max(axis=1, keepdims=True)
    return ((core >= row_max) & (core >= col_max)).sum(axis=(1, 2))


def _run_batch(img: np.ndarray, S: np.ndarray, R: np.ndarray, T: np.ndarray, f: float,
               cfg: SoftPositConfig, alpha: float):
    """SoftPOSIT from B initial poses at once: img (N, 2) normalised, S (M, 4), R (B, 3, 3),
    T (B, 3). Returns final R, T, matches (B,) and weighted rms distance (B,) px."""
    B, N, M = len(R), len(img), len(S)
    gamma = 1.0 / (max(N, M) + 1)
    Q1 = np.concatenate([R[:, 0, :], T[:, :1]], axis=1) / T[:, 2:3]
    Q2 = np.concatenate([R[:, 1, :], T[:, 1:2]], axis=1) / T[:, 2:3]
    w = np.einsum("mi,bi->bm", S, np.concatenate([R[:, 2, :] / T[:, 2:3], np.ones((B, 1))], 1))
    active = np.ones(B, dtype=bool)
    count = np.zeros(B, dtype=int)
    delta = np.full(B, np.inf)
    m = np.full((B, N + 1, M + 1), gamma)
    beta = cfg.beta0
    max_delta = np.sqrt(alpha) / 2.0
    while beta < cfg.beta_final and active.any():
        a = np.flatnonzero(active)
        su = np.einsum("mi,bi->bm", S, Q1[a])  # SOP of the model points (B, M)
        sv = np.einsum("mi,bi->bm", S, Q2[a])
        wx = img[None, :, 0, None] * w[a][:, None, :]  # corrected image points (B, N, M)
        wy = img[None, :, 1, None] * w[a][:, None, :]
        d2 = f * f * ((su[:, None, :] - wx) ** 2 + (sv[:, None, :] - wy) ** 2)
        ma = np.full((len(a), N + 1, M + 1), gamma)
        ma[:, :-1, :-1] = gamma * np.exp(-beta * (d2 - alpha))
        ma = _sinkhorn(ma, cfg.sinkhorn_iters, cfg.sinkhorn_tol)
        core = ma[:, :-1, :-1]
        mk = core.sum(axis=1)  # m'_k (B, M)
        L = np.einsum("bm,mi,mj->bij", mk, S, S)
        ok = np.linalg.cond(L) < 1e10
        L[~ok] = np.eye(4)
        Linv = np.linalg.inv(L)
        bu = np.einsum("bnm,bm,n,mi->bi", core, w[a], img[:, 0], S)
        bv = np.einsum("bnm,bm,n,mi->bi", core, w[a], img[:, 1], S)
        q1 = np.einsum("bij,bj->bi", Linv, bu)
        q2 = np.einsum("bij,bj->bi", Linv, bv)
        U, sig, Vt = np.linalg.svd(np.stack([q1[:, :3], q2[:, :3]], axis=2))  # (B, 3, 2)
        A = U[:, :, :2] @ Vt  # nearest orthonormal pair, columns r1, r2
        r1, r2 = A[:, :, 0], A[:, :, 1]
        r3 = np.cross(r1, r2)
        tz = 2.0 / np.maximum(sig.sum(axis=1), 1e-12)
        tx, ty = q1[:, 3] * tz, q2[:, 3] * tz
        good = ok & np.all(np.isfinite(A), axis=(1, 2)) & np.isfinite(tz) & (tz > 0)
        ag = a[good]
        R[ag] = np.stack([r1, r2, r3], axis=1)[good]
        T[ag] = np.column_stack([tx, ty, tz])[good]
        Q1[ag] = np.column_stack([r1, tx])[good] / tz[good, None]
        Q2[ag] = np.column_stack([r2, ty])[good] / tz[good, None]
        w[ag] = np.einsum("mi,bi->bm", S, np.column_stack([r3, tz])[good] / tz[good, None])
        m[a] = ma
        delta[a] = np.sqrt((core * d2).sum(axis=(1, 2)) / M)
        count[a] += 1
        conv = (delta[a] < max_delta) & (count[a] > cfg.min_beta_count)
        active[a[conv | ~good]] = False
        beta *= cfg.beta_update
    return R, T, _n_matches(m), delta


def _geometric_matches(R, T, model, image, K, radius):
    """Per start: mutually nearest (image, model) pairs within ``radius`` px under the full
    perspective projection of the final pose, and their rms distance."""
    cam = np.einsum("bij,mj->bmi", R, model) + T[:, None, :]
    z = np.where(cam[..., 2] > 1e-6, cam[..., 2], np.nan)
    uv = np.stack([K[0, 0] * cam[..., 0] / z + K[0, 2], K[1, 1] * cam[..., 1] / z + K[1, 2]], -1)
    d = np.linalg.norm(image[None, :, None, :] - uv[:, None, :, :], axis=-1)
    d = np.where(np.isfinite(d), d, np.inf)
    j = d.argmin(axis=2)
    i2 = d.argmin(axis=1)
    dj = np.take_along_axis(d, j[..., None], 2)[..., 0]
    mutual = np.take_along_axis(i2, j, 1) == np.arange(len(image))[None]
    ok = mutual & (dj < radius)
    n = ok.sum(axis=1)
    rms = np.sqrt(np.where(ok, dj ** 2, 0.0).sum(axis=1) / np.maximum(n, 1))
    return n, rms


def softposit(model_points, image_points, K, *, seed: int = 0,
              config: SoftPositConfig | None = None) -> SoftPositResult:
    """Pose of ``model_points`` (M, 3) m in ``image_points`` (N, 2) px (no correspondences;
    clutter and missing points allowed) for intrinsics ``K`` (3, 3) by SoftPOSIT from random
    starts; see the module docstring."""
    t0 = time.perf_counter()
    cfg = config or SoftPositConfig()
    model = np.asarray(model_points, dtype=float)
    image = np.asarray(image_points, dtype=float)
    K = np.asarray(K, dtype=float)
    f = 0.5 * (K[0, 0] + K[1, 1])
    img = np.column_stack([(image[:, 0] - K[0, 2]) / K[0, 0], (image[:, 1] - K[1, 2]) / K[1, 1]])
    S = np.column_stack([model, np.ones(len(model))])
    alpha = 9.21 * cfg.noise_std_px ** 2 + 1.0
    D = float(np.sqrt(((model[:, None] - model[None]) ** 2).sum(-1)).max())
    ext = max(float(np.linalg.norm(image.max(0) - image.min(0))), 4.0)
    z0 = f * D / ext
    c = img.mean(axis=0)
    need = int(np.ceil(cfg.accept_fraction * min(len(image), len(model))))
    rng = np.random.default_rng(seed)
    best = None  # (matches, -delta, R, T)
    starts = 0
    while starts < cfg.max_starts:
        b = min(cfg.batch, cfg.max_starts - starts)
        R0 = Rotation.random(b, random_state=rng).as_matrix()
        z = z0 * np.exp(rng.uniform(np.log(0.5), np.log(2.0), b))
        T0 = np.column_stack([c[0] * z, c[1] * z, z])
        R, T, _, _ = _run_batch(img, S, R0, T0, f, cfg, alpha)
        starts += b
        nm, rms = _geometric_matches(R, T, model, image, K, np.sqrt(alpha))
        score = nm.astype(float) - 1e-3 * np.minimum(rms, 100.0)
        i = int(np.argmax(score))
        if best is None or score[i] > best[0]:
            best = (float(score[i]), int(nm[i]), R[i].copy(), T[i].copy())
        if best[1] >= need:
            break
    return SoftPositResult(best[2], best[3], best[1], starts, time.perf_counter() - t0)
