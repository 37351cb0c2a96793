"""EvoPose's global stage: a uniform cover of SO(3), a translation solved per rotation, and a
batched local refinement of the best distinct candidates, which then seed the EA.

Why (measured on the 108 ``pose_grid`` scenes of seed 0, 10 000 evaluations, this 2-core
machine): the failures of the plain EA were not 180-degree flips but search failures — of the
223 failed solves on all 324 ``pose_grid`` scenes, 184 ended at a pose whose robust fitness
was *worse* than the truth's (rotation error 30-90 degrees for 148 of them), i.e. the EA never
reached the right basin. Seeding the EA with the 25 best cover rotations (translation from the
cover) did not help (11 %: a rotation 5-10 degrees off with a rough translation scores worse
than many wrong poses, and the EA drifts away from it); refining the 30 best distinct cover
candidates by Levenberg-Marquardt on truncated nearest-neighbour pairs first did (51 %), and an
EA seeded with the refined candidates added 2 points (53 %, against 31 % for the plain EA on
the same scenes). Counting the model-to-image term only over the corners facing the camera
(``visible_only``: the truth hides corners, and the robust fitness charged it for them) raised
the covered search to 56 % (cube 78 %, satellite 61 %, bar 28 %; 64 % of the scenes
solvePnP with true correspondences solves, 67 % of the clean ones; median 0.07 s a solve).

Final selection (``EvoPoseConfig.final_select = "mutual"``, the stage's default): of the
48 failures above, 21 ended at a pose that scores *better* than the truth on the robust
fitness, mostly because a wrong pose piles several model corners onto one image point (the
thin bar's four corners at each end lie within ~15 px). The refined candidates and the EA's
best are therefore ranked at the end by :func:`~agents.skills.evopose_problem.mutual_fitness`,
which counts only mutually nearest image/model pairs within ``tau_end`` as matches and charges
``tau_end`` for every other image point and visible corner. On the same 108 scenes: 56 % ->
59 % solved, failures that out-score the truth 21/48 -> 8/44; with ``cover_keep`` 30 -> 60 and
``refine_steps`` 12 -> 8 (more basins refined, each less): 60 % (cube 92 %, satellite 53 %,
bar 36 %; 66 % of the scenes solvePnP with true correspondences solves, 61 % of the clean
ones). On the noisy cube of
``tests/agents/skills/test_evopose.py::test_noisy_image_with_missing_and_false_points_still_solved``
the covered search with the robust ranking ends 44 degrees off; with the mutual ranking 0.9
degrees off.

Up to here the stage stayed opt-in: on the clean scenes the plain EA solved 78 % against its
61 %. Issue 15's diagnosis (same 108 scenes): of its 31 failures on scenes solvePnP solves, 27 were
search failures (the truth scores better than the answer under the robust fitness; 29 under
the mutual one), none a flip (all 4-117 degrees off); the
truth's basin was not among the candidates because the per-rotation translation was wrong.
It lost all 4 clean bar scenes: the scale start (median distance to the image median) falls
in one of the bar's two clusters of corners and starts 10-20 times too far, and 4 ICP
iterations never recover. With false positives the first ICP radius (half the image extent)
admitted them and the scale stayed 50-90 % off even at the cover rotation nearest the truth.
Now every rotation gets two translation starts (:func:`_initial_scales`) and the ICP radius
starts at each start's own image spread and shrinks by ``ICP_DECAY`` = 0.6 over
``ICP_ITERS`` = 5 iterations. Measured (solvePnP-solvable / clean scenes, ``cover_share``
0.6, 10 000 evaluations): the old median start plus a pairwise start (``"ab"``) 72 % / 83 %
(bar 36 % -> 56 %); with the new radius schedule 83 % / 83 % (radius 2x spread: 77 %; decay
0.25: 79 %; four starts with 0.6x scales: 74 %). With false positives both starts' spreads
are inflated (the satellite with one false positive per corner: translation 70-90 % off even
at the nearest rotation, satellite 72 %); a start from the densest half of the image points
(``c``) fixes that (satellite 86-92 %), but three starts leave only 333 rotations and the cube
and bar lose (``"abc"`` 84-86 % / 72-78 %). ``"bc"``, the default, keeps 500 rotations: seed
0 87 % / 83 % (cube 92 %, satellite 89 %, bar 56 %), and on seed 1's 108 scenes, not used to
choose, 87 % / 83 % against 78 % / 83 % for ``"ab"``. Scores vary by 2-4 scenes between
nearby settings, so single points are noise. Of the remaining failures on solvable scenes
nearly all are still search failures (the truth scores better than the answer): the bar with
missing corners or 2 px noise, and the cube with missing corners and false positives.

Second round (figures in :mod:`agents.skills.evopose`'s docstring): at the true
rotation the weak-perspective ICP still put an off-axis bar tilted in depth ~20 % too near;
the ICP now fits ``u = c + s (xy - z r(c)) / (1 + z s / f)`` (``r(c)`` the ray of the image
centre ``c``; exact for the current ``c`` and ``s``, so the iteration is a fixed point of the
true projection), which finds it within 1 %. Ranking the candidates by the one-to-one mutual
score instead of the robust fitness stops poses that pile every corner onto one image point
(scale -> 0) from filling the kept set. Seed 0: 80 -> 86 of the 92 solvable scenes together
with the final polish and squared ranking; an in-plane rotation in the ICP (2-D Procrustes)
was tried and is kept as an option only (``inplane``).

- :func:`so3_cover` ``(n)``: ``n`` rotations spread uniformly over SO(3), a super-Fibonacci
  spiral (Alexa, CVPR 2022) — deterministic, no clustering at the poles as Euler grids have.
- :func:`cover_candidates`: for each rotation and each of the two starts, the weak-perspective
  translation (image position of the object origin and scale ``f / Tz``) fitted by
  ``ICP_ITERS`` iterations of trimmed 2-D ICP in closed form (both directions, truncation
  shrinking from the start's image spread), vectorised over all rotations and starts; one
  iteration costs about one fitness evaluation per rotation and start.
  With ``perspective`` (default) the model's projection uses the full perspective for the
  current centre and scale; with ``inplane`` the fit also rotates the model about the optical
  axis.
- :func:`distinct` keeps the best candidates at least ``min_deg`` apart in rotation.
- :func:`refine_batch`: Levenberg-Marquardt on all kept candidates at once, minimising
  ``sum min(d, tau)^2`` over image-to-model and model-to-image nearest pairs with ``tau``
  annealed to the fitness' final threshold; Jacobians by forward differences (7 projections a
  step).
- :func:`polish_batch`: least squares on every candidate's mutually nearest pairs at once, the
  final polish of the best candidates before the last ranking.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from agents.skills.evopose_problem import nearest_distances, project, rotation_matrices, wrap_angles

__all__ = ["cover_candidates", "distinct", "polish_batch", "refine_batch", "so3_cover"]

_PHI = np.sqrt(2.0)
_PSI = 1.533751168755204288118041


def so3_cover(n: int) -> np.ndarray:
    """``n`` rotation matrices (n, 3, 3) spread uniformly over SO(3) (super-Fibonacci spiral)."""
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    s = np.arange(n) + 0.5
    r, R = np.sqrt(s / n), np.sqrt(1.0 - s / n)
    a, b = 2 * np.pi * s / _PHI, 2 * np.pi * s / _PSI
    q = np.column_stack([r * np.sin(a), r * np.cos(a), R * np.sin(b), R * np.cos(b)])
    return Rotation.from_quat(q).as_matrix()


def _initial_scales(model_xy: np.ndarray, image: np.ndarray, starts: str = "ab"):
    """The weak-perspective starts per rotation, ``(len(starts), N, 3)`` rows ``(cu, cv, s)``
    (image centre, px per metre), and the image spread (px) each start measured. ``starts``
    picks from: ``a``, the median distance to the image points' median against the same
    statistic of the rotated model; ``b``, the median pairwise distance of the image points
    against that of the rotated model, centred on the median; ``c``, the densest half of the
    image points (around the point whose ``ceil(P/2)``-th neighbour is nearest) against ``a``'s
    model statistic. ``a`` is the better start for compact models, ``b`` for a thin model whose
    points form two clusters (the bar: ``a`` then measures one cluster and starts 10-20 times
    too far away), ``c`` where false positives inflate the others' spread."""
    n = len(model_xy)
    c0 = np.median(image, axis=0)
    ext_img = np.median(np.linalg.norm(image - c0, axis=1)) + 1.0
    ext_mod = np.median(np.linalg.norm(model_xy - model_xy.mean(1, keepdims=True), axis=2), axis=1)
    iu = np.triu_indices(len(image), 1)
    pair_img = np.median(np.linalg.norm(image[:, None] - image[None], axis=-1)[iu]) + 1.0
    ju = np.triu_indices(model_xy.shape[1], 1)
    pair_mod = np.median(np.linalg.norm(model_xy[:, ju[0]] - model_xy[:, ju[1]], axis=-1), axis=1)
    which = starts
    rows, spreads = [], []
    if "a" in which:
        rows.append(np.column_stack([np.repeat(c0[None], n, 0), ext_img / np.maximum(ext_mod, 1e-9)]))
        spreads.append(ext_img)
    if "b" in which:
        rows.append(np.column_stack([np.repeat(c0[None], n, 0), pair_img / np.maximum(pair_mod, 1e-9)]))
        spreads.append(pair_img)
    if "c" in which:
        # the densest half of the image points: around the point whose ceil(P/2)-th neighbour is
        # nearest (false positives are at most as many as the seen corners on pose_grid)
        D = np.linalg.norm(image[:, None] - image[None], axis=-1)
        k = max(1, int(np.ceil(len(image) / 2)) - 1)
        r = np.sort(D, axis=1)[:, k]
        i0 = int(np.argmin(r))
        near = D[i0] <= r[i0]
        cd = np.median(image[near], axis=0)
        sp = np.median(np.linalg.norm(image[near] - cd, axis=1)) + 1.0
        rows.append(np.column_stack([np.repeat(cd[None], n, 0), sp / np.maximum(ext_mod, 1e-9)]))
        spreads.append(sp)
    return np.stack(rows), np.repeat(spreads, n)


#: ICP iterations per start, the first trimming radius (in units of the image points' median
#: distance to their median, not of their full extent, which false positives inflate) and its
#: decay per iteration; see the module docstring for the measurement.
ICP_ITERS = 5
ICP_TAU0 = 1.0
ICP_DECAY = 0.6


def cover_candidates(model, image, K, n_rot: int, iters: int = ICP_ITERS,
                     starts: str = "bc", inplane: bool = False,
                     perspective: bool = True) -> tuple[np.ndarray, int]:
    """Chromosomes (S n_rot, 6) — each cover rotation with the translation fitted from each of
    the S = ``len(starts)`` starts of :func:`_initial_scales`, start by start — and the
    evaluations spent (``S n_rot iters``). ``perspective``: each ICP step fits the full
    perspective projection at the current centre and scale (else weak perspective);
    ``inplane``: it also fits a rotation about the optical axis (2-D Procrustes), which is
    applied to the returned rotation."""
    if not starts or set(starts) - set("abc") or len(set(starts)) != len(starts):
        raise ValueError(f"starts must be distinct letters of 'abc', got {starts!r}")
    Rm0 = so3_cover(n_rot)
    Y0 = np.einsum("nij,mj->nmi", Rm0, model)[..., :2]  # rotated model, metres, (N, M, 2)
    f = 0.5 * (K[0, 0] + K[1, 1])
    starts, spread = _initial_scales(Y0, image, starts)
    Rm = np.concatenate([Rm0] * len(starts))
    Y = Yxy = np.concatenate([Y0] * len(starts))
    if perspective:
        Yz = np.concatenate([np.einsum("nj,mj->nm", Rm0[:, 2], model)] * len(starts))
    c = starts[:, :, :2].reshape(-1, 2)
    s = starts[:, :, 2].reshape(-1)
    n_rot2 = len(Rm)
    n = len(image)
    for it in range(iters):
        if perspective:  # u = c + s (xy - z ray(c)) / (1 + z s / f): exact for the current (c, s)
            ray = (c - K[:2, 2]) / np.array([K[0, 0], K[1, 1]])
            den_z = np.maximum(1.0 + Yz * (s / f)[:, None], 0.2)
            Y = (Yxy - Yz[..., None] * ray[:, None, :]) / den_z[..., None]
        tau = (ICP_TAU0 * spread * ICP_DECAY ** it + 3.0)[:, None]
        proj = c[:, None, :] + s[:, None, None] * Y
        d = np.linalg.norm(image[None, :, None, :] - proj[:, None, :, :], axis=-1)  # (N, P, M)
        j = d.argmin(2)
        w1 = (np.take_along_axis(d, j[..., None], 2)[..., 0] < tau).astype(float)
        i2 = d.argmin(1)
        w2 = (np.take_along_axis(d, i2[:, None, :], 1)[:, 0, :] < tau).astype(float)
        P = np.concatenate([np.broadcast_to(image, (n_rot2, n, 2)), image[i2]], 1)
        Yy = np.concatenate([np.take_along_axis(Y, j[..., None], 1), Y], 1)
        W = np.concatenate([w1, w2], 1) + 1e-9
        sw = W.sum(1)
        pm = (W[..., None] * P).sum(1) / sw[:, None]
        ym = (W[..., None] * Yy).sum(1) / sw[:, None]
        Pc, Yc = P - pm[:, None], Yy - ym[:, None]
        num = (W * (Pc * Yc).sum(-1)).sum(1)
        den = (W * (Yc ** 2).sum(-1)).sum(1)
        if inplane:  # 2-D similarity (weighted Procrustes): in-plane rotation th and scale
            crs = (W * (Yc[..., 0] * Pc[..., 1] - Yc[..., 1] * Pc[..., 0])).sum(1)
            th = np.arctan2(crs, num)
            num = np.hypot(num, crs)
        s_new = np.where(den > 1e-12, num / np.maximum(den, 1e-12), s)
        ok = (sw > 3) & (s_new > 0)
        if inplane:
            th = np.where(ok, th, 0.0)
            ct, st = np.cos(th), np.sin(th)
            Rz = np.zeros((n_rot2, 3, 3))
            Rz[:, 0, 0], Rz[:, 0, 1], Rz[:, 1, 0], Rz[:, 1, 1], Rz[:, 2, 2] = ct, -st, st, ct, 1.0
            Rm = Rz @ Rm
            Yxy = np.einsum("nij,nmj->nmi", Rz[:, :2, :2], Yxy)
            Y = Yxy if not perspective else Y
            ym = np.einsum("nij,nj->ni", Rz[:, :2, :2], ym)
        s = np.where(ok, s_new, s)
        c = np.where(ok[:, None], pm - s[:, None] * ym, c)
    z = f / s
    ray = (c - K[:2, 2]) / np.array([K[0, 0], K[1, 1]])
    t = np.column_stack([ray * z[:, None], z])
    eul = Rotation.from_matrix(Rm).as_euler("xyz")  # = (alpha, beta, gamma) of R = Rz Ry Rx
    return np.column_stack([t, eul]), n_rot2 * iters


def distinct(X, f, k: int, min_deg: float = 20.0) -> np.ndarray:
    """Indices of up to ``k`` best rows of ``X`` (by ``f``) whose rotations are pairwise at
    least ``min_deg`` degrees apart."""
    order = np.argsort(f, kind="stable")
    Rs = rotation_matrices(X[:, 3:])
    keep: list[int] = []
    cmin = np.cos(np.radians(min_deg))
    for i in order:
        if keep:
            tr = np.einsum("kij,ij->k", Rs[keep], Rs[i])
            if np.any((tr - 1.0) / 2.0 > cmin):
                continue
        keep.append(int(i))
        if len(keep) >= k:
            break
    return np.array(keep, dtype=int)


def _cost(X, model, image, K, tau):
    a, b = nearest_distances(X, model, image, K)
    return (np.minimum(a, tau) ** 2).sum(1) + (np.minimum(b, tau) ** 2).sum(1)



def _forward_jacobian(resid, X: np.ndarray, r0: np.ndarray, rel: float, step: float) -> np.ndarray:
    """Forward-difference Jacobian ``(k, n, 6)`` of the batched residual ``resid`` at the poses
    ``X`` ``(k, 6)``, whose residual is ``r0``: steps of ``rel * |X[:, 2]| + 1e-9`` for the first
    three genes (scaled by the depth) and ``step`` for the last three."""
    k = len(X)
    eps = np.column_stack([np.repeat(rel * np.abs(X[:, 2:3]) + 1e-9, 3, 1), np.full((k, 3), step)])
    J = np.empty((k, r0.shape[1], 6))
    for g in range(6):
        Xe = X.copy()
        Xe[:, g] += eps[:, g]
        J[..., g] = -(resid(Xe) - r0) / eps[:, g, None]
    return J

def _damped_steps(X: np.ndarray, A: np.ndarray, grad: np.ndarray, lam: np.ndarray,
                  todo: np.ndarray, c0: np.ndarray, cost, lam_min: float
                  ) -> tuple[np.ndarray, np.ndarray, int]:
    """One Levenberg-Marquardt step for the rows ``todo`` of the batch ``X`` ``(k, 6)`` (changed
    in place), with normal matrices ``A`` and gradients ``grad``: up to four tries, raising the
    damping ``lam`` of the rows whose step did not lower ``cost`` below ``c0`` (×10) and lowering
    it where it did (×0.3), clipped to ``[lam_min, 1e7]``. Returns ``(lam, rows still not
    improved, cost evaluations)``."""
    diag = np.maximum(np.diagonal(A, 0, 1, 2), 1e-9)
    ridge = (1e-9 * np.trace(A, axis1=1, axis2=2) + 1e-12)[:, None, None] * np.eye(6)
    ev = 0
    for _ in range(4):
        Ad = A + lam[:, None, None] * (np.eye(6) * diag[:, None, :]) + ridge
        delta = np.linalg.solve(Ad, grad[..., None])[..., 0]
        Xn = X + delta
        Xn[:, 2] = np.maximum(Xn[:, 2], 1e-2)
        c1 = cost(Xn)
        ev += int(todo.sum())
        ok = todo & (c1 < c0) & np.all(np.isfinite(Xn), axis=1)
        X[ok] = Xn[ok]
        lam = np.clip(np.where(ok, lam * 0.3, np.where(todo, lam * 10.0, lam)), lam_min, 1e7)
        todo &= ~ok
        if not todo.any():
            break
    return lam, todo, ev


def refine_batch(X, model, image, K, taus, lam0: float = 1e-3) -> tuple[np.ndarray, int]:
    """Levenberg-Marquardt on every row of ``X`` (k, 6) at once, one step per threshold in
    ``taus`` (px, pairs re-matched each step); returns the refined rows and the evaluations."""
    X = np.array(X, dtype=float, copy=True)
    k, P, M = len(X), len(image), len(model)
    lam = np.full(k, lam0)
    ev = 0
    for tau in taus:
        uv, front = project(X, model, K)
        uv = np.where(front[..., None], uv, 1e6)
        d = np.linalg.norm(image[None, :, None] - uv[:, None], axis=-1)
        j = d.argmin(2)
        wi = np.take_along_axis(d, j[..., None], 2)[..., 0] < tau
        i2 = d.argmin(1)
        wj = np.take_along_axis(d, i2[:, None], 1)[:, 0] < tau
        tgt = np.concatenate([np.broadcast_to(image, (k, P, 2)), image[i2]], 1)
        idx = np.concatenate([j, np.broadcast_to(np.arange(M), (k, M))], 1)
        w = np.repeat(np.concatenate([wi, wj], 1).astype(float), 2, axis=1)

        def resid(Xx):
            u, fr = project(Xx, model, K)
            u = np.where(fr[..., None], u, 1e6)
            return (tgt - np.take_along_axis(u, idx[..., None], 1)).reshape(k, -1)

        r0 = resid(X)
        J = _forward_jacobian(resid, X, r0, 1e-4, 1e-5)
        ev += 7 * k
        A = np.einsum("kni,kn,knj->kij", J, w, J)
        grad = np.einsum("kni,kn,kn->ki", J, w, r0)
        bad = ~np.all(np.isfinite(A), axis=(1, 2)) | ~np.all(np.isfinite(grad), axis=1)
        A[bad], grad[bad] = np.eye(6), 0.0
        c0 = _cost(X, model, image, K, tau)
        lam, _, n = _damped_steps(X, A, grad, lam, np.ones(k, dtype=bool), c0,
                                  lambda Xn, tau=tau: _cost(Xn, model, image, K, tau), 1e-7)
        ev += n
    X[:, 3:] = wrap_angles(X[:, 3:])
    return X, ev


def polish_batch(X, model, image, K, radius: float, steps: int = 5,
                 lam0: float = 1e-3) -> tuple[np.ndarray, int]:
    """Levenberg-Marquardt on every row of ``X`` (k, 6) at once on its mutually nearest
    image/model pairs within ``radius`` px (fixed at the start, as the final polish of
    :func:`agents.skills.evopose.finish_pose` does): least squares, ``steps`` steps; returns the
    polished rows and the evaluations (7 a row and step for the Jacobian, one per damped try)."""
    X = np.array(X, dtype=float, copy=True)
    k, P = len(X), len(image)
    uv, front = project(X, model, K)
    d = np.linalg.norm(image[None, :, None] - uv[:, None], axis=-1)
    d = np.where(front[:, None, :], d, np.inf)
    j = d.argmin(2)  # (k, P)
    i_of_j = d.argmin(1)
    dij = np.take_along_axis(d, j[..., None], 2)[..., 0]
    w = ((np.take_along_axis(i_of_j, j, 1) == np.arange(P)[None]) & (dij < radius)).astype(float)
    w[w.sum(1) < 4] = 0.0  # fewer than 4 pairs: left as it is
    w2 = np.repeat(w, 2, axis=1)
    tgt = np.broadcast_to(image, (k, P, 2))

    def resid(Xx):
        u, fr = project(Xx, model, K)
        u = np.where(fr[..., None], u, 1e6)
        return (tgt - np.take_along_axis(u, j[..., None], 1)).reshape(k, -1)

    def cost(Xx):
        r = resid(Xx)
        return (w2 * r * r).sum(1)

    lam = np.full(k, lam0)
    ev = 0
    live = w.sum(1) > 0
    for _ in range(steps):
        if not live.any():
            break
        r0 = resid(X)
        J = _forward_jacobian(resid, X, r0, 1e-6, 1e-7)
        ev += 7 * int(live.sum())
        r0 = np.where(np.isfinite(r0), r0, 0.0)
        J = np.where(np.isfinite(J), J, 0.0)
        A = np.einsum("kni,kn,knj->kij", J, w2, J)
        grad = np.einsum("kni,kn,kn->ki", J, w2, r0)
        c0 = (w2 * r0 * r0).sum(1)
        lam, todo, n = _damped_steps(X, A, grad, lam, live.copy(), c0, cost, 1e-9)
        ev += n
        live &= ~todo  # rows whose step failed at every damping have converged
    X[:, 3:] = wrap_angles(X[:, 3:])
    return X, ev
