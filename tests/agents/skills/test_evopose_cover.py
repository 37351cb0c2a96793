"""EvoPose's global stage: SO(3) cover, refinement, covered search (agents/skills/evopose_cover.py)."""

import numpy as np

from agents.skills.evopose import EvoPoseConfig, estimate_pose
from agents.skills.evopose_cover import distinct, so3_cover
from agents.skills.evopose_problem import chromosome_from_pose, make_intrinsics, rotation_matrices
from agents.skills.evopose_scenes import cube, rotation_error_deg, symmetry_rotations, synthesize_image


def test_cover_rotations_are_proper_and_leave_no_rotation_far_away():
    R = so3_cover(2000)
    np.testing.assert_allclose(np.einsum("nij,nkj->nik", R, R), np.broadcast_to(np.eye(3), R.shape), atol=1e-9)
    probe = rotation_matrices(np.random.default_rng(0).uniform(-np.pi, np.pi, (50, 3)))
    tr = np.einsum("pij,nij->pn", probe, R)
    worst = np.degrees(np.arccos(np.clip((tr.max(axis=1) - 1) / 2, -1, 1))).max()
    assert worst < 15.0


def test_distinct_keeps_rotations_apart():
    X = np.array([chromosome_from_pose(rotation_matrices([[0, 0, a]])[0], [0, 0, 5]) for a in (0, 0.1, 1.0)])
    assert distinct(X, np.array([1.0, 2.0, 3.0]), 3, min_deg=20).tolist() == [0, 2]


def test_covered_search_solves_the_softposit_cube_within_budget():
    K = make_intrinsics(1500.0)
    R = rotation_matrices([[0.4, -0.5, 0.3]])[0]
    t = np.array([0.5, -0.1, 7.0])
    sc = synthesize_image(cube(1.0), R, t, K, np.random.default_rng(0), image_size=None)
    cfg = EvoPoseConfig(cover_rotations=2000, visible_only=True, budget=10000)
    res = estimate_pose(cube(1.0).points, sc.image_points, K, seed=0, config=cfg)
    assert rotation_error_deg(res.rotation, R, symmetry_rotations(cube(1.0).points)) < 1.0
    assert res.evaluations <= 10000 + 200  # the global stage and the EA stay in the budget (+ polish)


def test_covered_search_with_mutual_ranking_solves_the_noisy_cube():
    # the scene of test_evopose.py's noisy cube, where the robust ranking ended 44 degrees off
    from agents.skills.evopose_problem import mutual_fitness

    K = make_intrinsics(800.0, 320.0, 240.0)
    R = rotation_matrices([[1.0, 0.2, -2.0]])[0]
    t = np.array([0.2, 0.1, 6.0])
    sc = synthesize_image(cube(1.0), R, t, K, np.random.default_rng(3), noise_px=1.0, missing_rate=0.15,
                          false_positive_rate=0.3)
    cfg = EvoPoseConfig(cover_rotations=2000, visible_only=True)
    assert cfg.final_select == "mutual"
    res = estimate_pose(cube(1.0).points, sc.image_points, K, seed=1, config=cfg)
    assert rotation_error_deg(res.rotation, R, symmetry_rotations(cube(1.0).points)) < 5.0
    truth = chromosome_from_pose(R, t)[None]
    assert mutual_fitness(truth, cube(1.0).points, sc.image_points, K, 6.0)[0] < \
        mutual_fitness(truth + [0, 0, 0, 0.3, 0, 0], cube(1.0).points, sc.image_points, K, 6.0)[0]


def _scene(model, seed, t, fp):
    K = make_intrinsics(800.0, 320.0, 240.0)
    rng = np.random.default_rng(seed)
    R = rotation_matrices([rng.uniform(-np.pi, np.pi, 3)])[0]
    sc = synthesize_image(model, R, np.array(t), K, rng, noise_px=0.5, false_positive_rate=fp)
    return K, R, sc


def test_default_solves_the_clean_bar_both_old_searches_got_wrong():
    # a clean image of the thin bar: the old default EA ended 84 degrees off and the old cover
    # (one start per rotation, scale from the median distance to the image median, which for the
    # bar's two clusters of corners measures one cluster) 97 degrees off, ~13 times too far away
    from agents.skills.evopose_scenes import bar

    K, R, sc = _scene(bar(), 101, [0.05, -0.03, 1.6], 0.0)
    assert EvoPoseConfig().cover_rotations > 0  # the global stage is the default now
    res = estimate_pose(bar().points, sc.image_points, K, seed=0)
    assert rotation_error_deg(res.rotation, R, symmetry_rotations(bar().points)) < 5.0
    assert abs(res.translation[2] - 1.6) < 0.05


def test_default_solves_a_cube_with_one_false_positive_per_corner():
    # the old default EA and the old cover both ended ~45 degrees off here (the cover's first
    # ICP radius, half the image extent, let the false positives pull the scale)
    K, R, sc = _scene(cube(1.0), 103, [0.2, 0.1, 6.0], 1.0)
    res = estimate_pose(cube(1.0).points, sc.image_points, K, seed=0)
    assert rotation_error_deg(res.rotation, R, symmetry_rotations(cube(1.0).points)) < 5.0


def test_cover_candidates_hold_two_translation_starts_per_rotation():
    from agents.skills.evopose_cover import ICP_ITERS, cover_candidates
    from agents.skills.evopose_scenes import bar

    K, R, sc = _scene(bar(), 101, [0.05, -0.03, 1.6], 0.0)
    X, ev = cover_candidates(bar().points, sc.image_points, K, 300, starts="ab")
    assert X.shape == (600, 6) and ev == 600 * ICP_ITERS
    np.testing.assert_allclose(X[:300, 3:], X[300:, 3:])  # same rotations, two translations
    # the pairwise start is the one that finds the bar's depth
    assert np.median(np.abs(X[300:, 2] / 1.6 - 1)) < np.median(np.abs(X[:300, 2] / 1.6 - 1))


def test_dense_start_and_bad_starts():
    from agents.skills.evopose_cover import cover_candidates
    import pytest

    K, R, sc = _scene(cube(1.0), 103, [0.2, 0.1, 6.0], 1.0)
    X, ev = cover_candidates(cube(1.0).points, sc.image_points, K, 100, starts="abc")
    assert X.shape == (300, 6)
    with pytest.raises(ValueError, match="starts"):
        cover_candidates(cube(1.0).points, sc.image_points, K, 100, starts="ad")
    with pytest.raises(ValueError, match="cover_starts"):
        EvoPoseConfig(cover_starts="aa")


def _tilted_bar_scene():
    # the bar off the optical axis and tilted in depth (pose_grid seed 0's scene 97 without
    # its noise): weak perspective puts it ~20 % too near even at the true rotation
    from agents.skills.evopose_scenes import bar

    K = make_intrinsics(800.0, 320.0, 240.0)
    R = rotation_matrices([[0.4773, -0.9588, -2.3912]])[0]
    t = np.array([0.1566, 0.177, 1.2308])
    sc = synthesize_image(bar(), R, t, K, np.random.default_rng(0))
    return K, R, t, sc, bar().points


def test_perspective_icp_finds_the_depth_at_the_true_rotation(monkeypatch):
    import agents.skills.evopose_cover as C

    K, R, t, sc, model = _tilted_bar_scene()
    monkeypatch.setattr(C, "so3_cover", lambda n: R[None])
    err = {}
    for persp in (False, True):
        X, _ = C.cover_candidates(model, sc.image_points, K, 1, 10, "b", perspective=persp)
        err[persp] = float(np.linalg.norm(X[0, :3] - t) / np.linalg.norm(t))
    assert err[True] < 0.01 < 0.05 < err[False]


def test_inplane_icp_keeps_proper_rotations():
    from agents.skills.evopose_cover import cover_candidates

    K, R, t, sc, model = _tilted_bar_scene()
    X, ev = cover_candidates(model, sc.image_points, K, 50, starts="bc", inplane=True)
    Rs = rotation_matrices(X[:, 3:])
    np.testing.assert_allclose(np.linalg.det(Rs), 1.0, atol=1e-9)
    assert X.shape == (100, 6) and np.all(np.isfinite(X))


def test_polish_batch_reaches_the_truth_from_nearby_poses():
    from agents.skills.evopose_cover import polish_batch
    from agents.skills.evopose_problem import mutual_fitness

    K, R, t, sc, model = _tilted_bar_scene()
    truth = chromosome_from_pose(R, t)
    X = truth + np.array([[0.002, -0.001, 0.01, 0.01, -0.01, 0.005], [0, 0, 0, 0, 0, 0]])
    Xp, ev = polish_batch(X, model, sc.image_points, K, 3.0, 5)
    assert 0 < ev <= 2 * 5 * 11
    np.testing.assert_allclose(Xp, np.broadcast_to(truth, Xp.shape), atol=1e-5)
    f = mutual_fitness(np.vstack([X[:1], Xp[:1]]), model, sc.image_points, K, 6.0, squared=True)
    assert f[1] < f[0]


def test_new_stage_settings_are_checked():
    import pytest

    with pytest.raises(ValueError, match="cover_score"):
        EvoPoseConfig(cover_score="eq11")
    with pytest.raises(ValueError, match="final_polish"):
        EvoPoseConfig(final_polish=-1)
    with pytest.raises(ValueError, match="final_polish"):
        EvoPoseConfig(final_polish_steps=0)


def _noisy_bar_and_its_least_squares_pose():
    # the bar at 2 px noise: on its true correspondences the least-squares pose leaves a
    # residual above 3 px, so a polish matching within 3 px fits a subset of the pairs
    from scipy.optimize import least_squares

    from agents.skills.evopose_problem import project
    from agents.skills.evopose_scenes import bar

    K = make_intrinsics(800.0, 320.0, 240.0)
    rng = np.random.default_rng(28)
    R = rotation_matrices([rng.uniform(-np.pi, np.pi, 3)])[0]
    t = np.array([0.05, -0.03, 1.4])
    sc = synthesize_image(bar(), R, t, K, rng, noise_px=2.0)
    real = sc.labels >= 0
    X, P = bar().points[sc.labels[real]], sc.image_points[real]
    sol = least_squares(lambda x: (project(x, X, K)[0][0] - P).ravel(), chromosome_from_pose(R, t),
                        method="lm", xtol=1e-12, ftol=1e-12)
    assert np.linalg.norm(sol.fun.reshape(-1, 2), axis=1).max() > 3.0
    return K, sc, bar().points, sol.x


def test_finishing_polish_within_6px_keeps_the_least_squares_pose():
    from agents.skills.evopose import finish_pose
    from agents.skills.evopose_problem import mutual_fitness, pose_from_chromosome

    K, sc, model, s_ls = _noisy_bar_and_its_least_squares_pose()
    R_ls = pose_from_chromosome(s_ls)[0]
    cfg = EvoPoseConfig()
    score = lambda y: float(mutual_fitness(y, model, sc.image_points, K, 6.0, True, True)[0])  # noqa: E731
    kept = finish_pose(s_ls, model, sc.image_points, K, cfg, 0, 0.0, polish_px=6.0, polish_score=score)
    moved = finish_pose(s_ls, model, sc.image_points, K, cfg, 0, 0.0)  # 3 px, equation (11)
    assert rotation_error_deg(kept.rotation, R_ls) < 0.01
    assert rotation_error_deg(moved.rotation, R_ls) > 1.0


def test_default_solve_ends_at_the_least_squares_pose_of_a_noisy_bar():
    from agents.skills.evopose_problem import pose_from_chromosome

    K, sc, model, s_ls = _noisy_bar_and_its_least_squares_pose()
    R_ls, t_ls = pose_from_chromosome(s_ls)
    syms = symmetry_rotations(model)
    new = estimate_pose(model, sc.image_points, K, seed=0)
    old = estimate_pose(model, sc.image_points, K, seed=0,
                        config=EvoPoseConfig(finish_polish_px=None, finish_accept="eq11"))
    assert rotation_error_deg(new.rotation, R_ls, syms) < 0.05
    assert np.linalg.norm(new.translation - t_ls) < 1e-3
    assert rotation_error_deg(old.rotation, R_ls, syms) > 1.0


def test_finishing_polish_settings_are_checked():
    import pytest

    with pytest.raises(ValueError, match="finish_polish_px"):
        EvoPoseConfig(finish_polish_px=0.0)
    with pytest.raises(ValueError, match="finish_accept"):
        EvoPoseConfig(finish_accept="l1")
    assert EvoPoseConfig(finish_polish_px=None).finish_polish_px is None
