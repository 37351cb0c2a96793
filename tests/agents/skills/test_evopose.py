"""EvoPose skill: the SoftPOSIT cube, tracking, bad input (agents/skills/evopose.py)."""

import numpy as np
import pytest

from agents.skills.evopose import EvoPoseConfig, PoseTracker, estimate_pose, validate_pose_bounds
from agents.skills.evopose_problem import make_intrinsics, project, rotation_matrices
from agents.skills.evopose_scenes import (
    cube,
    rotation_error_deg,
    symmetry_rotations,
    synthesize_image,
    visible_mask,
)

K1500 = make_intrinsics(1500.0)  # SoftPOSIT's camera: focal 1500 px, centred image coordinates
CUBE = cube(1.0)
R_TRUE = rotation_matrices([[0.4, -0.5, 0.3]])[0]
T_TRUE = np.array([0.5, -0.1, 7.0])


def _softposit_image():
    sc = synthesize_image(CUBE, R_TRUE, T_TRUE, K1500, np.random.default_rng(0), image_size=None)
    return sc


def test_softposit_cube_has_seven_visible_corners_and_is_solved_to_subpixel():
    sc = _softposit_image()
    assert len(sc.image_points) == 7
    res = estimate_pose(CUBE.points, sc.image_points, K1500, seed=0)
    vis = visible_mask(CUBE, R_TRUE, T_TRUE, K1500)
    uv_true = project(np.zeros(6), CUBE.points[vis] @ R_TRUE.T + T_TRUE, K1500)[0][0]
    uv_est = project(np.zeros(6), CUBE.points @ res.rotation.T + res.translation, K1500)[0][0]
    # every visible corner is reprojected within 1 px (the cube's symmetries permute corners,
    # so the nearest estimated corner is its match)
    d = np.linalg.norm(uv_true[:, None, :] - uv_est[None, :, :], axis=2).min(axis=1)
    assert np.max(d) < 1.0
    assert res.fitness < 7 * 1.0
    assert res.confidence > 0.9 and not res.low_confidence
    np.testing.assert_allclose(res.translation, T_TRUE, atol=0.01)
    assert rotation_error_deg(res.rotation, R_TRUE, symmetry_rotations(CUBE.points)) < 1.0
    np.testing.assert_allclose(res.rotation @ res.rotation.T, np.eye(3), atol=1e-9)


def test_noisy_image_with_missing_and_false_points_still_solved():
    K = make_intrinsics(800.0, 320.0, 240.0)
    R = rotation_matrices([[1.0, 0.2, -2.0]])[0]
    t = np.array([0.2, 0.1, 6.0])
    sc = synthesize_image(CUBE, R, t, K, np.random.default_rng(3), noise_px=1.0, missing_rate=0.15,
                          false_positive_rate=0.3)
    assert np.any(sc.labels < 0)
    res = estimate_pose(CUBE.points, sc.image_points, K, seed=1)
    assert rotation_error_deg(res.rotation, R, symmetry_rotations(CUBE.points)) < 5.0
    assert np.linalg.norm(res.translation - t) < 0.05 * 6.0


def test_same_seed_same_result():
    sc = _softposit_image()
    cfg = EvoPoseConfig(budget=2000, polish=False)
    a = estimate_pose(CUBE.points, sc.image_points, K1500, seed=4, config=cfg)
    b = estimate_pose(CUBE.points, sc.image_points, K1500, seed=4, config=cfg)
    np.testing.assert_array_equal(a.chromosome, b.chromosome)
    assert a.evaluations == b.evaluations
    assert 2000 - 2 * cfg.pop_size <= a.evaluations <= 2000  # the budget is never exceeded


def test_only_false_positives_gives_a_flagged_low_confidence_result():
    rng = np.random.default_rng(5)
    K = make_intrinsics(800.0, 320.0, 240.0)
    image = rng.random((12, 2)) * [640, 480]
    res = estimate_pose(CUBE.points, image, K, seed=0)
    assert res.low_confidence and "low_confidence" in res.flags
    assert res.confidence < 0.5


@pytest.mark.parametrize("model, msg", [
    (CUBE.points[:2], "at least 3"),
    (np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [5, 0, 0.0]]), "collinear"),
])
def test_degenerate_models_refused(model, msg):
    with pytest.raises(ValueError, match=msg):
        estimate_pose(model, np.ones((4, 2)), K1500)


@pytest.mark.parametrize("image, msg", [
    (np.zeros((0, 2)), "empty"),
    (np.array([[1.0, 2.0], [np.nan, 0.0], [3.0, 3.0]]), "NaN"),
])
def test_bad_images_refused(image, msg):
    with pytest.raises(ValueError, match=msg):
        estimate_pose(CUBE.points, image, K1500)


@pytest.mark.parametrize("bounds, msg", [
    ([[-1, 1], [-1, 1], [5, 2], [-3, 3], [-3, 3], [-3, 3]], "Tz need low < high"),
    ([[-1, 1], [-1, 1], [-5, -2], [-3, 3], [-3, 3], [-3, 3]], "in front of the camera"),
    ([[-1, 1], [-1, 1], [1, np.inf], [-3, 3], [-3, 3], [-3, 3]], "finite"),
    ([[-1, 1], [-1, 1], [1, 2]], "shape"),
])
def test_impossible_bounds_refused(bounds, msg):
    with pytest.raises(ValueError, match=msg):
        validate_pose_bounds(bounds)
    with pytest.raises(ValueError, match=msg):
        estimate_pose(CUBE.points, _softposit_image().image_points, K1500, bounds=bounds)


def test_bad_budget_and_techniques_refused():
    img = _softposit_image().image_points
    with pytest.raises(ValueError, match="budget"):
        estimate_pose(CUBE.points, img, K1500, budget=10)
    pop = EvoPoseConfig().pop_size
    with pytest.raises(ValueError, match="budget"):           # two generations leave no ranking
        estimate_pose(CUBE.points, img, K1500, budget=2 * pop)
    res = estimate_pose(CUBE.points, img, K1500, budget=2 * pop + 1)   # the smallest allowed
    assert res.rotation.shape == (3, 3) and np.isfinite(res.fitness)
    with pytest.raises(ValueError, match="techniques"):
        PoseTracker(CUBE.points, K1500, techniques="some")


def test_given_bounds_are_respected():
    img = _softposit_image().image_points
    b = [[0, 1], [-0.5, 0.5], [6, 8], [-np.pi, np.pi], [-np.pi, np.pi], [-np.pi, np.pi]]
    res = estimate_pose(CUBE.points, img, K1500, bounds=b, config=EvoPoseConfig(polish=False))
    assert 0 <= res.translation[0] <= 1 and 6 <= res.translation[2] <= 8


def _moving_frames(n, rng, K):
    for k in range(n):
        R = rotation_matrices([[0.4 + 0.05 * k, -0.5 + 0.03 * k, 0.3]])[0]
        t = np.array([0.5 - 0.05 * k, -0.1, 7.0 - 0.1 * k])
        yield R, t, synthesize_image(CUBE, R, t, K, rng, noise_px=0.5, image_size=None).image_points


def test_tracker_follows_a_moving_cube_with_the_frame_budget():
    cfg = EvoPoseConfig(frame_budget=2000)
    tr = PoseTracker(CUBE.points, K1500, seed=0, techniques="all", config=cfg)
    syms = symmetry_rotations(CUBE.points)
    for k, (R, t, img) in enumerate(_moving_frames(6, np.random.default_rng(1), K1500)):
        res = tr.update(img)
        assert rotation_error_deg(res.rotation, R, syms) < 5.0
        assert np.linalg.norm(res.translation - t) < 0.05 * t[2]
        if k:  # after the first (full) solve, each frame costs the frame budget (+ polish)
            assert 2000 <= res.evaluations < 2000 + 300
            assert res.flags == ()
    assert tr.ea.prediction is not None


def test_image_genotype_maps_to_a_chromosome_whose_origin_projects_at_u0_v0():
    from agents.skills.evopose import default_bounds, image_encoding

    K = make_intrinsics(800.0, 320.0, 240.0)
    img = np.array([[100.0, 100.0], [300.0, 200.0], [200.0, 350.0]])
    box, to_s = image_encoding(img, K, default_bounds(CUBE.points, img, K))
    g = np.array([[150.0, 260.0, np.log(7.5), 0.1, 0.2, 0.3]])
    s = to_s(g)[0]
    assert s[2] == pytest.approx(7.5)
    np.testing.assert_allclose(project(s, np.zeros((1, 3)), K)[0][0, 0], [150.0, 260.0], atol=1e-9)
    np.testing.assert_array_equal(s[3:], g[0, 3:])
    assert box[0, 0] < 100 and box[0, 1] > 300 and box[2, 0] < np.log(7.5) < box[2, 1]


def test_translation_encoding_still_solves_the_softposit_cube():
    res = estimate_pose(CUBE.points, _softposit_image().image_points, K1500, seed=0,
                        config=EvoPoseConfig(encoding="translation"))
    assert res.rms_px < 1.0 and res.inliers == 7
    with pytest.raises(ValueError, match="encoding"):
        EvoPoseConfig(encoding="polar")


# --------------------------------------------------------------- bad input names its argument
def test_fewer_image_points_than_a_pose_needs_refused():
    with pytest.raises(ValueError, match=r"image_points has 2 points, fewer than the 3"):
        estimate_pose(CUBE.points, np.array([[10.0, 20.0], [30.0, 40.0]]), K1500)
    tracker = PoseTracker(CUBE.points, K1500)
    with pytest.raises(ValueError, match="image_points has 1 points"):
        tracker.update(np.array([[10.0, 20.0]]))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_pixels_refused(bad):
    image = _softposit_image().image_points.copy()
    image[2, 1] = bad
    with pytest.raises(ValueError, match=r"image_points contains NaN or inf \(row 2"):
        estimate_pose(CUBE.points, image, K1500)
    with pytest.raises(ValueError, match="image_points contains NaN or inf"):
        PoseTracker(CUBE.points, K1500).update(image)


def test_model_with_coincident_points_refused():
    model = np.vstack([CUBE.points, CUBE.points[3]])
    with pytest.raises(ValueError, match=r"model_points has coincident points \(rows 3 and 8"):
        estimate_pose(model, _softposit_image().image_points, K1500)
    with pytest.raises(ValueError, match="model_points has coincident points"):
        PoseTracker(model, K1500)


@pytest.mark.parametrize("K", [
    np.array([[1e-300, 0, 320], [0, 800.0, 240], [0, 0, 1]]),
    np.array([[800.0, 1e20, 320], [0, 800.0, 240], [0, 0, 1]]),
])
def test_singular_intrinsics_refused(K):
    with pytest.raises(ValueError, match="K is singular"):
        estimate_pose(CUBE.points, _softposit_image().image_points, K)
    with pytest.raises(ValueError, match="K is singular"):
        PoseTracker(CUBE.points, K)
