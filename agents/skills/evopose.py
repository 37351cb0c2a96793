"""EvoPose: correspondence-free 6-DOF pose of a corner model from one image, by an EA; and a
tracker that follows the moving optimum from frame to frame (seed: Rossi, Abderrahim & Díaz,
Evolutionary Computation 16(1) 2008, section 4 and Table 1; the EvoPose slides).

Public API:

- :func:`estimate_pose` ``(model_points (M, 3) m, image_points (P, 2) px, K) -> PoseResult``;
  a model point ``X`` appears at ``K (R X + t)``, camera looking along +Z (see
  :mod:`agents.skills.evopose_problem` for the chromosome and rotation convention).
- :class:`PoseTracker` ``(model_points, K, techniques=...)`` with ``update(image_points)``.

Choices (the seed does not fix them):

- **Search box**, when not given: from the image points' extent ``e`` (px) and the model's
  size ``D`` (m) a rough depth ``z0 = f D / e``; ``Tz`` in ``[z0/3, 3 z0 + D]`` (false
  positives widen ``e``, missing points shrink it); ``Tx, Ty`` so that the object centre can
  project anywhere in the points' bounding box (widened by half its size) at any depth of the
  box; angles over the whole circle (periodic genes).
- **Genotype** of a static solve: ``(u0, v0, ln Tz, alpha, beta, gamma)`` — the pixel where
  the object origin projects, the log depth and the angles — mapped to the chromosome
  ``s = (Tx, Ty, Tz, alpha, beta, gamma)`` before every fitness evaluation (``encoding =
  "image"``). A depth change then keeps the object where it is seen, which the EA's
  axis-aligned operators cannot learn on their own in ``s``; on 30 random scenes it raised
  the clean-image success from 27 % to 60 %. ``encoding="translation"`` searches ``s``
  directly (as a tracker does: its constant-velocity prediction lives in ``s``).
- **Fitness**: the robust variant of equation (11) (truncated, both directions, annealed
  threshold) by default; ``robust=False`` searches equation (11) itself; ``alternate=True``
  alternates the restarts between the two and ranks their answers by the robust fitness.
  Measured on the ``pose_grid`` benchmark (3 models x 3 noise x 2 missing x 3 false-positive
  levels, 2 poses, 3 seeds: 324 solves each, 10000 evaluations): success 31 % robust, 27 %
  alternating, 25 % equation (11) (CMA-ES 18 %, solvePnP with true correspondences 81 %).
  Equation (11) is the best without false positives (73 % against 58 % robust, 62 %
  alternating) and nearly useless with them (1 % at 0.5 false positives per corner, against
  27 % robust); the alternating mix is second at every level, so the robust variant, the
  best overall, is the default. The reported ``fitness`` is always equation (11), in pixels.
- **Polish**: the EA's best is refined by a few Levenberg-Marquardt steps on the mutually
  nearest image/model pairs within ``inlier_px`` (scipy ``least_squares``; its function
  evaluations are counted in ``evaluations``), a memetic last step that turns a ~1 px EA
  answer into a sub-pixel one. ``polish=False`` turns it off.
- **Confidence**: with ``n`` mutually-nearest pairs within ``inlier_px`` and ``m = min(M, P)``,
  ``confidence = clip((n - 3) / (m - 3), 0, 1)``: any 3 points can be fitted by some pose, so
  only matches beyond 3 are evidence. Below ``min_confidence`` the result carries the flag
  ``"low_confidence"`` (an image of false positives only gives such a result).
- **Global stage (the default)**: a uniform SO(3) cover (500 rotations for 10 000
  evaluations) with two weak-perspective translation starts per rotation, the 60 best
  distinct candidates refined by batched Levenberg-Marquardt, the EA seeded with them, the
  final pose ranked by the one-to-one ``mutual`` fitness (:mod:`agents.skills.evopose_cover`).
  Why, measured on the 108 ``pose_grid`` scenes of seed 0 (10 000 evaluations, 2-core VM):
  the failures were *search* failures, not fitness or selection ones, and not 180-degree
  flips. Of the plain EA's 57 failures on scenes solvePnP (true correspondences) solves, the
  truth scores better than the returned pose under its search fitness in 51 (under the mutual
  fitness in 55); of the old covered search's 31, in 27 (29). All failures were 4-117 degrees
  off (medians 54 and 63), none >= 150. So a different final selection or a
  false-positive-tolerant score could fix few of them, and 180-degree flips about the
  principal axes none (not tried); getting the right basin among the cover's candidates did. The old stage lost all four clean
  bar scenes: its scale start (median distance to the image median) measures one of the bar's
  two clusters of corners and started 10-20 times too far; with false positives its first ICP
  radius (half the image extent) let them pull the scale (translations 50-90 % off even at the
  nearest cover rotation). Two starts per rotation (median pairwise distances, and the
  densest half of the image points) and an ICP radius starting at each start's own spread,
  shrinking by 0.6 over 5 iterations, raised the stage from 66 % to 87 % of the scenes
  solvePnP solves and from 61 % to 83 % of the clean ones (the plain EA: 38 % and 78 %; on
  seed 1, not used to choose: 87 % / 83 %), at ~0.2 s CPU a solve on the loaded VM, 0.6x the
  plain EA's — so it is the default. See BENCHMARKS.md (EvoPose) for the figures and what is still missing.
- **Second round**: of the 12 failures left on the solvable scenes, most were the
  bar, and three causes were measured: (1) the cover's weak-perspective ICP puts an
  off-axis bar tilted in depth ~20 % too near even at the true rotation, so the truth's basin
  scored badly — the ICP now uses the full perspective model for the current scale and
  centre (``cover_perspective``); (2) the cover's candidates were ranked by the robust
  fitness, which scores a pose that piles all corners onto one image point (the bar seen
  end-on, scale -> 0) among the best — they are now ranked by the one-to-one ``mutual``
  score (``cover_score``); (3) the bar's near-twin, rolled ~90 degrees about its long axis
  (cross-section 3 x 3.7 cm), was preferred by the L1 mutual score over the truth although
  the truth has the smaller squared residual after both are polished — the 5 best distinct
  final candidates are polished (batched least squares on their matched points) and ranked
  by the squared mutual score (``final_polish``, ``final_squared``). Together, seed 0: 80 ->
  86 of the 92 solvable scenes (93 %), clean 15/18 both, all 85 -> 91 of 108; seed 1 (not
  used to choose): 72 -> 74 of 83 solvable, clean 15/18 both, all 77 -> 80; no model lost on
  either seed; CPU per solve as before (the polish is batched). Each alone gave 80-84 of 92.
  In-plane rotation in the ICP (``cover_inplane``) added one scene on seed 0 but lost a cube
  and a satellite on seed 1, so it stays off. Still failing: search failures (the truth's
  basin not among the candidates: the bar with missing corners, cubes with 20 % missing and
  a false positive per corner) and clean bar scenes where the rolled twin fits better than
  the truth even in squared error (pose_grid seed 0 scene 84), which no correspondence-free
  score can tell apart.
- **Third round (clean scenes)**: the 54 clean scenes of ``pose_grid`` seeds 0-2
  (no missing points, no false positives): EvoPose solved 45, solvePnP with the true
  correspondences 49 — and the least-squares pose on the true correspondences (started at
  the truth and from 300 perturbed starts) the same 49, so 91 % is the bound and the clean
  aim of 95 % is above it. Of EvoPose's 9 failures, 5 are at the noise limit (the bound fails
  too: 2 px satellite 6.9 degrees off, 2 px bar 5.9, 5.1 and 15 degrees, 1 px bar 6.8 —
  EvoPose 9.1, 9.3, 5.1, 75 and 6.8 degrees, with the change below 9.1, 5.9, 5.1, 75, 6.8);
  2 are correspondence ambiguities that no correspondence-free score resolves, a pose with
  other correspondences fitting better than the truth's own least-squares pose (the bar's
  rolled twin, seed 0 scene 84: 7 pairs, 9.4 against 13.5 px^2; the 2 px bar with two end corners swapped, seed 2 scene 97: 12
  against 29 px^2); 2 are search failures, the truth scoring better than the answer (the
  noise-free bar of seed 1 scene 73, whose refined candidates stop 6-9 degrees off; the 2 px
  satellite of seed 2 scene 61, whose nearest cover rotation, 15 degrees off, is not among
  the kept candidates). Wider refinement schedules (the first threshold 0.2-0.4 instead of
  0.1 of the image extent) reach the bar's truth but lost 5-19 of seed 0's 92 solvable
  scenes (false positives pull the wide matches); cover shares 0.45-0.65 lose 0-3 of them
  (other cover sets). What changed is the last polish of the global stage: it matched within
  ``inlier_px`` = 3 px, and at 2 px noise per axis a true pair lies beyond 3 px with
  probability exp(-9/8) = 32 % (beyond 6 px: 1 %), so it fitted a subset of the pairs and
  ended degrees from the least-squares pose (seed 0's 2 px bar 9.3 degrees off against its
  least-squares pose's 5.9; now 5.9); its acceptance test, equation (11), an L1 sum, also
  refused least-squares moves. It now matches within ``finish_polish_px`` = 6 px and is accepted when
  the squared mutual score of the final ranking does not rise (``finish_accept``). Seed 0
  (chosen on): 86 -> 87 of the 92 solvable scenes, all 91 -> 92, clean 15/18 both (radii
  8 and 12 px: the same 87; 6 px with the equation-(11) test: 87, all 91); seeds 1 and 2
  (held out): 74 -> 74 of 83 and 74 -> 76 of 87, clean 15/18 both; no scene lost on any
  seed; CPU time the same (paired on seed 0's 108 scenes, +0.3 ms median). Polishing the 5
  final candidates at 6 px, in 3 re-matched rounds, or ranking them unpolished too changed
  no clean scene. Then :func:`agents.skills.evopose_problem.hull_visibility` was found to
  count the satellite's 4 inner panel corners, which lie inside the model's convex hull, as
  never seen, so the mutual score and this acceptance weighed 10-11 of a clean satellite
  image's 15 pairs (the truth of a noise-free image scored 180 px^2); points inside the hull
  now count as seen (floor 0-36 px^2). On the 324 ``pose_grid`` scenes it moved 17
  satellite answers, most nearer the truth, and solved the same 92 / 80 / 83 scenes of
  seeds 0 / 1 / 2: seed 2's 2 px satellite of scene 61 (a search failure above) is solved
  and its scene 60 is lost (the truth scores better than the answer: a search failure).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from agents.skills.evopose_problem import (
    MIN_IMAGE_POINTS,
    Z_MIN,
    PoseProblem,
    finite_array,
    fitness_eq11,
    pose_from_chromosome,
    project,
    validate_image_points,
    validate_intrinsics,
    validate_model_points,
    wrap_angles,
)
from evolution.tracking import Techniques, TrackingEA, TrackingEAConfig

__all__ = ["EvoPoseConfig", "PoseResult", "PoseTracker", "default_bounds", "estimate_pose",
           "finish_pose", "image_encoding", "make_problem", "match_points", "tau_start_for",
           "validate_pose_bounds"]

PERIODIC = np.array([False, False, False, True, True, True])


@dataclass(frozen=True)
class EvoPoseConfig:
    """EvoPose settings. ``budget``: fitness evaluations for one static solve; the EA runs
    ``starts`` independent runs of ``budget / starts`` evaluations each (alternating between
    the robust fitness and equation (11) when ``alternate``; the best is kept:
    restarts are the cheapest cure for premature convergence into the local minima of (11));
    with ``restart_on_collapse`` a run that collapses (largest normalised spread below
    ``collapse_spread``) before its budget is spent ends there and a fresh run gets the rest. Tracking frames get ``frame_budget``. ``robust``:
    robust fitness (else eq. 11); ``tau_start``/``tau_end``: its truncation (px) at the start
    and end of a solve (``tau_start=None``: twice the image points' extent, so the search starts
    on (11) itself and only the end of it is truncated);
    ``frame_tau_start``: at the start of a tracking frame (``None``: as ``tau_start``; a
    threshold below the frame-to-frame motion in pixels hides the new optimum); ``frame_min_step``: floor of the
    mutation step in tracking frames (fraction of each gene's range); ``inlier_px``: match radius for
    confidence and polish. ``cover_rotations``: the most rotations of the global stage's SO(3)
    cover (:mod:`agents.skills.evopose_cover`; 0: no cover, the EA alone from a random
    population); the cover gets at most ``cover_share`` of the budget (6 evaluations a
    rotation and translation start: 5 ICP iterations and a score); ``cover_starts``: the
    translation starts per rotation (:func:`agents.skills.evopose_cover._initial_scales`;
    default ``"bc"``, pairwise and dense starts: 12 evaluations a rotation); its ``cover_keep`` best distinct candidates are refined by ``refine_steps``
    Levenberg-Marquardt steps and seed the EA, which gets the rest of the budget. The cover runs
    when the default search box and the image encoding are used and the budget buys at least
    200 rotations (10 000 evaluations buy 500; a tracker's 2 000-evaluation frames use the EA
    alone). ``visible_only``: the robust fitness' model-to-image term counts only the
    model points facing the camera (see :func:`agents.skills.evopose_problem.hull_visibility`);
    ``None`` (default): in the global stage (cover scores, seeded EA, final ranking) but not in
    the plain EA or tracking frames, each as measured.
    ``final_select``: how the global stage ranks its refined candidates and the EA's best at
    the end — ``"mutual"`` (:func:`agents.skills.evopose_problem.mutual_fitness`, one-to-one
    matches only) or ``"robust"`` (the search fitness); with ``"mutual"`` the ``final_polish``
    best distinct candidates get ``final_polish_steps`` batched least-squares steps on their
    matched points (:func:`agents.skills.evopose_cover.polish_batch`; 0: none) and are ranked
    by the squared mutual score (``final_squared``; else its L1 form); the EA's share leaves
    room for it. ``cover_perspective``: the cover's ICP uses the full perspective projection
    at its current centre and scale (else weak perspective); ``cover_inplane``: it also fits an
    in-plane rotation (off: measured not better); ``cover_score``: how the cover's candidates
    are ranked before ``cover_keep`` are refined (``"mutual"`` or ``"robust"``).
    ``finish_polish_px``: in the global stage, the match radius (px) of the last
    Levenberg-Marquardt polish of the chosen pose (``None``: ``inlier_px``, as the plain EA
    and the tracking frames keep); ``finish_accept``: the score that polish must not worsen,
    ``"mutual"`` (the squared one-to-one score of the final ranking) or ``"eq11"``. The global
    stage is the default: see the module docstring ("Second round" and "Third
    round" for the last six settings) and :mod:`agents.skills.evopose_cover` for what it
    measured and what still fails."""

    pop_size: int = 50
    budget: int = 15000
    starts: int = 2
    alternate: bool = False
    encoding: str = "image"
    restart_on_collapse: bool = True
    collapse_spread: float = 1e-3
    frame_budget: int = 2000
    robust: bool = True
    tau_start: float | None = None
    tau_end: float = 6.0
    frame_tau_start: float | None = None
    frame_min_step: float = 1e-2
    w_model: float = 1.0
    inlier_px: float = 3.0
    polish: bool = True
    min_confidence: float = 0.5
    backend: str = "numpy"
    cover_rotations: int = 2000
    visible_only: bool | None = None
    cover_share: float = 0.6
    cover_starts: str = "bc"
    cover_keep: int = 60
    cover_perspective: bool = True
    cover_inplane: bool = False
    cover_score: str = "mutual"
    refine_steps: int = 8
    final_select: str = "mutual"
    final_polish: int = 5
    final_polish_steps: int = 5
    final_squared: bool = True
    finish_polish_px: float | None = 6.0
    finish_accept: str = "mutual"
    ea: TrackingEAConfig = field(default_factory=lambda: TrackingEAConfig(pop_size=100))
    # EA settings chosen on the SoftPOSIT cube (12 seeds, 15000 evaluations): BLX alpha 0.5-0.7
    # with a mutation step of 0.3 x the population spread solved 12/12 with eq. (11); alpha 0.1
    # to 0.3 converged prematurely (2/12 to 5/12). Population 50 with collapse restarts: on 24
    # random cube/satellite/bar scenes (0.5 px noise, 10 % missing, 0-25 % false positives,
    # 10000 evaluations) 50 % success, against 29 % for population 30, 17 % for 200, and 50 %
    # for IPOP CMA-ES on the same scenes and budget. tau_end 6 px: on 30 scenes (half with 30 %
    # false positives) clean/false-positive success 27 %/60 %, against 13 %/40 % at 3 px and
    # 33 %/7 % for equation (11) itself (which is better without false positives).

    def __post_init__(self) -> None:
        if self.pop_size < 4:
            raise ValueError(f"pop_size must be >= 4, got {self.pop_size}")
        if self.budget < 2 * self.pop_size + 1:
            raise ValueError(f"budget must be >= 2 * pop_size + 1 = {2 * self.pop_size + 1} "
                             f"evaluations, got {self.budget}")
        for name in ("frame_budget",):
            if getattr(self, name) < 2 * self.pop_size:
                raise ValueError(f"{name} must be >= 2 * pop_size = {2 * self.pop_size} evaluations, "
                                 f"got {getattr(self, name)}")
        if not (self.tau_end > 0 and self.inlier_px > 0):
            raise ValueError("need tau_end > 0 and inlier_px > 0 (px)")
        if self.frame_tau_start is not None and self.frame_tau_start < self.tau_end:
            raise ValueError(f"frame_tau_start must be >= tau_end, got {self.frame_tau_start}")
        if self.tau_start is not None and self.tau_start < self.tau_end:
            raise ValueError(f"tau_start must be >= tau_end, got {self.tau_start} < {self.tau_end}")
        if self.encoding not in ("image", "translation"):
            raise ValueError(f"encoding must be 'image' or 'translation', got {self.encoding!r}")
        if self.starts < 1:
            raise ValueError(f"starts must be >= 1, got {self.starts}")
        if self.cover_rotations < 0 or self.cover_keep < 1 or self.refine_steps < 1:
            raise ValueError("need cover_rotations >= 0, cover_keep >= 1 and refine_steps >= 1, got "
                             f"{self.cover_rotations}, {self.cover_keep}, {self.refine_steps}")
        if not self.cover_starts or set(self.cover_starts) - set("abc") or \
                len(set(self.cover_starts)) != len(self.cover_starts):
            raise ValueError(f"cover_starts must be distinct letters of 'abc', got {self.cover_starts!r}")
        if not 0 < self.cover_share < 1:
            raise ValueError(f"cover_share must be in (0, 1), got {self.cover_share}")
        if self.cover_score not in ("robust", "mutual"):
            raise ValueError(f"cover_score must be 'robust' or 'mutual', got {self.cover_score!r}")
        if self.finish_polish_px is not None and not self.finish_polish_px > 0:
            raise ValueError(f"finish_polish_px must be > 0 px or None, got {self.finish_polish_px}")
        if self.finish_accept not in ("eq11", "mutual"):
            raise ValueError(f"finish_accept must be 'eq11' or 'mutual', got {self.finish_accept!r}")
        if self.final_polish < 0 or self.final_polish_steps < 1:
            raise ValueError("need final_polish >= 0 and final_polish_steps >= 1, got "
                             f"{self.final_polish}, {self.final_polish_steps}")
        if self.final_select not in ("robust", "mutual"):
            raise ValueError(f"final_select must be 'robust' or 'mutual', got {self.final_select!r}")
        if not 0 <= self.min_confidence <= 1:
            raise ValueError(f"min_confidence must be in [0, 1], got {self.min_confidence}")

    def ea_config(self) -> TrackingEAConfig:
        from dataclasses import replace

        return replace(self.ea, pop_size=self.pop_size)


@dataclass
class PoseResult:
    """A pose estimate: ``rotation`` (3, 3), ``translation`` (3,) m, ``fitness`` = equation (11)
    at the estimate (px), ``confidence`` in [0, 1], ``chromosome`` (6,), ``inliers`` (number of
    mutually-nearest pairs within the inlier radius), ``rms_px`` over those pairs,
    ``evaluations`` of the fitness, ``flags`` (e.g. ``"low_confidence"``, ``"reacquired"``),
    ``wall_s`` (wall-clock seconds), ``generations`` of the search (all restarts together)."""

    rotation: np.ndarray
    translation: np.ndarray
    fitness: float
    confidence: float
    chromosome: np.ndarray
    inliers: int
    rms_px: float
    evaluations: int
    flags: tuple = ()
    wall_s: float = 0.0
    generations: int = 0

    @property
    def low_confidence(self) -> bool:
        return "low_confidence" in self.flags


# ------------------------------------------------------------------------------ bounds
def validate_pose_bounds(bounds) -> np.ndarray:
    """``bounds`` as a (6, 2) float array of ``[low, high]`` for (Tx, Ty, Tz, alpha, beta,
    gamma); refuses non-finite values, ``low >= high`` and a depth range not in front of the
    camera (``Tz`` must be > 0)."""
    b = finite_array(bounds, "bounds", (6, 2), rows=" (rows Tx, Ty, Tz, alpha, beta, gamma)")
    names = ("Tx", "Ty", "Tz", "alpha", "beta", "gamma")
    for i, (lo, hi) in enumerate(b):
        if lo >= hi:
            raise ValueError(f"bounds for {names[i]} need low < high, got [{lo}, {hi}]")
    if b[2, 0] <= Z_MIN:
        raise ValueError(f"Tz bounds must be > {Z_MIN} m (object in front of the camera), got "
                         f"[{b[2, 0]}, {b[2, 1]}]")
    return b


def default_bounds(model_points, image_points, K) -> np.ndarray:
    """The data-driven search box described in the module docstring, (6, 2)."""
    m = np.asarray(model_points, dtype=float)
    p = np.asarray(image_points, dtype=float)
    D = float(np.sqrt(((m[:, None] - m[None]) ** 2).sum(-1)).max())
    lo, hi = p.min(axis=0), p.max(axis=0)
    extent = max(float(np.linalg.norm(hi - lo)), 4.0)
    f = 0.5 * (K[0, 0] + K[1, 1])
    z0 = f * D / extent
    zlo, zhi = z0 / 3.0, 3.0 * z0 + D
    half = 0.5 * (hi - lo) + 2.0
    ulo, uhi = lo - half, hi + half
    xs = (np.array([ulo[0], uhi[0]]) - K[0, 2]) / K[0, 0]
    ys = (np.array([ulo[1], uhi[1]]) - K[1, 2]) / K[1, 1]
    tx = np.concatenate([xs * zlo, xs * zhi])
    ty = np.concatenate([ys * zlo, ys * zhi])
    b = np.array([[tx.min() - D, tx.max() + D], [ty.min() - D, ty.max() + D], [zlo, zhi],
                  [-np.pi, np.pi], [-np.pi, np.pi], [-np.pi, np.pi]])
    return b


def _periodic_for(bounds: np.ndarray) -> np.ndarray:
    full = (bounds[3:, 1] - bounds[3:, 0]) >= 2 * np.pi - 1e-9
    return np.concatenate([[False, False, False], full])


# ----------------------------------------------------------------------------- matching
def match_points(s, model_points, image_points, K, radius: float) -> np.ndarray:
    """Mutually nearest (image i, model j) pairs closer than ``radius`` px at chromosome ``s``;
    returns an (n, 2) int array."""
    uv, front = project(s, model_points, K)
    uv, front = uv[0], front[0]
    d = np.sqrt(((image_points[:, None, :] - uv[None, :, :]) ** 2).sum(-1))
    d[:, ~front] = np.inf
    if d.size == 0:
        return np.zeros((0, 2), dtype=int)
    j_of_i = d.argmin(axis=1)
    i_of_j = d.argmin(axis=0)
    i = np.arange(len(image_points))
    ok = (i_of_j[j_of_i] == i) & (d[i, j_of_i] < radius)
    return np.column_stack([i[ok], j_of_i[ok]])


def _polish(s, model, image, K, radius, score=None) -> tuple[np.ndarray, int]:
    from scipy.optimize import least_squares

    pairs = match_points(s, model, image, K, radius)
    if len(pairs) < 4:
        return s, 0
    P = image[pairs[:, 0]]
    X = model[pairs[:, 1]]

    def resid(x):
        uv, front = project(x, X, K)
        r = (uv[0] - P).ravel()
        return np.where(np.isfinite(r), r, 1e4)

    sol = least_squares(resid, s, method="lm", max_nfev=200, xtol=1e-12, ftol=1e-12)
    x = sol.x.copy()
    x[3:] = wrap_angles(x[3:])
    if score is None:
        score = lambda y: fitness_eq11(y, model, image, K)[0]  # noqa: E731
    if score(x) <= score(s) + 1e-9:
        return x, int(sol.nfev)
    return s, int(sol.nfev)


def finish_pose(s, model, image, K, cfg: EvoPoseConfig, evaluations: int, t0: float,
                extra_flags=(), polish_px: float | None = None, polish_score=None) -> PoseResult:
    """The :class:`PoseResult` of the searched chromosome ``s``: polished (``cfg.polish``, the
    Levenberg-Marquardt refinement on the mutually nearest pairs within ``polish_px``, default
    ``cfg.inlier_px``), matched within ``cfg.inlier_px``,
    its confidence ``(n - 3) / (m - 3)`` and ``"low_confidence"`` flag, equation-11 fitness and
    RMS (px); ``evaluations`` so far (plus the polish's), wall-clock from ``t0``
    (``time.perf_counter``). Every search (EvoPose's and a peer's) ends here."""
    if cfg.polish:
        s, nfev = _polish(s, model, image, K, cfg.inlier_px if polish_px is None else polish_px, polish_score)
        evaluations += nfev
    pairs = match_points(s, model, image, K, cfg.inlier_px)
    n = len(pairs)
    m = min(len(model), len(image))
    if m > 3:
        conf = float(np.clip((n - 3) / (m - 3), 0.0, 1.0))
    else:
        conf = 0.5 * float(n >= m)  # nothing beyond a minimal fit to check against
    if n:
        uv = project(s, model[pairs[:, 1]], K)[0][0]
        rms = float(np.sqrt(np.mean(np.sum((uv - image[pairs[:, 0]]) ** 2, axis=1))))
    else:
        rms = float("nan")
    flags = tuple(extra_flags)
    if conf < cfg.min_confidence:
        flags = flags + ("low_confidence",)
    R, t = pose_from_chromosome(s)
    return PoseResult(R, t, float(fitness_eq11(s, model, image, K)[0]), conf, s.copy(), n, rms,
                      int(evaluations), flags, time.perf_counter() - t0)


def tau_start_for(cfg: EvoPoseConfig, image: np.ndarray) -> float:
    """The annealed fitness's starting threshold (px): ``cfg.tau_start``, or twice the diagonal
    of the image points' bounding box (never below ``cfg.tau_end``)."""
    if cfg.tau_start is not None:
        return cfg.tau_start
    ext = float(np.linalg.norm(image.max(axis=0) - image.min(axis=0)))
    return max(2.0 * ext, cfg.tau_end)


def _visible(cfg: EvoPoseConfig, stage: bool) -> bool:
    """``cfg.visible_only``, where ``None`` means: on in the global stage, off elsewhere."""
    return stage if cfg.visible_only is None else bool(cfg.visible_only)


def make_problem(model, image, K, cfg: EvoPoseConfig, tau_start: float, stage: bool = False) -> PoseProblem:
    """The :class:`~agents.skills.evopose_problem.PoseProblem` (fitness) ``cfg`` asks for,
    annealed from ``tau_start``; ``stage`` marks the global stage (visibility on by default)."""
    return PoseProblem(model, image, K, robust=cfg.robust, tau_start=tau_start, tau_end=cfg.tau_end,
                       w_model=cfg.w_model, backend=cfg.backend, visible_only=_visible(cfg, stage))


# -------------------------------------------------------------------------------- static
def estimate_pose(model_points, image_points, K, *, seed: int = 0, budget: int | None = None,
                  bounds=None, config: EvoPoseConfig | None = None) -> PoseResult:
    """Pose of the model in the image by EvoPose (equation 11 minimised by an EA).

    ``model_points`` (M, 3) m in the object frame, ``image_points`` (P, 2) px (no
    correspondence, may hold false positives and miss points), ``K`` (3, 3). ``budget``:
    fitness evaluations (default ``config.budget``); ``bounds``: (6, 2) search box (default
    :func:`default_bounds`). Raises ``ValueError`` for degenerate models, empty or NaN images,
    fewer than :data:`~agents.skills.evopose_problem.MIN_IMAGE_POINTS` image points, bad
    (or singular) intrinsics and impossible bounds or budgets.
    """
    t0 = time.perf_counter()
    cfg = config or EvoPoseConfig()
    model = validate_model_points(model_points)
    image = validate_image_points(image_points, MIN_IMAGE_POINTS)
    K = validate_intrinsics(K)
    budget = cfg.budget if budget is None else budget
    if not isinstance(budget, (int, np.integer)) or budget < 2 * cfg.pop_size + 1:
        raise ValueError(f"budget must be an integer >= 2 * pop_size + 1 = {2 * cfg.pop_size + 1} "
                         f"evaluations (two generations and the final ranking), got {budget!r}")
    b = default_bounds(model, image, K) if bounds is None else validate_pose_bounds(bounds)
    rng = np.random.default_rng(seed)
    prob = make_problem(model, image, K, cfg, tau_start_for(cfg, image))
    to_s = None
    if cfg.encoding == "image" and bounds is None:
        b, to_s = image_encoding(image, K, b)
    per_rot = _COVER_EVALS * len(cfg.cover_starts)
    n_rot = min(cfg.cover_rotations, int(cfg.cover_share * budget) // per_rot)
    # the refinement costs at most 11 evaluations a candidate and step (7 for the Jacobian, up
    # to 4 damped tries); the budget is never exceeded
    keep = min(cfg.cover_keep, (budget - n_rot * per_rot - 1) // (11 * cfg.refine_steps + 1))
    if bounds is None and cfg.encoding == "image" and n_rot >= 200 and keep >= 5:
        return _solve_with_cover(model, image, K, replace(cfg, cover_keep=int(keep)), int(budget),
                                 n_rot, b, to_s, rng, t0)
    probs = [prob]
    if cfg.alternate and cfg.robust:  # odd starts search equation (11) itself
        probs.append(make_problem(model, image, K, replace(cfg, robust=False), tau_start_for(cfg, image)))

    def fitness_of(p):
        return p.evaluate if to_s is None else (lambda g, progress: p.evaluate(to_s(g), progress))
    best_s, best_f, evals, gens = None, np.inf, 0, 0
    budget = int(budget)
    starts = max(1, min(cfg.starts, budget // (2 * cfg.pop_size)))
    k = 0
    while budget - evals >= 2 * cfg.pop_size + 1:
        left = budget - evals - 1  # one evaluation is kept to rank this start's best
        share = left // (starts - k) if k < starts else left
        ea = TrackingEA(b, rng, cfg.ea_config(), Techniques.none(), periodic=_periodic_for(b))
        ea.run(fitness_of(probs[k % len(probs)]), share // cfg.pop_size - 1,
               stop_spread=cfg.collapse_spread if cfg.restart_on_collapse else None)
        evals += ea.evaluations
        gens += ea.evaluations // cfg.pop_size - 1
        x = ea.best_x[None] if to_s is None else to_s(ea.best_x[None])
        f = float(prob.evaluate(x, 1.0)[0])  # compare starts at the final threshold
        evals += 1
        if f < best_f:
            best_s, best_f = x[0].copy(), f
        k += 1
        if not (cfg.restart_on_collapse and ea.collapsed) and k >= starts:
            break
    res = finish_pose(best_s, model, image, K, cfg, evals, t0)
    res.generations = int(gens)
    return res


from agents.skills.evopose_cover import ICP_ITERS as _COVER_ICP  # noqa: E402

_COVER_EVALS = _COVER_ICP + 1  # per rotation and translation start: ICP iterations and the score


def _solve_with_cover(model, image, K, cfg: EvoPoseConfig, budget: int, n_rot: int, g, to_s, rng,
                      t0: float) -> PoseResult:
    """Cover of SO(3) -> the best distinct candidates refined -> the EA seeded with them (see
    :mod:`agents.skills.evopose_cover`); the EA is skipped when too little budget is left."""
    from agents.skills.evopose_cover import cover_candidates, distinct, refine_batch
    from agents.skills.evopose_problem import robust_fitness

    cand, evals = cover_candidates(model, image, K, n_rot, _COVER_ICP, cfg.cover_starts,
                                   cfg.cover_inplane, cfg.cover_perspective)
    ext = float(np.linalg.norm(image.max(axis=0) - image.min(axis=0)))
    tau = max(0.1 * ext, cfg.tau_end)
    if cfg.cover_score == "mutual":
        from agents.skills.evopose_problem import mutual_fitness

        fc = mutual_fitness(cand, model, image, K, tau, _visible(cfg, True))
    else:
        fc = robust_fitness(cand, model, image, K, tau, cfg.w_model, _visible(cfg, True))
    evals += len(cand)
    keep = distinct(cand, fc, cfg.cover_keep)
    X, e = refine_batch(cand[keep], model, image, K, np.geomspace(tau, cfg.tau_end, cfg.refine_steps))
    evals += e
    prob = make_problem(model, image, K, cfg, max(3.0 * cfg.tau_end, cfg.tau_end), stage=True)
    f = prob.evaluate(X, 1.0)
    evals += len(X)
    best_s, best_f = X[int(np.argmin(f))].copy(), float(f.min())
    left = budget - evals - 1
    if cfg.final_select == "mutual":  # kept for the final ranking and polish (at most 11 a step)
        left -= len(X) + 1 + cfg.final_polish * (cfg.final_polish_steps * 11 + 1)
    gens = 0
    if left >= 2 * cfg.pop_size:
        # the EA starts from the refined candidates (best first) in the image genotype, the box
        # widened to hold them
        X = X[np.argsort(f, kind="stable")]
        g = g.copy()
        uv = X[:, :3] @ K.T
        G = np.column_stack([uv[:, :2] / uv[:, 2:3], np.log(np.maximum(X[:, 2], Z_MIN)), X[:, 3:]])
        g[:3, 0] = np.minimum(g[:3, 0], G[:, :3].min(axis=0))
        g[:3, 1] = np.maximum(g[:3, 1], G[:, :3].max(axis=0))
        n_j = max(0, min(cfg.pop_size - len(G), len(G)))
        G = np.vstack([G, G[:n_j] + rng.standard_normal((n_j, 6)) * 0.01 * (g[:, 1] - g[:, 0])])
        ea = TrackingEA(g, rng, cfg.ea_config(), Techniques.none(), periodic=_periodic_for(g))
        ea.restart(init=G[: cfg.pop_size])
        ea.run(lambda x, p: prob.evaluate(to_s(x), p), left // cfg.pop_size - 1)
        evals += ea.evaluations
        gens = ea.evaluations // cfg.pop_size - 1
        x = to_s(ea.best_x[None])
        fx = float(prob.evaluate(x, 1.0)[0])
        evals += 1
        if fx < best_f:
            best_s, best_f = x[0].copy(), fx
        X = np.vstack([X, x])
    if cfg.final_select == "mutual":
        from agents.skills.evopose_problem import mutual_fitness

        fm = mutual_fitness(X, model, image, K, cfg.tau_end, _visible(cfg, True))
        evals += len(X)
        best_s = X[int(np.argmin(fm))].copy()
        if cfg.final_polish:
            # the best distinct candidates polished on their matched points (least squares), then
            # ranked by the squared one-to-one score: the thin bar's near-twin rolled ~90 degrees
            # about its long axis (cross-section 3 x 3.7 cm) fits about as well as the truth
            # until both are polished, and the L1 score prefers the twin where the squared one,
            # the Gaussian-noise likelihood, does not
            from agents.skills.evopose_cover import distinct, polish_batch

            top = distinct(X, fm, cfg.final_polish, 10.0)
            Xp, nf = polish_batch(X[top], model, image, K, cfg.inlier_px, cfg.final_polish_steps)
            fp = mutual_fitness(Xp, model, image, K, cfg.tau_end, _visible(cfg, True), cfg.final_squared)
            evals += nf + len(Xp)
            best_s = Xp[int(np.argmin(fp))].copy()
    from agents.skills.evopose_problem import mutual_fitness

    def ranking_score(y):  # the final ranking's score, which the last polish may not worsen
        return float(mutual_fitness(y, model, image, K, cfg.tau_end, _visible(cfg, True), True)[0])

    score = ranking_score if cfg.finish_accept == "mutual" else None
    res = finish_pose(best_s, model, image, K, cfg, evals, t0, polish_px=cfg.finish_polish_px,
                      polish_score=score)
    res.generations = int(gens)
    return res


def image_encoding(image: np.ndarray, K: np.ndarray, b: np.ndarray):
    """Genotype ``(u0, v0, ln Tz, alpha, beta, gamma)`` — where the object origin projects
    (px) and the log depth — for the phenotype ``s``; returns its box and the map to ``s``."""
    lo, hi = image.min(axis=0), image.max(axis=0)
    half = 0.5 * (hi - lo) + 2.0
    g = b.copy()
    g[0] = [lo[0] - half[0], hi[0] + half[0]]
    g[1] = [lo[1] - half[1], hi[1] + half[1]]
    g[2] = np.log(b[2])
    Kinv = np.linalg.inv(K)

    def to_s(genes: np.ndarray) -> np.ndarray:
        genes = np.atleast_2d(genes)
        z = np.exp(genes[:, 2])
        ray = np.column_stack([genes[:, 0], genes[:, 1], np.ones(len(genes))]) @ Kinv.T
        out = genes.copy()
        out[:, 0] = ray[:, 0] / ray[:, 2] * z
        out[:, 1] = ray[:, 1] / ray[:, 2] * z
        out[:, 2] = z
        return out

    return g, to_s


# ------------------------------------------------------------------------------ tracking
class PoseTracker:
    """Follows a moving object frame by frame; the EA population carries over and the Table 1
    ``techniques`` (:class:`evolution.tracking.Techniques`; ``"all"``, ``"none"`` or an
    instance) use a constant-velocity Kalman prediction of the pose.

    The first frame (and the frame after a lost one, flagged ``"reacquired"``) is a full
    static solve (:func:`estimate_pose`, ``config.budget`` evaluations) whose answer seeds the
    population; other frames get ``config.frame_budget``. ``restart_each_frame=True`` is the
    baseline: a fresh :func:`estimate_pose` every frame with the frame budget, no prediction.
    """

    def __init__(self, model_points, K, *, seed: int = 0, techniques="all",
                 config: EvoPoseConfig | None = None, restart_each_frame: bool = False) -> None:
        self.model = validate_model_points(model_points)
        self.K = validate_intrinsics(K)
        self.config = config or EvoPoseConfig()
        if isinstance(techniques, str):
            if techniques not in ("all", "none"):
                raise ValueError(f"techniques must be 'all', 'none' or a Techniques, got {techniques!r}")
            techniques = Techniques() if techniques == "all" else Techniques.none()
        if not isinstance(techniques, Techniques):
            raise TypeError(f"techniques must be 'all', 'none' or a Techniques, got {type(techniques).__name__}")
        self.techniques = techniques
        self.restart_each_frame = bool(restart_each_frame)
        self.rng = np.random.default_rng(seed)
        self.ea: TrackingEA | None = None
        self.last: PoseResult | None = None
        self.frame = 0

    def set_intrinsics(self, K) -> None:
        """Switch the camera matrix (a zoom, or another camera with the same frame): the track
        (population and prediction, which live in the camera frame) carries over."""
        self.K = validate_intrinsics(K)

    def _bounds(self, image: np.ndarray) -> np.ndarray:
        b = default_bounds(self.model, image, self.K)
        if self.last is not None and not self.last.low_confidence:
            t = self.last.translation
            span = np.abs(t[2]) * 0.5 + 1e-3
            b[:3, 0] = np.minimum(b[:3, 0], t - span)
            b[:3, 1] = np.maximum(b[:3, 1], t + span)
            b[2, 0] = max(b[2, 0], Z_MIN * 10)
        return b

    def update(self, image_points) -> PoseResult:
        """Estimate the pose in the next frame's ``image_points`` (P, 2) px."""
        t0 = time.perf_counter()
        cfg = self.config
        image = validate_image_points(image_points, MIN_IMAGE_POINTS)
        b = self._bounds(image)
        per = _periodic_for(b)
        lost = self.last is None or self.last.low_confidence
        seed = int(self.rng.integers(2**31 - 1))
        if self.restart_each_frame:
            budget = cfg.budget if self.last is None else cfg.frame_budget
            res = estimate_pose(self.model, image, self.K, seed=seed, budget=budget, config=cfg)
        elif self.ea is None or lost:
            # (re-)acquisition: a full static solve, then a population around its answer
            res = estimate_pose(self.model, image, self.K, seed=seed, budget=cfg.budget, config=cfg)
            if self.last is not None:
                res.flags = res.flags + ("reacquired",)
            refine = len(image) * cfg.tau_end * 4.0
            self.ea = TrackingEA(b, self.rng, cfg.ea_config(), self.techniques, periodic=per,
                                 refine_scale=refine)
            pop = res.chromosome + self.rng.standard_normal((cfg.pop_size, 6)) * (
                cfg.frame_min_step * self.ea.scale)
            pop[0] = res.chromosome
            self.ea.pop = self.ea._fold(pop)
            self.ea.fitness = np.arange(cfg.pop_size, dtype=float)  # row 0 is the best
            self.ea.best_x, self.ea.best_f = res.chromosome.copy(), float(res.fitness)
        else:
            self.ea.set_bounds(b)
            self.ea.new_frame()
            tau0 = tau_start_for(cfg, image) if cfg.frame_tau_start is None else cfg.frame_tau_start
            prob = make_problem(self.model, image, self.K, cfg, tau0)
            ev0 = self.ea.evaluations
            s, _ = self.ea.run(prob.evaluate, cfg.frame_budget // cfg.pop_size - 1, cfg.frame_min_step)
            res = finish_pose(s, self.model, image, self.K, cfg, self.ea.evaluations - ev0, t0)
            res.generations = cfg.frame_budget // cfg.pop_size - 1
            if cfg.polish:  # the polished pose is the frame's measurement
                self.ea.best_x = res.chromosome.copy()
                i = int(np.argmax(self.ea.fitness))
                self.ea.pop[i] = res.chromosome
                self.ea.fitness[i] = self.ea.best_f
        self.last = res
        self.frame += 1
        return res
