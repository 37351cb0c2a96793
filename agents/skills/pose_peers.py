"""Peer pose methods that EvoPose is compared with (the ``pose`` and ``satellite`` kinds,
benchmarks/evopose.py), on the same image points, camera and (for CMA-ES) fitness.

Units: model points in m, image points and ``K`` in px; results are
:class:`~agents.skills.evopose.PoseResult` (rotation model -> camera, translation in m).
The method names the kinds use, the first three EvoPose itself:

- ``evopose``: :func:`agents.skills.evopose.estimate_pose` with its defaults.
- ``evopose_eq11``: the same EA on equation (11) only (``robust=False``).
- ``evopose_alternate``: restarts alternating between the two (``alternate=True``).
- ``cma``: CMA-ES (the ``cma`` package, a peer from the ``bench`` extra) on exactly the same
  fitness object, search box and evaluation budget, with IPOP restarts (population doubled at
  each restart while budget remains; a single default-size CMA-ES run is a local method on
  this multimodal landscape). Genes are normalised to [0, 1] by the box; ``cma``'s own
  bound handling keeps them there. Its answer goes through the same polish and confidence
  as EvoPose, so the comparison is of the global search.
- ``solvepnp_known_correspondences``: OpenCV's ``cv2.solvePnP`` given the true image/model
  correspondences of the real (non-false-positive) points — the lower bound on error.
  ``SOLVEPNP_ITERATIVE`` with 6 or more points, ``SOLVEPNP_EPNP`` with 4 or 5; fewer than 4
  is a failure. Needs ``opencv-contrib-python-headless`` (the ``bench`` extra).
"""

from __future__ import annotations

import time

import numpy as np

from agents.skills.evopose import (
    EvoPoseConfig,
    PoseResult,
    default_bounds,
    finish_pose,
    image_encoding,
    make_problem,
    tau_start_for,
)
from agents.skills.evopose_problem import chromosome_from_pose, validate_image_points, validate_model_points

__all__ = ["MissingPeer", "solve_cma", "solve_pnp_known"]


class MissingPeer(RuntimeError):
    """A peer package of the ``bench`` extra is not installed."""


def _need(module: str, package: str):
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise MissingPeer(f"method needs the {package!r} package (pip install 'robosphere[bench]')") from None


def solve_cma(model_points, image_points, K, *, seed: int = 0, budget: int = 15000,
              config: EvoPoseConfig | None = None, sigma0: float = 0.3,
              encoding: str = "translation") -> PoseResult:
    """CMA-ES with IPOP restarts on EvoPose's fitness, box and budget; see the module docstring.
    ``encoding="image"`` searches EvoPose's static genotype ``(u0, v0, ln Tz, angles)`` in its
    box (what :func:`~agents.skills.evopose.estimate_pose` searches by default);
    ``"translation"`` the chromosome ``s`` in :func:`default_bounds`."""
    cma = _need("cma", "cma")
    t0 = time.perf_counter()
    cfg = config or EvoPoseConfig()
    model = validate_model_points(model_points)
    image = validate_image_points(image_points)
    b = default_bounds(model, image, K)
    to_s = None
    if encoding == "image":
        b, to_s = image_encoding(image, K, b)
    elif encoding != "translation":
        raise ValueError(f"encoding must be 'image' or 'translation', got {encoding!r}")
    lo, width = b[:, 0], b[:, 1] - b[:, 0]
    base = make_problem(model, image, K, cfg, tau_start_for(cfg, image))

    class _Prob:  # the fitness in the searched genes
        @staticmethod
        def evaluate(x, progress):
            return base.evaluate(x if to_s is None else to_s(x), progress)
    prob = _Prob()
    rng = np.random.default_rng(seed)
    evals, best_x, best_f, iters = 0, None, np.inf, 0
    popsize = 4 + int(3 * np.log(6))
    while evals < budget - popsize:
        x0 = rng.random(6)
        es = cma.CMAEvolutionStrategy(x0, sigma0, {
            "bounds": [0.0, 1.0], "popsize": popsize, "seed": int(rng.integers(1, 2**31 - 1)),
            "verbose": -9, "maxfevals": budget - evals, "tolfun": 1e-11, "tolx": 1e-12})
        while not es.stop() and evals + popsize <= budget:
            X = np.asarray(es.ask())
            f = prob.evaluate(lo + X * width, evals / budget)
            evals += len(X)
            iters += 1
            es.tell(list(X), f.tolist())
        # the annealed fitness changes with progress: compare restarts at the final threshold
        xb = np.asarray(es.result.xbest if es.result.xbest is not None else x0)
        fb = float(prob.evaluate((lo + xb * width)[None], 1.0)[0])
        if fb < best_f:
            best_f, best_x = fb, lo + xb * width
        popsize *= 2
    if best_x is None:
        best_x = lo + 0.5 * width
    if to_s is not None:
        best_x = to_s(best_x[None])[0]
    res = finish_pose(best_x, model, image, K, cfg, evals, t0)
    res.generations = iters
    return res


def solve_pnp_known(model_points, image_points, labels, K) -> PoseResult | None:
    """``cv2.solvePnP`` on the true correspondences (``labels[i]`` = model index of image point
    i, -1 for a false positive). ``None`` when fewer than 4 real points remain."""
    cv2 = _need("cv2", "opencv-contrib-python-headless")
    t0 = time.perf_counter()
    model = np.asarray(model_points, dtype=float)
    img = np.asarray(image_points, dtype=float)
    lab = np.asarray(labels)
    real = lab >= 0
    n = int(real.sum())
    if n < 4:
        return None
    obj = model[lab[real]].astype(np.float64)
    pts = img[real].astype(np.float64)
    flag = cv2.SOLVEPNP_ITERATIVE if n >= 6 else cv2.SOLVEPNP_EPNP
    ok, rvec, tvec = cv2.solvePnP(obj, pts, np.asarray(K, dtype=np.float64), None, flags=flag)
    if not ok:
        return None
    R, _ = cv2.Rodrigues(rvec)
    t = tvec.reshape(3)
    proj = (obj @ R.T + t)
    uv = proj[:, :2] / proj[:, 2:3] * [K[0][0], K[1][1]] + [K[0][2], K[1][2]]
    rms = float(np.sqrt(np.mean(np.sum((uv - pts) ** 2, axis=1))))
    return PoseResult(R, t, float("nan"), 1.0, chromosome_from_pose(R, t), n, rms, 0, (),
                      time.perf_counter() - t0)
