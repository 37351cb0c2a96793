"""Point pair features: "model globally, match locally" (Drost et al. 2010; seed 001 §4.2-4.5).

:class:`PPFMatcher` learns a model's global description offline and finds the model in a scene
cloud online:

1. **Feature** (eq. 4): for oriented points ``(m1, n1)``, ``(m2, n2)`` and ``d = m2 - m1``,
   ``F = (|d|, angle(n1, d), angle(n2, d), angle(n1, n2))``. Angles in [0, pi] come from
   ``atan2(|a x b|, a . b)``, which is accurate near 0 and pi.
2. **Global model description** (eq. 5): ``F`` is discretised with the distance step
   ``distance_step * diameter`` and the angle step ``2 pi / angle_bins``; the four integers are
   packed into one int64 key and the model pairs are sorted by key, so the hash table
   ``L: Z^4 -> A`` is a sorted array queried with ``np.searchsorted`` (no Python dict).
3. **Voting** (§4.4, eq. 6): for every scene reference point ``s_r`` and every scene point
   ``s_i`` within one model diameter, the model pairs with the same key vote for
   ``(m_r, alpha)`` with ``alpha = alpha_m - alpha_s``. ``alpha_x`` is the angle that rotates the
   second point of a pair about the x axis into the half-plane ``y > 0, z = 0`` once the
   reference point is moved to the origin and its normal turned onto +x. Each reference point
   is one pass of a compiled loop (``agents.skills.ppf_kernels.vote_references``: its pairs
   from a uniform grid, each pair's model bucket from a dense key table, the votes into an
   ``(n_model, n_angle)`` accumulator) and yields its accumulator peak as a pose hypothesis.
4. **Pose clustering** (§4.5): hypotheses sorted by votes join the first cluster whose first
   pose lies within ``cluster_translation * diameter`` and ``cluster_rotation`` radians (one
   compiled loop, ``ppf_kernels.greedy_clusters``); a cluster's pose is the vote-weighted mean
   (translations averaged, rotations by the eigenvector quaternion mean), its score the sum of
   votes — the "clustered and averaged poses" of the seed's Fig. 20.
5. **Refinement**: point-to-plane ICP (trimmed: correspondences within a shrinking radius,
   the nearest scene point from ``ppf_kernels.GridIndex``) against the scene. It is
   *occlusion-aware* (``occlusion_icp``): a model point whose camera ray meets scene surface in
   front of it by more than the current correspondence radius is hidden and gets no
   correspondence. Without that, the hidden points of a part with others lying on it pair with
   the occluders' surfaces (normals agree, distance within the radius) and pull the pose off:
   on the benchmark, an L-bracket 42 % visible drifted from the true pose to 0.16 diameters
   ADD in 20 iterations; with the test it stays at 0.006.
6. **Screening**: a partly visible target's cluster often ranks far down by votes (16th-56th,
   one block 40 % visible past the 64th, on the benchmark's misses), below those of larger,
   fully visible parts. The best ``n_screen`` clusters by votes, and the ``n_extra`` best
   of the clusters ranked ``n_screen + 1`` to ``n_prescreen`` by a cheap *pre-screen*
   score (support, unexplained and violating points of the voting model at the unrefined
   cluster pose, twice the verification tolerance, all poses in one KD-tree and one ray
   query; no ICP, edge or segment terms), each get ``screen_icp`` occlusion-aware ICP
   iterations on the voting cloud and a verification on it; the ``n_refine`` best-verified
   go on to refinement. Screening all ~300 clusters of that block's scene also finds it,
   at twice the matching time; 32 by votes plus 32 by pre-screen cost the same as the 64
   best-voted (measured alternating in one process) and find 1 target more.
7. **Verification**: a pose is scored per model point that faces the viewpoint: *supported*
   (a scene point within ``verify_distance * diameter`` whose normal agrees within 30
   degrees), *occluded* (the scene point on its camera ray lies in front: counts neither way)
   or *unexplained*; unexplained points whose ray scene point lies behind are also
   *violations* (the camera saw through the model). Support alone, with occlusions excused,
   prefers a part laid into a larger, fully visible part (an L into a block): two more
   terms catch that. *Edge probes* are points in a supported point's tangent plane just past
   the model's crease or rim (``probe_radius * diameter`` away, no model surface within 2.5
   tolerances; precomputed at ``fit``): a probe that meets scene surface with the same normal
   says the surface goes on where the model ends. *Segment overrun*: the scene is cut into
   smooth segments (neighbours within 0.8 sampling steps, normals within 20 degrees), and the
   scene points of segments that the pose rests on (at least 5 supported points) but that lie
   over 2 tolerances from the posed model count against it. The score is
   ``(supported - unexplained_weight * unexplained - violations - edge_weight * probe hits -
   segment_weight * overrun) / model points``; ``unexplained_weight = edge_weight =
   segment_weight = n_screen = 0`` is the earlier verification (support minus violations;
   ``n_screen = 0`` also turns off the pre-screen).
   Near-symmetric parts are often found upside down or turned 180 degrees (a flip about a
   principal axis almost fits); every top hypothesis is therefore also tried flipped by 180
   degrees about each principal axis of the model, refined, verified, and the best variant
   kept. The returned score is this verification score (at most 1; negative for a poorly
   explained pose) times ``(cluster votes / best cluster votes) ** vote_weight`` when
   positive: support alone prefers a part laid over a larger part's faces, the votes alone
   prefer large planar patches; their product ranks the true pose first more often than
   either.

Choices where the seed is silent (and why):

* the model diameter is the diagonal of the model's bounding box, as in OpenCV's
  ``PPF3DDetector``, so that relative steps mean the same in both;
* model and scene are sub-sampled with a voxel grid of edge ``sampling_step * diameter``;
* every ``scene_ref_step``-th sub-sampled scene point is a reference point (OpenCV's
  ``relativeSceneSampleStep = 1/5`` by default);
* to absorb noise at bin borders the model table also stores each pair under the neighbouring
  angle bin when the angle lies within ``spread`` of a bin edge (a quarter bin by default), a
  common remedy for quantisation (Hinterstoisser et al. 2016); ``spread=0`` turns it off;
* buckets of the table holding more than ``bucket_cap`` pairs are thinned to an even stride of
  ``bucket_cap`` entries: such keys come from degenerate features (pairs on one plane of a
  cube or block share a few keys by the hundred), carry little pose information, and would
  otherwise dominate the voting cost; ``bucket_cap=None`` keeps every pair;
* the model table's features come from matrix products over all ordered pairs (no per-pair
  cross products), the scene's from dot products (``|n x d|^2 = |d|^2 - (n . d)^2``).

Where the time goes (profiled with cProfile and per-line timers on a 2-core machine, sampling
step 0.05; "dense" is a 52 000-point cloud of a 22 cm bin with its floor kept, 7 600 points
after sub-sampling, 1 533 reference points, 2.4 million pairs and 20 million votes):

* before this version, matching took 3.3-6 s per dense scene and about 1 s per benchmark scene
  (floor removed). Voting was 65-75 % of it: building the pair list from
  ``query_ball_point``'s Python lists (``np.fromiter`` over 2.4 M indices, 0.2-0.4 s), two
  ``searchsorted`` calls per pair into the 250 000-entry table (0.3 s), and ten full-length
  temporaries per vote (index expansion, ``alpha``, ``floor``, ``mod``, the accumulator key) in
  4-million-vote blocks whose accumulators outgrew the cache. Pose clustering (10-15 %) looped
  in Python over (hypothesis, head) pairs and built a rotation mean for all ~1 300 clusters,
  of which 8 are used. ICP and verification took 10 % (40 ICP calls, mostly KD-tree queries),
  and ``voxel_downsample``'s ``np.unique(axis=0)`` plus ``np.add.at`` 0.15 s per scene.
* now: each block's pairs come from one ``sparse_distance_matrix`` call of the block's
  reference points against the scene tree; the pairing radius is cut (losslessly) to the
  model's longest distance bin, which drops a third of the pairs for parts whose longest chord
  is shorter than the box diagonal; the model bucket of a key is a gather from a dense
  ``(first, count)`` table over the whole key space (``_MAX_TABLE`` entries at most, else
  ``searchsorted``); ``floor((alpha + pi) / d_angle)`` is formed per vote by one add and one
  shift of packed fixed-point codes (see ``_vote``; the same bins as before up to a 2^-16 bin
  tie); blocks hold at most ``max_votes_per_block`` accumulator cells. Clustering loops once per
  head over boolean rows and averages only the clusters it returns; all coarse ICP variants (8
  clusters x 4 flips) run as one batch, as do the 8 fine ICPs. The hypotheses, clusters and
  refined poses are those of the previous version (votes equal, poses within 1e-12).
* then (second pass, same dense scenes, 0.86 s -> 0.45 s median in isolation): blocks of at
  most 500 000 accumulator cells (``max_votes_per_block``; 4 million spilled out of the cache:
  voting 0.62 s -> 0.44 s, smaller blocks lose to per-block overhead); the pair features from
  1-D coordinate arrays (a gather from an ``(N, 3)`` array costs ~13 ns per row, from a 1-D
  array under 1 ns, and ``einsum`` over gathered rows ~35 ns per pair) in float32 with int32
  keys (the poses on the six dense scenes came out bit-identical); the per-vote expansion
  in place with int32 model indices; the ICP's per-pose sums as one ``np.add.reduceat`` over
  the sorted correspondences instead of 45 ``bincount`` calls (poses within 1e-12).
* what remains on a dense scene (about 0.45 s): voting 0.29 s — the per-vote expansion
  (two ``repeat``, a gather, add, shift: 0.08 s), ``bincount`` (0.05 s) and the fold and
  argmax over the 45 million accumulator cells (0.04 s), the range queries (0.03 s), pair
  features and alpha (0.08 s); ICP and verification 0.12 s, nearly all of it ~150 000
  ``cKDTree.query`` calls' worth of points at ~0.6-0.8 us each (leaf size and balancing
  make no difference); clustering 0.02 s, sub-sampling and trees 0.03 s. Fewer votes need
  fewer reference points or pairs: every 10th instead of every 5th reference point halves the
  voting time but lost 1 of 29 targets at least 25 % visible on the benchmark scenes, so the
  default stays at 5.
* the occlusion-aware ICP (one more ray query per ICP iteration) and the screening of 64
  clusters (32 by votes, 32 by pre-screen, instead of 24) cost +22 % CPU time per benchmark
  scene and +8 % per dense scene (old and new settings alternating per scene in one process,
  on a loaded 2-core machine).
* third pass (benchmark scenes, 2-core AMD EPYC VM, idle; the poses bit-identical): the
  returned clusters' means in one batch (the per-cluster ``Rotation.from_matrix`` and ``eigh``
  were 10-20 % of a match); ``_verify`` scores a whole batch of poses in one KD-tree query per
  term (100 calls a match before); the ray test only for the points whose answer is used
  (unsupported points in verification, points with a correspondence in ICP); KD-tree queries
  with ``workers`` threads and the voting blocks on a thread pool (numpy releases the GIL in
  their array operations; each block writes its own slice). Median wall time per benchmark
  scene 1.04-1.09 s -> 0.60-0.79 s, dense 1.7-1.8 s -> 1.2-1.5 s (three runs each,
  alternating); the CPU time hardly changed. Left: ~0.5 million KD-tree query points per
  benchmark scene at ~1 us (half the time, half of them the occlusion ray test) and voting.
* fourth pass (2026-12-24, 2-core AMD EPYC VM shared with other work; poses and scores
  bit-identical on the 35 benchmark and 6 dense scenes). Profiled serially: numpy's float32
  ``arctan2`` runs at ~58 ns per element on this machine (no SIMD), so the three angle bins of
  every scene pair's key cost ~0.27 s of a dense scene's 1.0-1.3 s of voting. The bins now come
  from the cosines (``dot / |d|``, and ``n1 . n2``) by one lookup in a 16 384-cell table
  (``_AngleBins``); a cosine within 1e-5 of a bin edge is binned by ``arctan2`` as before, so
  every key is the ``arctan2`` key. The occlusion test keeps its definition (the range of the
  scene point whose direction is nearest the ray, within the angular tolerance) but is first
  asked of a range image (``_RayImage``, removed in the sixth pass: per pixel of a fifth of the
  tolerance, the least and greatest scene range within the tolerance's window, and whether a
  scene direction surely lies within it); where those bounds decide the answer (~45 % of the
  rays on the benchmark) the KD-tree is skipped, the rest go to it. A z-buffer in its place (the
  least range in the ray's pixel) was tried first: it excuses points behind noisy depth (the
  scene's surfaces spread over several voxels along the ray, up to ~10 mm), lost 2 of 29
  benchmark targets with a 3 x 3 splat and 1 target < 25 % visible without, and the pre-screen
  test's L-bracket 48 % visible at pixels of 0.6-1.2 tolerances, so it was dropped; an exact 2-D
  grid search for the nearest direction was slower than the KD-tree (1.5 us per ray). The voting
  accumulator is folded into int32 before its argmax (5x faster than over int64). Measured
  alternating with the third pass in one process, two runs on the loaded machine: median CPU per
  benchmark scene 1.00-1.10 s -> 0.93-0.99 s (6-10 %), per dense scene 2.05-2.06 s -> 1.82-1.94
  s (5-12 %); see BENCHMARKS.md. Left as before: the ICP's and verification's correspondence
  queries (~0.25 million KD-tree query points per benchmark scene in ICP, the 12-iteration fine
  ICP of 8 poses on the dense model the largest share), the rest of the ray tests, and the
  per-vote work (``arctan2`` of alpha, expansion, ``bincount``).
* fifth pass (2026-12-24, same machine beside another job; poses change, recall does not).
  Profiled serially per benchmark scene (~0.96 s CPU): ICP 0.38 s (correspondence queries
  0.15-0.17 s for ~0.2 million points, its ray tests 0.07-0.08 s, the rest arithmetic), the
  pre-screen 0.14 s, verification 0.16 s, voting 0.21 s. The correspondence query already
  has ``distance_upper_bound`` set to the current radius; ``eps=0.5``, leaf sizes 4-32 and
  spatially sorted queries each save at most ~12 % per query point (~0.9 us here), so the
  number of query points had to fall. Now (1) a pose leaves the ICP once its step moves no
  model point by more than ``icp_tolerance = 1e-3`` diameters (in the fine ICP ~40 % of
  the pose-iterations after the first lie below that; 3e-3 saved nothing more measurable);
  (2) the first two thirds of each ICP's iterations (``icp_thin``: 2 of the 3 screening, 3
  of the 5 coarse and 8 of the 12 fine ones) use every second model point; every third lost
  the L-bracket of ``test_a_low_voted_partly_hidden_part_is_found_by_the_pre_screen``;
  (3) the pre-screen scores every second voting model point (``prescreen_step = 2``).
  Two screening ICP iterations instead of three also lost that L-bracket. Measured
  alternating with the fourth pass in one process (``workers=-1``), two runs: benchmark
  scenes 1.26 / 1.09 s -> 1.03 / 0.84 s median CPU (-18 / -23 %), 0.82 / 1.20 s -> 0.65 /
  1.02 s wall; the early stop alone
  1.15 s -> 1.11 s, the thinned ICP alone 1.25 s -> 1.08 s; dense scenes unchanged
  (2.2-2.3 s CPU: their time is voting). Recall unchanged: 31/35, 27/29 at >= 25 %
  visible, dense 5/6, the same misses. See BENCHMARKS.md.
* sixth pass (2026-12-24, 2-core AMD EPYC VM, nearly idle; poses and scores bit-identical on
  the 35 benchmark and 6 dense scenes). Profiled per dense scene: voting ~0.85 s CPU, half of
  it the per-vote expansion and the int64 ``bincount`` with its fold (memory traffic of
  full-length temporaries), a tenth the range query; clustering 0.11 s (one numpy pass per
  cluster head over ~1 300 heads). Both are now compiled loops (numba, ``ppf_kernels``): the
  voting does per reference point exactly the float32 arithmetic of the numpy version in the
  same order (the angle table, ``arctan2`` near an edge, the fixed-point alpha codes), its
  pairs from a grid of cells one pairing radius wide instead of ``sparse_distance_matrix``,
  and counts into a folded ``(n_model, n_angle)`` int32 accumulator whose first maximum it
  tracks while voting; the clustering assigns each hypothesis to the first close head. With
  voting cheap, the KD-tree queries were the largest part: the ICP's, pre-screen's and
  verification's nearest-point queries within a bound, and the ray test's nearest-direction
  query, now go to ``GridIndex`` (a uniform grid with a dense cell-start table, the nearest
  point strictly within the bound, as ``cKDTree.query``; 1.4-3x faster per query point at
  these bounds), which also made the range image slower than asking the grid for every ray,
  so the image is gone; the smooth segments are a union-find over the same grid
  (``smooth_segments``, labels as ``connected_components``). The model's edge-probe and
  segment-extent queries stay on a KD-tree. Measured alternating with the fifth pass in one
  process: median wall per dense scene 0.87 s -> 0.42 s, per benchmark scene 0.46 s -> 0.26
  s; see BENCHMARKS.md. Left, per dense scene (~0.55 s CPU): voting ~0.2 s (the features and
  ``arctan2`` of about 1.5 million pairs, 15 million votes), the ICP's numpy arithmetic and
  verification ~0.1 s each, sub-sampling and grids ~0.04 s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from agents.skills.pointcloud import voxel_downsample
from agents.skills.ppf_kernels import (
    GridIndex,
    greedy_clusters,
    parallel_chunks,
    smooth_segments,
    vote_references,
)

__all__ = ["PPFMatcher", "ppf_feature", "pair_alpha", "MIN_POINTS"]

#: A point pair feature needs two oriented points.
MIN_POINTS = 2

#: Largest key space (entries) for which the model keeps a dense key lookup table.
_MAX_TABLE = 1 << 25

#: Fixed-point resolution of the fractional alpha bin in the packed vote codes (see _vote).
_SHIFT = 16
_FRAC = 1 << _SHIFT


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    cr = np.linalg.norm(np.cross(a, b), axis=-1)
    return np.arctan2(cr, np.einsum("...i,...i->...", a, b))


def ppf_feature(p1: np.ndarray, n1: np.ndarray, p2: np.ndarray, n2: np.ndarray) -> np.ndarray:
    """Eq. (4) for arrays of pairs: ``(..., 4)`` of ``(|d|, ang(n1,d), ang(n2,d), ang(n1,n2))``
    with ``d = p2 - p1`` (m, rad)."""
    d = np.asarray(p2, float) - np.asarray(p1, float)
    n1 = np.asarray(n1, float)
    n2 = np.asarray(n2, float)
    return np.stack([np.linalg.norm(d, axis=-1), _angle(n1, d), _angle(n2, d), _angle(n1, n2)],
                    axis=-1)


def _align_to_x(n: np.ndarray) -> np.ndarray:
    """Rotations ``(N, 3, 3)`` taking each unit normal onto +x (Rodrigues, batched)."""
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    x = np.array([1.0, 0.0, 0.0])
    v = np.cross(n, x)
    s2 = np.einsum("ij,ij->i", v, v)
    c = n[:, 0]
    K = np.zeros((len(n), 3, 3))
    K[:, 0, 1], K[:, 0, 2] = -v[:, 2], v[:, 1]
    K[:, 1, 0], K[:, 1, 2] = v[:, 2], -v[:, 0]
    K[:, 2, 0], K[:, 2, 1] = -v[:, 1], v[:, 0]
    safe = s2 > 1e-12
    f = np.where(safe, (1 - c) / np.where(safe, s2, 1.0), 0.0)
    R = np.eye(3)[None] + K + (K @ K) * f[:, None, None]
    anti = (~safe) & (c < 0)
    R[anti] = np.diag([-1.0, -1.0, 1.0])
    return R


def pair_alpha(p_ref: np.ndarray, n_ref: np.ndarray, p_other: np.ndarray) -> np.ndarray:
    """``alpha_x`` of eq. (6) for each pair: minus the angle of the second point about x in the
    frame where the reference point is at the origin with its normal on +x (rad)."""
    R = _align_to_x(np.atleast_2d(n_ref))
    return _alpha_from_R(R, np.atleast_2d(p_other) - np.atleast_2d(p_ref))


def _alpha_from_R(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``-atan2(z, y)`` of ``R v`` for batched rotations ``R`` and offsets ``v``."""
    qy = np.einsum("ni,ni->n", R[:, 1], v)
    qz = np.einsum("ni,ni->n", R[:, 2], v)
    return -np.arctan2(qz, qy)


def _angle_from_dot(dot: np.ndarray, norm2: np.ndarray) -> np.ndarray:
    """Angle between a unit vector and a vector of squared length ``norm2`` given their dot."""
    return np.arctan2(np.sqrt(np.maximum(norm2 - dot * dot, 0.0)), dot)


def _dense_features(p: np.ndarray, n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (4) and ``alpha`` for all ordered pairs ``(i, j)`` of a cloud with unit normals, as
    ``(m, m, 4)`` and ``(m, m)`` arrays, from matrix products: with ``d_ij = p_j - p_i``,
    ``n_i . d_ij = (N P^T)_ij - (n_i . p_i)`` and ``|n x d|^2 = |d|^2 - (n . d)^2``."""
    NP = n @ p.T                                   # NP[a, b] = n_a . p_b
    sq = np.einsum("ij,ij->i", p, p)
    d2 = np.maximum(sq[None, :] + sq[:, None] - 2 * p @ p.T, 0.0)
    dot1 = NP - np.diag(NP)[:, None]               # n_i . (p_j - p_i)
    dot2 = np.diag(NP)[None, :] - NP.T             # n_j . (p_j - p_i)
    dot12 = np.clip(n @ n.T, -1.0, 1.0)
    F = np.stack([np.sqrt(d2), _angle_from_dot(dot1, d2), _angle_from_dot(dot2, d2),
                  np.arctan2(np.sqrt(np.maximum(1.0 - dot12 * dot12, 0.0)), dot12)], axis=-1)
    R = _align_to_x(n)
    RY = R[:, 1] @ p.T                             # RY[i, j] = R_i[1] . p_j
    RZ = R[:, 2] @ p.T
    alpha = -np.arctan2(RZ - np.diag(RZ)[:, None], RY - np.diag(RY)[:, None])
    return F, alpha


def _rot_x(a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    R = np.zeros((len(a), 3, 3))
    R[:, 0, 0] = 1
    R[:, 1, 1], R[:, 1, 2] = c, -s
    R[:, 2, 1], R[:, 2, 2] = s, c
    return R


def _ray_classes(rays: tuple, v: np.ndarray, r: np.ndarray, tol: float, workers: int,
                 behind_too: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """The ray test for model points at offsets ``v`` from the viewpoint (lengths ``r``):
    is the scene point whose direction is nearest the point's (within the angular tolerance)
    more than ``tol`` behind it, and more than ``tol`` in front? Two boolean arrays (False
    where no scene direction lies within the tolerance).

    ``rays`` is ``(index of the scene's unit directions, their ranges, tolerance)`` (a
    :class:`~agents.skills.ppf_kernels.GridIndex` or a ``cKDTree``: the same answers).
    ``behind_too=False`` computes only the second array (the first is then all False)."""
    dir_index, ranges, ang = rays[:3]
    n = len(v)
    behind = np.zeros(n, dtype=bool)
    front = np.zeros(n, dtype=bool)
    if n == 0:
        return behind, front
    dd, di = dir_index.query(v / r[:, None], distance_upper_bound=ang, workers=workers)
    seen = np.flatnonzero(np.isfinite(dd))
    sr = ranges[di[seen]]
    front[seen] = sr < r[seen] - tol
    if behind_too:
        behind[seen] = sr > r[seen] + tol
    return behind, front


class _AngleBins:
    """``trunc(angle * ia)`` for angles in ``[0, pi]`` given by their cosine, as one table
    lookup: the cosine range ``[-1, 1]`` is cut into ``cells`` equal cells, each holding the
    bin of every angle whose cosine falls into it, or -1 when the cell lies within ``margin``
    of a bin edge (those few pairs are binned by ``arctan2``: ``ppf_kernels._angle_bin``). The
    margin is far above the rounding of the float32 cosines (~1e-7), so a bin from the table
    is the one ``arctan2`` gives."""

    _cache: dict = {}

    def __init__(self, na: int, ia: np.float32, cells: int = 1 << 14,
                 margin: float = 1e-5) -> None:
        self.scale = np.float32(cells / 2)
        self.offset = np.float32(cells / 2 + 2)             # 2 guard cells at either end
        n = cells + 4
        lo = (np.arange(n) - 2 - cells / 2) / (cells / 2)   # cosine at each cell's low end
        hi = lo + 2.0 / cells
        a_lo = np.arccos(np.clip(hi, -1, 1))                # the cell's smallest angle
        b = np.floor(a_lo * float(ia)).astype(np.int64)
        edges = np.cos(np.arange(1, na // 2 + 2) / float(ia))   # cosine of each bin edge
        near = np.zeros(n, dtype=bool)
        for e in edges:
            near |= (lo - margin <= e) & (e <= hi + margin)
        near |= (lo < -1 + margin) | (hi > 1 - margin)      # the ends: angle 0 and pi
        self.table = np.where(near, -1, b).astype(np.int16)

    @classmethod
    def get(cls, na: int, ia: np.float32) -> "_AngleBins":
        key = (int(na), float(ia))
        if key not in cls._cache:
            cls._cache[key] = cls(na, ia)
        return cls._cache[key]


@dataclass
class _Model:
    points: np.ndarray        # sub-sampled model points (m)
    normals: np.ndarray
    keys: np.ndarray          # sorted packed keys of all ordered pairs
    ref: np.ndarray           # model reference index of each sorted pair
    alpha: np.ndarray         # alpha_m of each sorted pair
    vote_row: np.ndarray      # ``ref * n_angle`` per sorted pair (int32): its accumulator row
    vote_frac: np.ndarray     # ``floor(a) * _FRAC + frac(a) * _FRAC`` per sorted pair (int32),
                              # ``a = (alpha_m + pi) / d_angle`` (see ppf_kernels)
    table: tuple[np.ndarray, np.ndarray] | None   # dense key -> (first pair, count) lookup
    max_dist_bin: int         # largest distance bin of any model pair
    dense: np.ndarray         # denser model cloud for ICP / verification
    dense_normals: np.ndarray
    centroid: np.ndarray
    axes: np.ndarray          # principal axes (3, 3), columns
    dense_tree: cKDTree       # of ``dense`` (the segment-extent test of _verify)
    probes: tuple             # per cloud ("coarse" = points, "dense"): edge probes and hosts


class PPFMatcher:
    """Find a rigid model in a scene cloud by point pair features (see the module docstring).

    ``sampling_step`` and ``distance_step`` are fractions of the model diameter (bounding-box
    diagonal), as in OpenCV's ``PPF3DDetector``; ``angle_bins`` is ``n_angle`` of §4.3.
    ``workers``: threads for the neighbour queries and the voting (-1: every core; the poses
    do not depend on it).
    ``icp_tolerance``: a pose leaves the ICP once its step moves no model point by more than
    this fraction of the diameter (``|rotation| * diameter + |translation|``; per pose in a
    batch); 0 keeps only the negligible-step rule (step under 1e-7).
    ``icp_thin``: the first ``int(icp_thin * iterations)`` iterations of each ICP use every
    second model point (coarse to fine; 0 turns it off).
    ``prescreen_step``: the pre-screen scores every ``prescreen_step``-th voting model point.
    ``icp_tolerance=0, icp_thin=0, prescreen_step=1`` is the matcher before the fifth pass
    (module docstring), pose for pose.
    """

    def __init__(self, sampling_step: float = 0.05, distance_step: float = 0.05,
                 angle_bins: int = 30, *, scene_ref_step: int = 5, spread: float = 0.25,
                 cluster_translation: float = 0.1, cluster_rotation: float = np.deg2rad(24),
                 n_refine: int = 8, icp_iterations: int = 12, verify_distance: float = 0.04,
                 check_flips: bool = True, bucket_cap: int | None = 48,
                 vote_weight: float = 0.5,
                 max_votes_per_block: int = 500_000, n_screen: int = 32,
                 screen_icp: int = 3, unexplained_weight: float = 2.0,
                 edge_weight: float = 3.0, segment_weight: float = 1.0,
                 probe_radius: float = 0.15, occlusion_icp: bool = True,
                 n_prescreen: int = 256, n_extra: int = 32, workers: int = -1,
                 icp_tolerance: float = 1e-3,
                 icp_thin: float = 0.67, prescreen_step: int = 2) -> None:
        for name, val in (("sampling_step", sampling_step), ("distance_step", distance_step)):
            if not 0 < val < 1:
                raise ValueError(f"{name} must be in (0, 1) (a fraction of the model diameter), "
                                 f"got {val}")
        if not isinstance(angle_bins, (int, np.integer)) or not 4 <= angle_bins <= 360:
            raise ValueError(f"angle_bins must be an integer in [4, 360], got {angle_bins!r}")
        if scene_ref_step < 1:
            raise ValueError(f"scene_ref_step must be >= 1, got {scene_ref_step}")
        if not 0 <= spread < 0.5:
            raise ValueError(f"spread must be in [0, 0.5) (a fraction of a bin), got {spread}")
        self.sampling_step = float(sampling_step)
        self.distance_step = float(distance_step)
        self.angle_bins = int(angle_bins)
        self.scene_ref_step = int(scene_ref_step)
        self.spread = float(spread)
        self.cluster_translation = float(cluster_translation)
        self.cluster_rotation = float(cluster_rotation)
        self.n_refine = int(n_refine)
        self.icp_iterations = int(icp_iterations)
        self.verify_distance = float(verify_distance)
        self.check_flips = bool(check_flips)
        if bucket_cap is not None and bucket_cap < 1:
            raise ValueError(f"bucket_cap must be >= 1 or None, got {bucket_cap}")
        self.bucket_cap = bucket_cap
        if vote_weight < 0:
            raise ValueError(f"vote_weight must be >= 0, got {vote_weight}")
        self.vote_weight = float(vote_weight)
        self.max_votes_per_block = int(max_votes_per_block)
        for name, val in (("unexplained_weight", unexplained_weight),
                          ("edge_weight", edge_weight), ("segment_weight", segment_weight)):
            if val < 0:
                raise ValueError(f"{name} must be >= 0, got {val}")
        if not 0 < probe_radius < 1:
            raise ValueError(f"probe_radius must be in (0, 1) (a fraction of the model "
                             f"diameter), got {probe_radius}")
        self.n_screen = int(n_screen)
        self.screen_icp = int(screen_icp)
        self.unexplained_weight = float(unexplained_weight)
        self.edge_weight = float(edge_weight)
        self.segment_weight = float(segment_weight)
        self.probe_radius = float(probe_radius)
        self.occlusion_icp = bool(occlusion_icp)
        if n_prescreen < 0 or n_extra < 0:
            raise ValueError(f"n_prescreen and n_extra must be >= 0, got {n_prescreen}, "
                             f"{n_extra}")
        self.n_prescreen = int(n_prescreen)
        self.n_extra = int(n_extra)
        if not isinstance(workers, (int, np.integer)) or workers == 0 or workers < -1:
            raise ValueError(f"workers must be -1 (every core) or a positive integer, got "
                             f"{workers!r}")
        self.workers = int(workers)
        if icp_tolerance < 0:
            raise ValueError(f"icp_tolerance must be >= 0, got {icp_tolerance}")
        if not 0 <= icp_thin < 1:
            raise ValueError(f"icp_thin must be in [0, 1), got {icp_thin}")
        self.icp_tolerance = float(icp_tolerance)
        self.icp_thin = float(icp_thin)
        if prescreen_step < 1:
            raise ValueError(f"prescreen_step must be >= 1, got {prescreen_step}")
        self.prescreen_step = int(prescreen_step)
        self._segment_cache: tuple | None = None
        self.diameter: float | None = None
        self._m: _Model | None = None

    # ----------------------------------------------------------------------------- keys
    @property
    def angle_step(self) -> float:
        """``d_angle = 2 pi / n_angle`` (rad)."""
        return 2 * np.pi / self.angle_bins

    def _quantise(self, F: np.ndarray) -> np.ndarray:
        """Integer feature ``(.., 4)``: distance and angle bins."""
        q = np.empty(F.shape, dtype=np.int64)
        q[..., 0] = np.floor(F[..., 0] / (self.distance_step * self.diameter))
        q[..., 1:] = np.floor(F[..., 1:] / self.angle_step)
        return q

    def _pack(self, q: np.ndarray) -> np.ndarray:
        a = self.angle_bins
        return ((q[..., 0] * a + q[..., 1]) * a + q[..., 2]) * a + q[..., 3]

    # ------------------------------------------------------------------------------ fit
    def fit(self, model_points: np.ndarray, model_normals: np.ndarray) -> "PPFMatcher":
        """Build the global model description (eq. 5) from an oriented model cloud (m)."""
        p = np.asarray(model_points, float)
        n = np.asarray(model_normals, float)
        if p.ndim != 2 or p.shape[1] != 3 or n.shape != p.shape:
            raise ValueError(f"model_points and model_normals must both be (N, 3), got "
                             f"{p.shape} and {n.shape}")
        if len(p) < MIN_POINTS:
            raise ValueError(f"a point pair feature needs at least {MIN_POINTS} oriented model "
                             f"points, got {len(p)}")
        nn = np.linalg.norm(n, axis=1)
        if not np.all(np.isfinite(p)) or not np.all(nn > 1e-9):
            raise ValueError("model points must be finite and normals non-zero")
        n = n / nn[:, None]
        self.diameter = float(np.linalg.norm(p.max(axis=0) - p.min(axis=0)))
        if self.diameter <= 0:
            raise ValueError("model points all coincide (diameter 0)")
        step = self.sampling_step * self.diameter
        ps, ns, _ = voxel_downsample(p, step, normals=n)
        if len(ps) < MIN_POINTS:
            raise ValueError(f"after sub-sampling at {step:.4g} m the model keeps {len(ps)} "
                             f"point(s); a point pair feature needs {MIN_POINTS}")
        pd, nd, _ = voxel_downsample(p, step / 2, normals=n)
        m = len(ps)
        i, j = np.nonzero(~np.eye(m, dtype=bool))
        F, alpha = _dense_features(ps, ns)
        F, alpha = F[i, j], alpha[i, j]
        q = self._quantise(F)
        if self.spread > 0:
            # also file each pair under the neighbouring angle bin when close to an edge
            frac = F[:, 1:] / self.angle_step - q[:, 1:]
            extra_q, extra_i, extra_a = [q], [i], [alpha]
            for c in range(3):
                for side, mask in ((-1, frac[:, c] < self.spread),
                                   (1, frac[:, c] > 1 - self.spread)):
                    qq = q[mask].copy()
                    qq[:, c + 1] += side
                    extra_q.append(qq)
                    extra_i.append(i[mask])
                    extra_a.append(alpha[mask])
            q = np.concatenate(extra_q)
            i = np.concatenate(extra_i)
            alpha = np.concatenate(extra_a)
        keys = self._pack(q)
        order = np.argsort(keys, kind="stable")
        keys, i, alpha = keys[order], i[order], alpha[order]
        if self.bucket_cap is not None:
            # thin over-full buckets (degenerate features, e.g. pairs on one plane) to an even
            # stride of at most bucket_cap entries: they carry little pose information
            start = np.r_[0, np.nonzero(keys[1:] != keys[:-1])[0] + 1]
            size = np.diff(np.r_[start, len(keys)])
            gsize = np.repeat(size, size)
            rank = np.arange(len(keys)) - np.repeat(start, size)
            stride = -(-gsize // self.bucket_cap)
            keep = rank % stride == 0
            keys, i, alpha = keys[keep], i[keep], alpha[keep]
        na = self.angle_bins
        a = np.mod((alpha + np.pi) / self.angle_step, na)
        ai = np.minimum(np.floor(a), na - 1)
        fa = np.minimum(np.floor((a - ai) * _FRAC), _FRAC - 1)
        vote_row = (i * na).astype(np.int32)
        vote_frac = (ai.astype(np.int64) * _FRAC + fa.astype(np.int64)).astype(np.int32)
        table = self._key_table(keys)
        c = pd.mean(axis=0)
        _, _, vt = np.linalg.svd(pd - c, full_matrices=False)
        dense_tree = cKDTree(pd)
        probes = (self._edge_probes(ps, ns, dense_tree), self._edge_probes(pd, nd, dense_tree))
        self._m = _Model(ps, ns, keys, i, alpha, vote_row, vote_frac, table,
                         int(q[:, 0].max()), pd, nd, c, vt.T, dense_tree, probes)
        return self

    def _edge_probes(self, p: np.ndarray, n: np.ndarray, dense_tree: cKDTree
                     ) -> tuple[np.ndarray, np.ndarray]:
        """Points where the model's surface ends: for each model point, 8 points at
        ``probe_radius * diameter`` in its tangent plane, kept where no model surface lies within
        2.5 verification tolerances (past a crease or the rim of a face). Returned as
        ``(probes (K, 3), host index (K,))``."""
        tol = self.verify_distance * self.diameter
        a = np.where(np.abs(n[:, :1]) < 0.9, np.array([[1.0, 0.0, 0.0]]),
                     np.array([[0.0, 1.0, 0.0]]))
        u = np.cross(n, a)
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        v = np.cross(n, u)
        ang = np.arange(8) * (np.pi / 4)
        r = self.probe_radius * self.diameter
        q = (p[:, None] + r * (np.cos(ang)[None, :, None] * u[:, None]
                               + np.sin(ang)[None, :, None] * v[:, None])).reshape(-1, 3)
        host = np.repeat(np.arange(len(p)), 8)
        d, _ = dense_tree.query(q)
        keep = d > 2.5 * tol
        return q[keep], host[keep]

    def _key_space(self) -> int:
        """Number of packed keys a scene pair within one diameter can have."""
        a = self.angle_bins
        return (int(np.floor(1.0 / self.distance_step)) + 2) * a ** 3

    def _key_table(self, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Dense arrays ``first[key], count[key]`` over the scene key space (a gather instead
        of two binary searches per scene pair); ``None`` when that space is too large."""
        size = self._key_space()
        if size > _MAX_TABLE:
            return None
        size += 1                        # a last, empty entry for out-of-range scene keys
        start = np.r_[0, np.nonzero(keys[1:] != keys[:-1])[0] + 1]
        uk = keys[start]
        cnt = np.diff(np.r_[start, len(keys)])
        ok = (uk >= 0) & (uk < size)
        first = np.zeros(size, dtype=np.int32)
        count = np.zeros(size, dtype=np.int32)
        first[uk[ok]] = start[ok]
        count[uk[ok]] = cnt[ok]
        return first, count

    @property
    def model_points(self) -> np.ndarray:
        """The sub-sampled model cloud used for voting (m)."""
        self._require_fit()
        return self._m.points

    def _require_fit(self) -> None:
        if self._m is None:
            raise RuntimeError("PPFMatcher.fit(model_points, model_normals) must come first")

    # ---------------------------------------------------------------------------- match
    def match(self, scene_points: np.ndarray, scene_normals: np.ndarray, top_k: int = 5,
              viewpoint: np.ndarray | tuple = (0.0, 0.0, 0.0)) -> list[tuple[np.ndarray, float]]:
        """Poses of the model in the scene: ``[(4x4 model->scene transform, score), ...]``,
        best first, at most ``top_k``. ``viewpoint`` is the camera centre in scene coordinates
        (m), used to decide which model points the camera can see during verification.
        An empty list means no hypothesis was found."""
        self._require_fit()
        m = self._m
        s = np.asarray(scene_points, float)
        sn = np.asarray(scene_normals, float)
        if s.ndim != 2 or s.shape[1] != 3 or sn.shape != s.shape:
            raise ValueError(f"scene_points and scene_normals must both be (N, 3), got "
                             f"{s.shape} and {sn.shape}")
        if top_k < 1:
            raise ValueError(f"top_k must be >= 1, got {top_k}")
        if len(s) < MIN_POINTS:
            raise ValueError(f"a point pair feature needs at least {MIN_POINTS} oriented scene "
                             f"points, got {len(s)}")
        ok = np.all(np.isfinite(s), axis=1) & (np.linalg.norm(sn, axis=1) > 1e-9)
        s, sn = s[ok], sn[ok]
        if len(s) < MIN_POINTS:
            raise ValueError(f"the scene has {len(s)} finite oriented point(s); a point pair "
                             f"feature needs {MIN_POINTS}")
        sn = sn / np.linalg.norm(sn, axis=1, keepdims=True)
        step = self.sampling_step * self.diameter
        ss, ssn, _ = voxel_downsample(s, step, normals=sn)
        sd, sdn, _ = voxel_downsample(s, step / 2, normals=sn)
        if len(ss) < MIN_POINTS:
            raise ValueError(f"after sub-sampling at {step:.4g} m the scene keeps {len(ss)} "
                             f"point(s); a point pair feature needs {MIN_POINTS}")
        poses, votes = self._vote(ss, ssn)
        if len(poses) == 0:
            return []
        # n_screen = 0: no screening at all (the n_refine best-voted clusters are refined)
        clusters = self._cluster(poses, votes, keep=max(
            1, self.n_refine, self.n_screen, self.n_prescreen if self.n_screen > 0 else 0))
        view = np.asarray(viewpoint, float)
        # the correspondence queries of ICP and verification (bounds of 0.04-0.1 diameters)
        near = GridIndex(sd, 0.06 * self.diameter)
        vs = sd - view
        rng_s = np.linalg.norm(vs, axis=1)
        # angular tolerance of the ray test: half the sub-sampling step at the median range
        ang = 0.75 * step / float(np.median(rng_s))
        dirs = vs / rng_s[:, None]
        rays = (GridIndex(dirs, ang), rng_s, ang)
        self._segment_cache = self._segments(sd, sdn)
        if len(clusters) > self.n_refine and self.n_screen > 0:
            # screening: a short ICP of each cluster pose on the voting cloud, verified on it;
            # the best-verified n_refine clusters go on (a partly visible target's cluster
            # often ranks far down by votes, below those of larger, fully visible parts)
            cand = np.stack([T for T, _ in clusters])
            if len(cand) > self.n_screen:
                # pre-screen: the clusters past the n_screen best-voted get a cheap batched
                # score (no ICP, no edge or segment terms); the n_extra best of them join
                q = self._quick_scores(cand[self.n_screen:], sd, sdn, near, view, rays)
                extra = self.n_screen + np.argsort(-q, kind="stable")[: self.n_extra]
                sel = np.r_[np.arange(self.n_screen), np.sort(extra)]
                cand = cand[sel]
                clusters = [clusters[i] for i in sel]
            if self.screen_icp > 0:
                cand = self._icp(cand, m.points, m.normals, sd, sdn, near, view,
                                 self.screen_icp, rays, thin=self._thin(self.screen_icp))
            sc = self._verify(cand, sd, sdn, near, view, rays, coarse=True)
            keep = np.sort(np.argsort(-sc, kind="stable")[: self.n_refine])
            clusters = [clusters[i] for i in keep]
        results: list[tuple[np.ndarray, float]] = []
        top_votes = clusters[0][1]
        # coarse ICP on the voting cloud for every variant of every cluster (one batch), then
        # fine ICP on the dense model for the best-verified variant of each cluster (one batch)
        heads = clusters[: self.n_refine]
        if not heads:
            return []
        variants = np.stack([V for T, _ in heads
                             for V in [T] + ([T @ F for F in self._flips()]
                                             if self.check_flips else [])])
        per = len(variants) // len(heads)
        coarse = self._icp(variants, m.points, m.normals, sd, sdn, near, view, 5, rays,
                           thin=self._thin(5))
        scores = self._verify(coarse, sd, sdn, near, view, rays)
        best = coarse[np.arange(len(heads)) * per + scores.reshape(len(heads), per).argmax(1)]
        fine = self._icp(best, m.dense, m.dense_normals, sd, sdn, near, view,
                         self.icp_iterations, rays, thin=self._thin(self.icp_iterations))
        for R, support, (_, votes) in zip(fine, self._verify(fine, sd, sdn, near, view, rays),
                                          heads):
            support = float(support)
            # the vote factor only scales positive scores (a factor < 1 would raise a
            # negative one)
            results.append((R, support * (votes / top_votes) ** self.vote_weight
                            if support > 0 else support))
        self._segment_cache = None
        results.sort(key=lambda r: -r[1])
        # drop near-duplicates after refinement
        kept: list[tuple[np.ndarray, float]] = []
        for T, sc in results:
            if all(not self._close(T, K) for K, _ in kept):
                kept.append((T, float(sc)))
        return kept[:top_k]

    def _vote(self, ss: np.ndarray, ssn: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One hypothesis per scene reference point: the peak of its ``(m_r, alpha)``
        accumulator, as a ``(R, 4, 4)`` pose array and the peak's votes.

        The pairs, keys and votes of each reference point are one compiled loop
        (:func:`agents.skills.ppf_kernels.vote_references`), run on chunks of reference points.
        ``alpha = alpha_m - alpha_s`` is binned exactly as ``floor((alpha + pi) / d_angle) mod
        n_angle`` without forming ``alpha`` per vote: with ``a = (alpha_m + pi) / d_angle`` and
        ``t = -alpha_s / d_angle`` (both mod ``n_angle``), ``floor(a + t) = floor(a) + floor(t)
        + [frac(a) + frac(t) >= 1]``, which lies in ``[0, 2 n_angle)``; the model's ``floor(a)``
        and fraction are packed into one fixed-point code per model pair (``_Model.vote_frac``),
        and a sum past ``n_angle`` wraps around.
        """
        m = self._m
        nm, na = len(m.points), self.angle_bins
        refs = np.arange(0, len(ss), self.scene_ref_step)
        nr = len(refs)
        Rs_ref = _align_to_x(ssn[refs])
        best_mr = np.zeros(nr, dtype=np.int64)
        best_ab = np.zeros(nr, dtype=np.int64)
        best_v = np.zeros(nr)
        # pairs longer than the model's longest distance bin have no key in the table
        radius = min(self.diameter, (m.max_dist_bin + 1) * self.distance_step * self.diameter)
        # the pair arithmetic in float32 (points relative to their mean): a feature or alpha
        # moves by ~1e-7 of a bin, so a pair changes bin only when it lies that close to a border
        f32 = np.float32
        P = np.stack([ss[:, c] - ss[:, c].mean() for c in range(3)], axis=1).astype(f32)
        N = np.ascontiguousarray(ssn, dtype=f32)
        RY = np.ascontiguousarray(Rs_ref[:, 1], dtype=f32)
        RZ = np.ascontiguousarray(Rs_ref[:, 2], dtype=f32)
        lut = _AngleBins.get(na, f32(1.0 / self.angle_step))
        grid = GridIndex(ss, radius)
        first, count = m.table if m.table is not None else (np.zeros(0, np.int32),) * 2
        # the scene in grid order, and each reference point's place in it
        P, N = P[grid.order], N[grid.order]
        pos = np.argsort(grid.order)[refs]

        def chunk(r0: int, r1: int) -> None:
            vote_references(r0, r1, pos, grid.sorted, P, N, RY, RZ, grid.start, grid.lo,
                            grid.dims, grid.edge, float(radius),
                            f32(1.0 / (self.distance_step * self.diameter)),
                            f32(1.0 / self.angle_step), na, _SHIFT, lut.table, lut.scale,
                            lut.offset, self._key_space(), first, count, m.keys, m.vote_row,
                            m.vote_frac, nm, best_v, best_mr, best_ab)

        # the compiled loop releases the GIL: with several cores, chunks of reference points
        # run on a thread pool (each writes only its own slice)
        parallel_chunks(chunk, nr, self.workers)
        good = best_v > 0
        if not good.any():
            return np.zeros((0, 4, 4)), np.zeros(0)
        refs, best_mr, best_ab, best_v = refs[good], best_mr[good], best_ab[good], best_v[good]
        alpha = (best_ab + 0.5) * self.angle_step - np.pi
        Rm = _align_to_x(m.normals[best_mr])
        Rs = Rs_ref[good]
        Rx = _rot_x(alpha)
        # T = inv(Ts) Rx(alpha) Tm, with Tx = [Rx, -Rx p]
        R = np.einsum("nji,njk,nkl->nil", Rs, Rx, Rm)
        t = ss[refs] - np.einsum("nij,nj->ni", R, m.points[best_mr])
        T = np.tile(np.eye(4), (len(refs), 1, 1))
        T[:, :3, :3] = R
        T[:, :3, 3] = t
        return T, best_v

    def _cluster(self, poses: np.ndarray, votes: np.ndarray,
                 keep: int | None = None) -> list[tuple[np.ndarray, float]]:
        """Greedy pose clustering (§4.5); clusters sorted by summed votes (the first ``keep``).

        Hypotheses in order of votes join the first cluster (in order of creation) whose first
        pose is close (one compiled loop, :func:`agents.skills.ppf_kernels.greedy_clusters`).
        Only the clusters returned get a mean pose."""
        order = np.argsort(-votes, kind="stable")
        poses, votes = poses[order], votes[order]
        t = np.ascontiguousarray(poses[:, :3, 3])
        label, n_heads = greedy_clusters(
            t, np.ascontiguousarray(poses[:, :3, :3].reshape(len(poses), 9)),
            (self.cluster_translation * self.diameter) ** 2,
            1 + 2 * np.cos(self.cluster_rotation))
        sums = np.bincount(label, weights=votes, minlength=n_heads)
        top = np.argsort(-sums, kind="stable")[: n_heads if keep is None else keep]
        # the returned clusters' vote-weighted mean poses, all at once: the mean translation,
        # and the mean rotation as the top eigenvector of sum w q q^T (Markley et al. 2007;
        # q q^T does not depend on the sign of q, so no hemisphere alignment is needed)
        rank = np.full(n_heads, -1, dtype=np.int64)
        rank[top] = np.arange(len(top))
        sel = np.flatnonzero(rank[label] >= 0)
        ri, w = rank[label[sel]], votes[sel]
        k = len(top)
        q = Rotation.from_matrix(poses[sel, :3, :3]).as_quat()
        wq = w[:, None, None] * (q[:, :, None] * q[:, None, :])
        M = np.stack([np.bincount(ri, weights=wq[:, i, j], minlength=k)
                      for i in range(4) for j in range(4)], axis=1).reshape(k, 4, 4)
        W = np.bincount(ri, weights=w, minlength=k)
        tt = np.stack([np.bincount(ri, weights=w * t[sel, c], minlength=k)
                       for c in range(3)], axis=1) / W[:, None]
        T = np.tile(np.eye(4), (k, 1, 1))
        T[:, :3, :3] = Rotation.from_quat(np.linalg.eigh(M)[1][:, :, -1]).as_matrix()
        T[:, :3, 3] = tt
        return [(T[c], float(W[c])) for c in range(k)]

    def _thin(self, iterations: int) -> int:
        """Leading ICP iterations on every second model point (``icp_thin`` of them)."""
        return int(self.icp_thin * iterations)

    def _flips(self) -> list[np.ndarray]:
        """180-degree turns about the model's principal axes through its centroid."""
        m = self._m
        out = []
        for k in range(3):
            a = m.axes[:, k]
            R = 2 * np.outer(a, a) - np.eye(3)
            F = np.eye(4)
            F[:3, :3] = R
            F[:3, 3] = m.centroid - R @ m.centroid
            out.append(F)
        return out

    def _icp(self, T: np.ndarray, model: np.ndarray, model_normals: np.ndarray,
             sd: np.ndarray, sdn: np.ndarray, tree: cKDTree | GridIndex, view: np.ndarray,
             iterations: int, rays: tuple | None = None, thin: int = 0,
             tolerance: float | None = None) -> np.ndarray:
        """Trimmed point-to-plane ICP of the model points that face ``view`` onto the scene;
        correspondences need compatible normals (within 60 degrees). ``T`` is one pose
        ``(4, 4)`` or a batch ``(V, 4, 4)``; a batch is refined together (one neighbour query and
        one batched 6x6 solve per iteration for all poses), each pose exactly as it would be
        alone: it stops moving once it has fewer than 6 correspondences or a negligible step.

        ``thin``: the first ``thin`` iterations use every second model point (coarse to
        fine). ``tolerance`` (default ``icp_tolerance``): a pose also stops once its step moves
        no model point by more than ``tolerance * diameter`` (bounded by ``|rotation| *
        diameter + |translation|``); 0 keeps only the negligible-step rule."""
        if tolerance is None:
            tolerance = self.icp_tolerance
        single = T.ndim == 2
        T = np.array(T, dtype=float).reshape(-1, 4, 4)
        nv, nm = len(T), len(model)
        radius = 0.1 * self.diameter
        floor = 1.5 * self.verify_distance * self.diameter
        active = np.ones(nv, dtype=bool)
        eye6 = np.eye(6)
        for it in range(iterations):
            av = np.flatnonzero(active)
            if len(av) == 0:
                break
            Ta = T[av]
            Rt = Ta[:, :3, :3].transpose(0, 2, 1)
            mp, mpn = (model[::2], model_normals[::2]) if it < thin else (model, model_normals)
            p = mp @ Rt + Ta[:, None, :3, 3]
            pn = mpn @ Rt
            facing = ((view - p) * pn).sum(axis=2) > 0
            vid = np.nonzero(facing)[0]
            src, nsrc = p[facing], pn[facing]
            d, idx = tree.query(src, distance_upper_bound=radius, workers=self.workers)
            ok = np.isfinite(d)
            vid, src, nsrc, idx = vid[ok], src[ok], nsrc[ok], idx[ok]
            if rays is not None and self.occlusion_icp:
                # drop model points hidden behind other scene surface: the scene point on
                # their ray lies in front by more than the correspondence radius (else an
                # occluder resting on the part pulls the pose towards itself); only points
                # with a correspondence need the test
                v = src - view
                r = np.sqrt(np.einsum("ij,ij->i", v, v))
                _, hid = _ray_classes(rays, v, r, max(radius, floor), self.workers,
                                      behind_too=False)
                vid, src, nsrc, idx = vid[~hid], src[~hid], nsrc[~hid], idx[~hid]
            dst, nrm = sd[idx], sdn[idx]
            agree = np.einsum("ij,ij->i", nsrc, nrm) > 0.5
            vid, src, dst, nrm = vid[agree], src[agree], dst[agree], nrm[agree]
            cnt = np.bincount(vid, minlength=len(av))
            enough = cnt >= 6
            active[av[~enough]] = False
            if not enough.any():
                break
            # linearise about the centroid: rotations a surface does not fix (about a sphere's
            # centre, a cone's axis) are then a pure null space, which the damping zeroes
            # per-pose sums as segment sums (vid is sorted): one reduceat instead of a bincount
            # per column, adding in the same order
            seg = np.flatnonzero(np.r_[True, vid[1:] != vid[:-1]])
            pres = vid[seg]
            c = np.zeros((len(av), 3))
            c[pres] = np.add.reduceat(src, seg, axis=0)
            c /= np.maximum(cnt, 1)[:, None]
            A = np.hstack([np.cross(src - c[vid], nrm), nrm])
            b = np.einsum("ij,ij->i", dst - src, nrm)
            W = np.empty((len(A), 42))
            W[:, :36] = (A[:, :, None] * A[:, None, :]).reshape(len(A), 36)
            W[:, 36:] = A * b[:, None]
            S = np.zeros((len(av), 42))
            S[pres] = np.add.reduceat(W, seg, axis=0)
            H = S[:, :36].reshape(-1, 6, 6)
            g = S[:, 36:]
            sel = np.flatnonzero(enough)
            Hs = H[sel] + (1e-6 * np.trace(H[sel], axis1=1, axis2=2) / 6)[:, None, None] * eye6
            try:
                x = np.linalg.solve(Hs, g[sel][:, :, None])[:, :, 0]
            except np.linalg.LinAlgError:
                x = np.zeros((len(sel), 6))
                for k, s in enumerate(sel):
                    try:
                        x[k] = np.linalg.solve(Hs[k], g[s])
                    except np.linalg.LinAlgError:
                        active[av[s]] = False
            D = np.tile(np.eye(4), (len(sel), 1, 1))
            D[:, :3, :3] = Rotation.from_rotvec(x[:, :3]).as_matrix()
            cs = c[sel]
            D[:, :3, 3] = x[:, 3:] + cs - np.einsum("vij,vj->vi", D[:, :3, :3], cs)
            upd = active[av[sel]]
            tgt = av[sel][upd]
            T[tgt] = np.einsum("vij,vjk->vik", D[upd], T[tgt])
            radius = max(radius * 0.6, floor)
            stop = np.linalg.norm(x, axis=1) < 1e-7
            if tolerance > 0:
                # converged: no model point moves by more than the tolerance
                stop |= (np.linalg.norm(x[:, :3], axis=1)
                         + np.linalg.norm(x[:, 3:], axis=1) / self.diameter) < tolerance
            active[av[sel][stop]] = False
        return T[0] if single else T

    def _quick_scores(self, T: np.ndarray, sd: np.ndarray, sdn: np.ndarray,
                      tree: cKDTree | GridIndex,
                      view: np.ndarray, rays: tuple) -> np.ndarray:
        """Cheap verification of a batch of poses ``(K, 4, 4)`` on the voting model, as one
        neighbour query and one ray query for all of them: ``(supported - unexplained_weight *
        unexplained - violations) / model points`` with the terms of :meth:`_verify` and
        twice its distance tolerance (the poses are unrefined cluster means)."""
        m = self._m
        tol = 2 * self.verify_distance * self.diameter
        if len(T) == 0:
            return np.zeros(0)
        Rt = T[:, :3, :3].transpose(0, 2, 1)
        k = self.prescreen_step
        p = m.points[::k] @ Rt + T[:, None, :3, 3]
        n = m.normals[::k] @ Rt
        facing = np.einsum("kij,kij->ki", n, view - p) > 0
        pid = np.nonzero(facing)[0]
        p, n = p[facing], n[facing]
        d, idx = tree.query(p, distance_upper_bound=tol, workers=self.workers)
        ok = np.isfinite(d)
        support = np.zeros(len(p), dtype=bool)
        support[ok] = np.einsum("ij,ij->i", n[ok], sdn[idx[ok]]) > np.cos(np.deg2rad(30))
        behind, front = self._ray_test(p, ~support, view, rays, 2 * tol)
        w = (support.astype(float) - self.unexplained_weight * (~support & ~front)
             - (behind & ~support))
        return np.bincount(pid, weights=w, minlength=len(T)) / len(m.points[::k])

    def _ray_test(self, p: np.ndarray, need: np.ndarray, view: np.ndarray,
                  rays: tuple, tol: float
                  ) -> tuple[np.ndarray, np.ndarray]:
        """For the points ``p[need]``: is the scene point seen along (nearly) the same ray
        from ``view`` more than ``tol`` behind them, or more than ``tol`` in front? Two boolean
        arrays over all of ``p`` (False where not ``need``: a supported point needs neither)."""
        behind = np.zeros(len(p), dtype=bool)
        front = np.zeros(len(p), dtype=bool)
        ix = np.flatnonzero(need)
        v = p[ix] - view
        r = np.sqrt(np.einsum("ij,ij->i", v, v))
        behind[ix], front[ix] = _ray_classes(rays, v, r, tol, self.workers)
        return behind, front

    def _segments(self, sd: np.ndarray, sdn: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Smooth surface segments of the scene cloud: connected components of the graph
        joining points within 1.6 sub-sampling steps whose normals agree within 20 degrees.
        Returned as ``(label per point, thinned member indices flat, their start and length
        per segment, the thinning stride per segment)``."""
        lab = smooth_segments(sd, sdn, 0.8 * self.sampling_step * self.diameter,
                              np.cos(np.deg2rad(20)))
        order = np.argsort(lab, kind="stable")
        size = np.bincount(lab)
        starts = np.r_[0, np.cumsum(size)]
        # each segment's members thinned to about 400 points (a large one, the floor, would
        # otherwise dominate the test); the thinned members stored flat, with start and length
        stride = np.maximum(1, size // 400)
        parts = [order[starts[g]:starts[g + 1]:stride[g]] for g in range(len(size))]
        length = np.array([len(x) for x in parts], dtype=np.int64)
        start = np.r_[0, np.cumsum(length)[:-1]].astype(np.int64)
        return lab, np.concatenate(parts), start, length, stride

    def _verify(self, T: np.ndarray, sd: np.ndarray, sdn: np.ndarray,
                tree: cKDTree | GridIndex,
                view: np.ndarray, rays: tuple,
                coarse: bool = False) -> float | np.ndarray:
        """Occlusion-aware score of pose ``T``, per model point (see the module docstring).

        A model point that faces the viewpoint is *supported* when a scene point lies within
        ``verify_distance * diameter`` with a normal within 30 degrees; *occluded* when the
        scene point seen along (nearly) the same ray lies nearer than that tolerance in front
        of it (it counts neither way); *unexplained* otherwise, and it *violates* when that
        scene point lies behind it (the camera saw through the place where the model would
        be). Two tests catch a model laid over a larger part's faces, which support alone
        prefers: *edge* probes (points in the tangent plane just past a supported point's
        crease or rim, see ``_edge_probes``) that find the scene surface going on with the
        same normal, and *segment overrun*: scene points of the smooth surface segments the
        pose rests on (with at least 5 supported points) that lie farther than 2 tolerances
        from the posed model. The score is ``(supported - unexplained_weight * unexplained
        - violations - edge_weight * edge hits - segment_weight * overrun) / model points``.
        ``coarse`` scores the voting cloud instead of the dense one (the screening pass).

        ``T`` is one pose ``(4, 4)`` (a float is returned) or a batch ``(K, 4, 4)`` (an array):
        a batch is scored in one neighbour query per term, each pose exactly as alone.
        """
        single = T.ndim == 2
        T = np.asarray(T, float).reshape(-1, 4, 4)
        K = len(T)
        m = self._m
        tol = self.verify_distance * self.diameter
        mp, mn = (m.points, m.normals) if coarse else (m.dense, m.dense_normals)
        probes, host = m.probes[0] if coarse else m.probes[1]
        R, t = T[:, :3, :3], T[:, :3, 3]
        P = mp @ R.transpose(0, 2, 1) + t[:, None]
        N = mn @ R.transpose(0, 2, 1)
        kid, fi = np.nonzero(np.einsum("kij,kij->ki", N, view - P) > 0)   # sorted by pose
        p, n = P[kid, fi], N[kid, fi]
        d, idx = tree.query(p, distance_upper_bound=tol, workers=self.workers)
        ok = np.isfinite(d)
        support = np.zeros(len(p), dtype=bool)
        support[ok] = np.einsum("ij,ij->i", n[ok], sdn[idx[ok]]) > np.cos(np.deg2rad(30))
        behind, front = self._ray_test(p, ~support, view, rays, 2 * tol)

        def per_pose(x: np.ndarray, where: np.ndarray = kid) -> np.ndarray:
            return np.bincount(where, weights=x.astype(float), minlength=K)

        score = (per_pose(support) - self.unexplained_weight * per_pose(~support & ~front)
                 - per_pose(behind & ~support))
        if self.edge_weight > 0 and len(probes):
            sup_m = np.zeros((K, len(mp)), dtype=bool)
            sup_m[kid[support], fi[support]] = True
            kk, jj = np.nonzero(sup_m[:, host])        # probes whose host point is supported
            if len(kk):
                q = np.einsum("ij,ikj->ik", probes[jj], R[kk]) + t[kk]
                hn = np.einsum("ij,ikj->ik", mn[host[jj]], R[kk])
                dq, iq = tree.query(q, distance_upper_bound=tol, workers=self.workers)
                okq = np.isfinite(dq)
                hits = np.einsum("ij,ij->i", hn[okq], sdn[iq[okq]]) > np.cos(np.deg2rad(25))
                score -= self.edge_weight * per_pose(hits, kk[okq])
        if self.segment_weight > 0 and self._segment_cache is not None and support.any():
            lab, flat, start, length, stride = self._segment_cache
            ns = len(start)
            code, cnt = np.unique(kid[support] * ns + lab[idx[support]], return_counts=True)
            code = code[cnt >= 5]                      # (pose, segment) it rests on
            pk, pg = code // ns, code % ns
            L = length[pg]
            offs = np.arange(int(L.sum())) - np.repeat(np.cumsum(L) - L, L)
            pts = flat[np.repeat(start[pg], L) + offs]
            pose = np.repeat(pk, L)
            q = np.einsum("ij,ijk->ik", sd[pts] - t[pose], R[pose])
            dq, _ = m.dense_tree.query(q, distance_upper_bound=2 * tol,
                                       workers=self.workers)
            score -= self.segment_weight * per_pose(np.repeat(stride[pg], L)
                                                    * ~np.isfinite(dq), pose)
        score = score / len(mp)
        return float(score[0]) if single else score

    def _close(self, A: np.ndarray, B: np.ndarray) -> bool:
        dt = np.linalg.norm(A[:3, 3] - B[:3, 3])
        c = (np.trace(A[:3, :3].T @ B[:3, :3]) - 1) / 2
        return bool(dt < self.cluster_translation * self.diameter
                    and np.arccos(np.clip(c, -1, 1)) < self.cluster_rotation)
