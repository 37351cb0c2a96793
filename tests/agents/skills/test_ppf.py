"""Point pair features, voting, clustering, refinement and verification (seed 001 §4.2-4.5)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from agents.skills.bin_scene import add_error, adds_error, make_shape, synthetic_bin_scene
from agents.skills.pointcloud import (
    deproject,
    estimate_normals,
    remove_statistical_outliers,
    sample_mesh_poisson_disk,
    voxel_downsample,
)
from agents.skills.ppf import PPFMatcher, pair_alpha, ppf_feature


def _model(name, n=1500):
    mesh = make_shape(name)
    p, nrm = sample_mesh_poisson_disk(mesh.vertices, mesh.faces, n, np.random.default_rng(0))
    return mesh, p, nrm


def _pose(rng):
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=rng.integers(2 ** 31)).as_matrix()
    T[:3, 3] = rng.uniform(-0.05, 0.05, 3) + [0, 0, 0.5]
    return T


def test_feature_matches_a_hand_worked_pair():
    # d = (1, 1, 0): |d| = sqrt 2; n1 = z is perpendicular to d; n2 = y is at 45 deg to d
    F = ppf_feature(np.zeros(3), np.array([0, 0, 1.0]), np.array([1.0, 1, 0]),
                    np.array([0, 1.0, 0]))
    np.testing.assert_allclose(F, [np.sqrt(2), np.pi / 2, np.pi / 4, np.pi / 2])
    # parallel normals along d: all angles zero
    F = ppf_feature(np.zeros(3), np.array([1.0, 0, 0]), np.array([2.0, 0, 0]),
                    np.array([1.0, 0, 0]))
    np.testing.assert_allclose(F, [2, 0, 0, 0], atol=1e-12)


def test_feature_is_invariant_under_rigid_motion():
    rng = np.random.default_rng(1)
    p = rng.normal(size=(50, 2, 3))
    n = rng.normal(size=(50, 2, 3))
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    R = Rotation.random(random_state=3).as_matrix()
    F0 = ppf_feature(p[:, 0], n[:, 0], p[:, 1], n[:, 1])
    F1 = ppf_feature(p[:, 0] @ R.T + 1, n[:, 0] @ R.T, p[:, 1] @ R.T + 1, n[:, 1] @ R.T)
    np.testing.assert_allclose(F0, F1, atol=1e-9)


def test_alpha_is_the_angle_about_the_normal_axis():
    # reference at the origin, normal +x: the point (0, 0, 1) must turn by -90 deg to y > 0
    a = pair_alpha(np.zeros((1, 3)), np.array([[1.0, 0, 0]]), np.array([[0, 0, 1.0]]))
    assert a[0] == pytest.approx(-np.pi / 2)
    # alpha_m - alpha_s is the rotation about the aligned normal between two copies of a pair
    rng = np.random.default_rng(2)
    pr, nr, pi = rng.normal(size=3), np.array([0, 0, 1.0]), rng.normal(size=3)
    theta = 0.7
    c, s = np.cos(theta), np.sin(theta)
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])     # rotation about the normal
    am = pair_alpha(pr[None], nr[None], pi[None])[0]
    as_ = pair_alpha(pr[None], nr[None], (pr + Rz @ (pi - pr))[None])[0]
    assert np.angle(np.exp(1j * (am - as_))) == pytest.approx(theta)


def test_hash_table_holds_exactly_the_pairs_with_each_discretised_feature():
    rng = np.random.default_rng(4)
    p = rng.uniform(-0.05, 0.05, (12, 3))
    n = rng.normal(size=(12, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    m = PPFMatcher(0.01, 0.1, 12, spread=0.0, bucket_cap=None).fit(p, n)
    ps, ns = m._m.points, m._m.normals
    assert len(ps) == 12
    dd, da = 0.1 * m.diameter, 2 * np.pi / 12
    for i in range(12):
        for j in range(12):
            if i == j:
                continue
            f = ppf_feature(ps[i], ns[i], ps[j], ns[j])
            q = (int(f[0] // dd), int(f[1] // da), int(f[2] // da), int(f[3] // da))
            key = ((q[0] * 12 + q[1]) * 12 + q[2]) * 12 + q[3]
            lo, hi = np.searchsorted(m._m.keys, [key, key + 1])
            assert i in m._m.ref[lo:hi].tolist()
    assert len(m._m.keys) == 12 * 11


def test_model_found_in_itself_after_a_known_rigid_motion():
    mesh, p, n = _model("lbracket", 1200)
    rng = np.random.default_rng(5)
    T = _pose(rng)
    matcher = PPFMatcher(0.05, 0.05, 30, scene_ref_step=3).fit(p, n)
    res = matcher.match(p @ T[:3, :3].T + T[:3, 3], n @ T[:3, :3].T, top_k=3,
                        viewpoint=T[:3, 3] + [0, 0, -0.5])
    assert 1 <= len(res) <= 3
    assert all(res[k][1] >= res[k + 1][1] for k in range(len(res) - 1))
    assert add_error(res[0][0], T, p) < 0.02 * mesh.diameter


def _scene_cloud(sc):
    pts = deproject(sc.depth, sc.K)
    world = pts @ sc.cam_to_world[:3, :3].T + sc.cam_to_world[:3, 3]
    pts = voxel_downsample(pts[world[:, 2] > 0.004], 0.002)   # drop the bin floor
    pts, _ = remove_statistical_outliers(pts, 12, 2.0)
    return pts, estimate_normals(pts, 12)


@pytest.mark.parametrize("target, seed", [("lbracket", 11), ("cone", 3)])
def test_pose_recovered_in_a_noisy_cluttered_bin(target, seed):
    rng = np.random.default_rng(seed)
    sc = synthetic_bin_scene([target, "cube", "sphere", "star"], rng)
    assert sc.visibility[0] > 0.8      # the scene draw leaves the target in view
    pts, nrm = _scene_cloud(sc)
    mesh, p, n = _model(target)
    res = PPFMatcher(0.05, 0.05, 30).fit(p, n).match(pts, nrm, top_k=5)
    assert res
    err = adds_error(res[0][0], sc.poses_cam[0], p)
    assert err < 0.1 * mesh.diameter


def _loop_votes(m, ss, ssn):
    """Eq. (6) by a direct loop: for each reference point, every scene point within the
    pairing radius looks up the model pairs of its float64 feature key and votes for
    ``(m_r, floor((alpha_m - alpha_s + pi) / d_angle) mod n_angle)``; the peak, its cell, and
    whether any feature or vote lay within rounding of a bin edge (``clean`` if none: there
    the float32 features and the 2^-16-bin fixed-point alpha codes cannot differ)."""
    na, da = m.angle_bins, 2 * np.pi / m.angle_bins
    radius = min(m.diameter, (m._m.max_dist_bin + 1) * m.distance_step * m.diameter)

    def edge(x, tol):                 # near a bin edge other than 0 (no value lies below 0)
        return abs(x - np.round(x)) < tol and x > tol

    out = []
    for r in range(0, len(ss), m.scene_ref_step):
        acc = np.zeros((len(m._m.points), na), dtype=np.int64)
        near = np.linalg.norm(ss - ss[r], axis=1) <= radius
        near[r] = False
        clean = True
        for j in np.flatnonzero(near):
            f = ppf_feature(ss[r], ssn[r], ss[j], ssn[j])
            x = np.r_[f[0] / (m.distance_step * m.diameter), f[1:] / da]
            clean &= not any(edge(v, 1e-5) for v in x)
            q = [int(v) for v in np.floor(x)]
            key = ((q[0] * na + q[1]) * na + q[2]) * na + q[3]
            lo, hi = np.searchsorted(m._m.keys, [key, key + 1])
            a_s = pair_alpha(ss[r][None], ssn[r][None], ss[j][None])[0]
            for e in range(lo, hi):
                v = (m._m.alpha[e] - a_s + np.pi) / da
                clean &= abs(v - np.round(v)) >= 4e-5
                acc[m._m.ref[e], int(np.floor(v)) % na] += 1
        k = int(acc.argmax())
        out.append((r, int(acc.max()), k // na, k % na, clean))
    return out


def test_votes_are_the_peaks_of_a_direct_loop_over_the_pairs():
    """The compiled voting loop (keys from float32 features by table, alpha bins as
    fixed-point codes, a grid for the pairs) gives each reference point the accumulator peak
    of a plain float64 loop, and the pose of that peak's cell."""
    from agents.skills.ppf import _align_to_x, _rot_x

    rng = np.random.default_rng(8)
    _, p, n = _model("lbracket", 800)
    m = PPFMatcher(0.08, 0.05, 30, scene_ref_step=9).fit(p, n)
    T = _pose(rng)
    clutter = rng.uniform(-0.04, 0.04, (150, 3)) + T[:3, 3]
    cn = rng.normal(size=(150, 3))
    scene = np.vstack([p @ T[:3, :3].T + T[:3, 3], clutter])
    normals = np.vstack([n @ T[:3, :3].T, cn / np.linalg.norm(cn, axis=1, keepdims=True)])
    ss, ssn, _ = voxel_downsample(scene, m.sampling_step * m.diameter, normals=normals)
    ssn = ssn / np.linalg.norm(ssn, axis=1, keepdims=True)
    poses, votes = m._vote(ss, ssn)
    loop = [x for x in _loop_votes(m, ss, ssn) if x[1] > 0]
    assert len(loop) == len(votes) > 20
    clean = np.array([c for *_, c in loop])
    assert clean.sum() >= 15
    # at a bin edge one vote may land in the neighbouring bin; elsewhere the peaks are equal
    np.testing.assert_array_equal(votes[clean], [v for _, v, _, _, c in loop if c])
    assert np.all(np.abs(votes - [v for _, v, _, _, _ in loop]) <= 2)
    for P, (r, _, mr, b, c) in zip(poses, loop):
        if not c:
            continue
        # the pose takes the peak's model point onto the reference point, its normal onto
        # the reference normal, turned about it by the peak's alpha bin centre
        np.testing.assert_allclose(P[:3, :3] @ m._m.points[mr] + P[:3, 3], ss[r], atol=1e-12)
        Rs, Rm = _align_to_x(ssn[r][None])[0], _align_to_x(m._m.normals[mr][None])[0]
        alpha = (b + 0.5) * 2 * np.pi / m.angle_bins - np.pi
        np.testing.assert_allclose(Rs @ P[:3, :3] @ Rm.T, _rot_x(np.array([alpha]))[0],
                                   atol=1e-9)


def test_the_voting_grid_finds_every_pair_a_kd_tree_finds():
    from scipy.spatial import cKDTree

    from agents.skills.ppf_kernels import cell_grid

    rng = np.random.default_rng(9)
    pts = rng.uniform(-1, 1, (400, 3)) * [1.0, 0.3, 2.0]
    order, keys, lo, dims = cell_grid(pts, 0.25)
    assert np.all(np.diff(keys) >= 0)
    cell = np.floor((pts[order] - lo) / 0.25).astype(int)
    np.testing.assert_array_equal((cell[:, 0] * dims[1] + cell[:, 1]) * dims[2] + cell[:, 2],
                                  keys)
    # every pair within one edge lies in neighbouring cells (the kernel's 27-cell search)
    pairs = cKDTree(pts).query_pairs(0.25, output_type="ndarray")
    inv = np.argsort(order)
    c = np.floor((pts - lo) / 0.25).astype(int)
    assert len(pairs) > 100
    assert np.all(np.abs(c[pairs[:, 0]] - c[pairs[:, 1]]) <= 1)
    assert np.array_equal(np.sort(inv), np.arange(len(pts)))


def test_threads_change_nothing():
    """KD-tree queries spread over threads (``workers``) give the same poses and scores."""
    rng = np.random.default_rng(1)
    sc = synthetic_bin_scene(["lbracket", "cube", "block", "star"], rng)
    pts, nrm = _scene_cloud(sc)
    _, p, n = _model("lbracket")
    one = PPFMatcher(workers=1).fit(p, n).match(pts, nrm, top_k=3)
    every = PPFMatcher(workers=-1).fit(p, n).match(pts, nrm, top_k=3)
    assert len(one) == len(every) > 0
    for (A, a), (B, b) in zip(one, every):
        np.testing.assert_array_equal(A, B)
        assert a == b


def test_verification_tells_a_near_symmetric_part_from_its_180_degree_flip():
    mesh, p, n = _model("chamfered")
    rng = np.random.default_rng(8)
    T = _pose(rng)
    matcher = PPFMatcher(0.05, 0.05, 30).fit(p, n)
    # the camera sees the whole model from the origin: keep only points facing it
    sp, sn = p @ T[:3, :3].T + T[:3, 3], n @ T[:3, :3].T
    vis = np.einsum("ij,ij->i", sn, -sp) > 0
    res = matcher.match(sp[vis], sn[vis], top_k=2)
    assert add_error(res[0][0], T, p) < 0.05 * mesh.diameter
    # a flipped hypothesis scores below the true one
    from scipy.spatial import cKDTree

    flip = T @ matcher._flips()[0]
    sd, sdn, _ = voxel_downsample(sp[vis], matcher.sampling_step * matcher.diameter / 2,
                                  normals=sn[vis])
    tree = cKDTree(sd)
    r = np.linalg.norm(sd, axis=1)
    rays = (cKDTree(sd / r[:, None]), r, 0.01)
    assert matcher._verify(T, sd, sdn, tree, np.zeros(3), rays) > \
        matcher._verify(flip, sd, sdn, tree, np.zeros(3), rays)
    # a batch is scored as its poses one at a time, with the segment term on
    matcher._segment_cache = matcher._segments(sd, sdn)
    nudge = T.copy()
    nudge[:3, 3] += 0.004
    batch = np.stack([T, flip, nudge, T @ matcher._flips()[1]])
    for coarse in (False, True):
        together = matcher._verify(batch, sd, sdn, tree, np.zeros(3), rays, coarse=coarse)
        alone = [matcher._verify(V, sd, sdn, tree, np.zeros(3), rays, coarse=coarse)
                 for V in batch]
        assert together == pytest.approx(alone, abs=1e-12)
        assert len(set(np.round(together, 9))) == len(batch)   # the poses score differently


def test_cluster_means_match_a_direct_quaternion_average():
    """The batched cluster means against a per-cluster loop: hemisphere-aligned quaternions,
    the top eigenvector of their weighted scatter, the weighted mean translation."""
    _, p, n = _model("cube", 300)
    m = PPFMatcher().fit(p, n)
    rng = np.random.default_rng(3)
    centres = [_pose(rng) for _ in range(3)]
    poses, votes = [], []
    for C in centres:
        for _ in range(6):
            T = C.copy()
            T[:3, :3] = Rotation.from_rotvec(rng.normal(0, 0.05, 3)).as_matrix() @ C[:3, :3]
            T[:3, 3] += rng.normal(0, 0.001, 3)
            poses.append(T)
            votes.append(rng.uniform(1, 10))
    poses, votes = np.array(poses), np.array(votes)
    out = m._cluster(poses, votes)
    assert len(out) == 3
    for T, w in out:
        near = [i for i in range(len(poses)) if np.linalg.norm(poses[i, :3, 3] - T[:3, 3]) < 0.01]
        assert w == pytest.approx(votes[near].sum())
        q = Rotation.from_matrix(poses[near, :3, :3]).as_quat()
        q[q @ q[0] < 0] *= -1
        M = sum(votes[i] * np.outer(qi, qi) for i, qi in zip(near, q))
        ref = Rotation.from_quat(np.linalg.eigh(M)[1][:, -1]).as_matrix()
        t = (votes[near, None] * poses[near, :3, 3]).sum(0) / votes[near].sum()
        np.testing.assert_allclose(T[:3, :3], ref, atol=1e-12)
        np.testing.assert_allclose(T[:3, 3], t, atol=1e-12)


# the settings of the matcher before the occlusion-aware verification and the screening pass
_PLAIN_VERIFY = dict(n_screen=0, unexplained_weight=0.0, edge_weight=0.0, segment_weight=0.0)


def test_a_half_hidden_part_is_found_that_plain_support_lays_over_a_block():
    """An L-bracket 52 % visible beside a block and two cubes: plain support (fraction of the
    model near scene points, occlusions excused) prefers an L laid into the fully visible block
    and cubes, whose cluster also out-votes the L's; the screening pass and the edge, segment
    and unexplained terms of the verification find the L."""
    rng = np.random.default_rng(16)
    sc = synthetic_bin_scene(["lbracket", "block", "cube", "cube"], rng)
    assert 0.4 < sc.visibility[0] < 0.6
    pts = deproject(sc.depth, sc.K)
    world = pts @ sc.cam_to_world[:3, :3].T + sc.cam_to_world[:3, 3]
    pts = voxel_downsample(pts[world[:, 2] > 0.004], 0.002)
    pts, _ = remove_statistical_outliers(pts, 16, 2.0)
    nrm = estimate_normals(pts, 16)
    mesh, p, n = _model("lbracket")
    errs = []
    for kw in (_PLAIN_VERIFY, {}):
        res = PPFMatcher(0.05, 0.05, 30, **kw).fit(p, n).match(pts, nrm, top_k=1)
        errs.append(add_error(res[0][0], sc.poses_cam[0], p) / mesh.diameter)
    assert errs[0] > 0.5            # the plain verification lays the L elsewhere
    assert errs[1] < 0.1            # the new one finds it


def _bin_cloud(sc):
    pts = deproject(sc.depth, sc.K)
    world = pts @ sc.cam_to_world[:3, :3].T + sc.cam_to_world[:3, 3]
    pts = voxel_downsample(pts[world[:, 2] > 0.004], 0.002)
    pts, _ = remove_statistical_outliers(pts, 16, 2.0)
    return pts, estimate_normals(pts, 16)


def test_icp_started_at_the_truth_stays_there_under_an_occluder():
    """An L-bracket 56 % visible under other parts: the plain ICP pairs the L's hidden points
    with the occluders' surfaces and drifts a quarter diameter off the truth; with the
    occlusion test (model points behind other scene surface along their ray get no
    correspondence) it stays within 1 % of the diameter."""
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(1)
    sc = synthetic_bin_scene(["lbracket", "block", "cube", "star", "cone"], rng)
    assert 0.5 < sc.visibility[0] < 0.6
    pts, nrm = _bin_cloud(sc)
    mesh, p, n = _model("lbracket")
    gt = sc.poses_cam[0]
    errs = []
    for occ in (False, True):
        m = PPFMatcher(0.05, 0.05, 30, occlusion_icp=occ).fit(p, n)
        sd, sdn, _ = voxel_downsample(pts, m.sampling_step * m.diameter / 2, normals=nrm)
        r = np.linalg.norm(sd, axis=1)
        rays = (cKDTree(sd / r[:, None]), r,
                0.75 * m.sampling_step * m.diameter / float(np.median(r)))
        T = m._icp(gt.copy(), m._m.dense, m._m.dense_normals, sd, sdn, cKDTree(sd),
                   np.zeros(3), 12, rays)
        errs.append(add_error(T, gt, p) / mesh.diameter)
    assert errs[0] > 0.15           # pulled onto the occluders
    assert errs[1] < 0.02


def test_a_low_voted_partly_hidden_part_is_found_by_the_pre_screen():
    """An L-bracket 48 % visible among four other parts: the matcher as it was (24 clusters
    screened, plain ICP) misses it, and so does either change alone; the pre-screen (a cheap
    batched score of the clusters past the 32 best-voted, the best 32 of them screened too)
    with the occlusion-aware ICP finds it."""
    rng = np.random.default_rng(13)
    sc = synthetic_bin_scene(["lbracket", "block", "cube", "star", "cone"], rng)
    assert 0.4 < sc.visibility[0] < 0.6
    pts, nrm = _bin_cloud(sc)
    mesh, p, n = _model("lbracket")
    errs = []
    for kw in (dict(n_screen=24, n_extra=0, occlusion_icp=False), dict(n_extra=0),
               dict(occlusion_icp=False), {}):
        res = PPFMatcher(0.05, 0.05, 30, **kw).fit(p, n).match(pts, nrm, top_k=1)
        errs.append(add_error(res[0][0], sc.poses_cam[0], p) / mesh.diameter)
    assert min(errs[:3]) > 0.5
    assert errs[3] < 0.05


def test_edge_probes_lie_off_the_model_surface_next_to_rims():
    mesh, p, n = _model("cube")
    m = PPFMatcher(0.05, 0.05, 30).fit(p, n)
    tol = m.verify_distance * m.diameter
    for (q, host), cloud in zip(m._m.probes, (m._m.points, m._m.dense)):
        assert len(q) > 0
        d, _ = m._m.dense_tree.query(q)
        assert np.all(d > 2.5 * tol)
        # a cube's probes start near its edges: hosts lie within a probe radius of two faces
        h = cloud[host]
        near = (np.abs(np.abs(h) - 0.02) < m.probe_radius * m.diameter).sum(axis=1)
        assert np.all(near >= 2)
        # and no face centre hosts one
        assert not np.any((np.abs(h) < 0.005).sum(axis=1) >= 2)


def test_new_verification_weights_are_validated():
    with pytest.raises(ValueError, match="edge_weight"):
        PPFMatcher(edge_weight=-1)
    with pytest.raises(ValueError, match="probe_radius"):
        PPFMatcher(probe_radius=0)
    with pytest.raises(ValueError, match="n_prescreen"):
        PPFMatcher(n_extra=-1)
    for bad in (0, -2, 1.5):
        with pytest.raises(ValueError, match="workers"):
            PPFMatcher(workers=bad)


def test_too_few_points_for_a_feature_are_rejected():
    m = PPFMatcher()
    with pytest.raises(ValueError, match="at least 2"):
        m.fit(np.zeros((1, 3)), np.array([[0, 0, 1.0]]))
    _, p, n = _model("cube", 300)
    m.fit(p, n)
    with pytest.raises(ValueError, match="at least 2"):
        m.match(np.zeros((1, 3)), np.array([[0, 0, 1.0]]))
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        m.match(np.zeros((5, 2)), np.zeros((5, 2)))


def test_bad_parameters_and_order_of_calls():
    with pytest.raises(ValueError, match="sampling_step"):
        PPFMatcher(sampling_step=0)
    with pytest.raises(ValueError, match="angle_bins"):
        PPFMatcher(angle_bins=2)
    with pytest.raises(RuntimeError, match="fit"):
        PPFMatcher().match(np.zeros((5, 3)), np.ones((5, 3)))
    with pytest.raises(ValueError, match="coincide"):
        PPFMatcher().fit(np.zeros((4, 3)), np.ones((4, 3)))


def _two_layer_scene(rng):
    """A noisy wall 0.5 m from the camera with a nearer plate (0.42 m) over part of it: a
    depth edge, the case where the ray test's answer depends on which scene point it picks."""
    g = np.stack(np.meshgrid(np.linspace(-0.08, 0.08, 90), np.linspace(-0.06, 0.06, 70)),
                 -1).reshape(-1, 2)
    wall = np.c_[g, 0.5 + rng.normal(0, 0.002, len(g))]
    plate = g[(g[:, 0] > 0.0) & (g[:, 1] > -0.02)] * 0.84
    plate = np.c_[plate, 0.42 + rng.normal(0, 0.002, len(plate))]
    return np.r_[wall, plate]


def test_the_grid_answers_the_ray_test_exactly_as_the_kd_tree():
    """Over rays near, in front of, behind and beside a depth edge (and off the scene), the
    ray test on a grid of the scene's directions gives the KD-tree's answers."""
    from scipy.spatial import cKDTree

    from agents.skills.ppf import _ray_classes
    from agents.skills.ppf_kernels import GridIndex

    rng = np.random.default_rng(3)
    s = _two_layer_scene(rng)
    r = np.linalg.norm(s, axis=1)
    u = s / r[:, None]
    ang = 0.003
    d = u[rng.integers(0, len(u), 4000)] + rng.normal(0, 2 * ang, (4000, 3))
    d = np.r_[d, [[1.0, 0.0, 0.2], [0.0, 0.0, -1.0]]]          # off the scene, behind
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    rq = rng.uniform(0.35, 0.6, len(d))
    v = d * rq[:, None]
    for tol in (0.004, 0.01, 0.03):
        for both in (True, False):
            want = _ray_classes((cKDTree(u), r, ang), v, rq, tol, 1, behind_too=both)
            got = _ray_classes((GridIndex(u, ang), r, ang), v, rq, tol, 2, behind_too=both)
            np.testing.assert_array_equal(got[0], want[0])
            np.testing.assert_array_equal(got[1], want[1])
            assert want[1].any() and (both is False or want[0].any())


def test_grid_index_finds_the_kd_tree_nearest_neighbour_within_the_bound():
    from scipy.spatial import cKDTree

    from agents.skills.ppf_kernels import GridIndex

    rng = np.random.default_rng(4)
    pts = rng.uniform(0, 0.2, (5000, 3)) * [1.0, 1.0, 0.1]
    q = np.r_[pts[rng.integers(0, 5000, 20000)] + rng.normal(0, 0.004, (20000, 3)),
              [[5.0, 5.0, 5.0], [-1.0, 0.1, 0.0], [1e300, 0.0, 0.0]]]   # far off the grid
    grid = GridIndex(pts, 0.005)
    tree = cKDTree(pts)
    for bound in (0.001, 0.005, 0.012):       # within one cell, one cell, past two cells
        want_d, want_i = tree.query(q, distance_upper_bound=bound)
        got_d, got_i = grid.query(q, distance_upper_bound=bound, workers=2)
        np.testing.assert_array_equal(got_i, want_i)
        np.testing.assert_array_equal(got_d, want_d)
        assert np.isinf(got_d).any() and np.isfinite(got_d).any()
    # a query that is not finite has no neighbour
    d, i = grid.query(np.array([[np.nan, 0.1, 0.0], [0.1, np.inf, 0.0]]), 0.01)
    assert np.all(np.isinf(d)) and np.all(i == len(pts))
    with pytest.raises(ValueError, match="non-empty"):
        GridIndex(np.zeros((0, 3)), 0.01)
    with pytest.raises(ValueError, match="finite"):
        GridIndex(np.array([[0.0, 0.0, np.nan]]), 0.01)
    with pytest.raises(ValueError, match="edge must be > 0"):
        GridIndex(pts, 0.0)


def test_smooth_segments_are_the_connected_components_of_the_graph():
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    from agents.skills.ppf_kernels import smooth_segments

    rng = np.random.default_rng(5)
    pts = rng.uniform(0, 0.1, (3000, 3)) * [1.0, 1.0, 0.2]
    nrm = rng.normal([0, 0, 1], 0.3, (3000, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    pr = cKDTree(pts).query_pairs(0.004, output_type="ndarray")
    pr = pr[np.einsum("ij,ij->i", nrm[pr[:, 0]], nrm[pr[:, 1]]) > np.cos(np.deg2rad(20))]
    g = coo_matrix((np.ones(len(pr)), (pr[:, 0], pr[:, 1])), shape=(3000, 3000))
    n, want = connected_components(g, directed=False)
    got = smooth_segments(pts, nrm, 0.004, np.cos(np.deg2rad(20)))
    assert 10 < n < 2900
    np.testing.assert_array_equal(got, want)


def test_angle_bins_from_the_table_are_the_arctan2_bins():
    """Cosines spread over [-1, 1] and piled up next to every bin edge: the voting's angle bins
    (the table, and arctan2 where the table flags a cell near an edge) equal arctan2's, also
    with more than 255 angle bins (bins past an int8)."""
    for na in (30, 300):
        _check_angle_bins(na)


def _check_angle_bins(na):
    from agents.skills.ppf import _AngleBins
    from agents.skills.ppf_kernels import _angle_bin

    ia = np.float32(na / (2 * np.pi))
    rng = np.random.default_rng(0)
    edges = np.cos(np.arange(0, na // 2 + 1) / float(ia))
    c = np.r_[rng.uniform(-1, 1, 50_000),
              (edges[:, None] + rng.normal(0, 1e-5, (len(edges), 2000))).ravel(),
              [-1.0, 1.0, 0.0]]
    c = np.clip(c, -1, 1).astype(np.float32)
    want = (np.arctan2(np.sqrt(np.maximum(1 - c * c, 0.0)), c) * ia).astype(np.int64)
    lut = _AngleBins.get(na, ia)
    flagged = lut.table[np.clip((c * lut.scale + lut.offset).astype(np.int32), 0,
                                len(lut.table) - 1)] < 0
    assert 0 < flagged[:50_000].mean() < 0.01 * na / 30   # few spread-out ones are flagged
    assert flagged[50_000:].mean() > 0.5            # most of those piled at an edge are
    one = np.float32(1.0)
    got = [_angle_bin(x, x, one, False, lut.table, lut.scale, lut.offset, ia) for x in c]
    np.testing.assert_array_equal(got, want)


def _icp_case():
    """The camera-facing half of an L-bracket's dense cloud posed in front of the camera as the
    whole scene, and a start pose turned 4 degrees about the model origin and moved 5 % of
    the diameter off the truth."""
    from scipy.spatial import cKDTree

    mesh, p, n = _model("lbracket")
    m = PPFMatcher(0.05, 0.05, 30).fit(p, n)
    rng = np.random.default_rng(5)
    gt = _pose(rng)
    sd = m._m.dense @ gt[:3, :3].T + gt[:3, 3]
    sdn = m._m.dense_normals @ gt[:3, :3].T
    seen = np.einsum("ij,ij->i", sdn, -sd) > 0            # the side facing the camera
    sd, sdn = sd[seen], sdn[seen]
    D = np.eye(4)
    D[:3, :3] = Rotation.from_rotvec(np.deg2rad(4) * np.array([0.6, 0.8, 0.0])).as_matrix()
    D[:3, 3] = 0.05 * m.diameter * np.array([0.0, 0.6, 0.8])
    r = np.linalg.norm(sd, axis=1)
    rays = (cKDTree(sd / r[:, None]), r, 0.75 * m.sampling_step * m.diameter / np.median(r))
    return m, p, gt, gt @ D, sd, sdn, cKDTree(sd), rays


def test_an_early_stopped_icp_ends_within_its_tolerance_of_the_full_icp():
    m, p, gt, T0, sd, sdn, tree, rays = _icp_case()
    args = (m._m.dense, m._m.dense_normals, sd, sdn, tree, np.zeros(3))
    full = m._icp(T0.copy(), *args, 12, rays, tolerance=0.0)
    early = m._icp(T0.copy(), *args, 12, rays, tolerance=1e-3)
    assert add_error(full, gt, p) / m.diameter < 0.005
    assert not np.array_equal(early, full)          # it stopped before the full run ...
    assert add_error(early, full, p) / m.diameter < 0.005   # ... close to where that ends
    # a tolerance above the first step stops every pose after it: one iteration
    np.testing.assert_array_equal(m._icp(T0.copy(), *args, 12, rays, tolerance=0.5),
                                  m._icp(T0.copy(), *args, 1, rays, tolerance=0.0))
    # per pose in a batch: a pose that stops does not change the others
    batch = m._icp(np.stack([T0, gt]), *args, 12, rays, tolerance=1e-3)
    np.testing.assert_array_equal(batch[0], early)
    np.testing.assert_array_equal(batch[1], m._icp(gt.copy(), *args, 12, rays,
                                                   tolerance=1e-3))


def test_thinned_leading_icp_iterations_use_every_second_model_point():
    m, p, gt, T0, sd, sdn, tree, rays = _icp_case()
    mp, mn = m._m.dense, m._m.dense_normals
    rest = (sd, sdn, tree, np.zeros(3))
    np.testing.assert_array_equal(m._icp(T0.copy(), mp, mn, *rest, 3, rays, thin=3),
                                  m._icp(T0.copy(), mp[::2], mn[::2], *rest, 3, rays))
    full = m._icp(T0.copy(), mp, mn, *rest, 12, rays, tolerance=0.0)
    thin = m._icp(T0.copy(), mp, mn, *rest, 12, rays, thin=8, tolerance=0.0)
    assert not np.array_equal(thin, full)
    assert add_error(thin, full, p) / m.diameter < 0.005
    assert m._thin(3) == 2 and m._thin(5) == 3 and m._thin(12) == 8    # icp_thin = 0.67
    assert PPFMatcher(icp_thin=0)._thin(12) == 0


def test_the_thinned_pre_screen_still_ranks_the_true_pose_first():
    m, p, gt, T0, sd, sdn, tree, rays = _icp_case()
    rng = np.random.default_rng(7)
    far = []
    for _ in range(6):
        D = np.eye(4)
        D[:3, :3] = Rotation.random(random_state=rng.integers(2 ** 31)).as_matrix()
        D[:3, 3] = rng.uniform(-0.3, 0.3, 3) * m.diameter
        far.append(gt @ D)
    T = np.stack([gt] + far)
    q2 = m._quick_scores(T, sd, sdn, tree, np.zeros(3), rays)
    m1 = PPFMatcher(0.05, 0.05, 30, prescreen_step=1).fit(*_model("lbracket")[1:])
    q1 = m1._quick_scores(T, sd, sdn, tree, np.zeros(3), rays)
    assert not np.array_equal(q1, q2)
    assert np.argmax(q2) == 0 and np.argmax(q1) == 0
    assert abs(q2[0] - q1[0]) < 0.1                 # the true pose scores about the same
    assert q1[1:].max() < q1[0] - 0.5 and q2[1:].max() < q2[0] - 0.5


def test_icp_and_pre_screen_options_are_validated():
    with pytest.raises(ValueError, match="icp_tolerance"):
        PPFMatcher(icp_tolerance=-1e-3)
    with pytest.raises(ValueError, match="icp_thin"):
        PPFMatcher(icp_thin=1.0)
    with pytest.raises(ValueError, match="prescreen_step"):
        PPFMatcher(prescreen_step=0)
