"""EvoPose problem: projection convention, equation (11) and its robust variant."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from agents.skills.evopose_problem import (
    BEHIND_PX,
    PoseProblem,
    annealed_tau,
    chromosome_from_pose,
    fitness_eq11,
    hull_visibility,
    fitness_eq11_torch,
    make_intrinsics,
    pose_from_chromosome,
    project,
    robust_fitness,
    rotation_matrices,
    validate_image_points,
    validate_intrinsics,
    validate_model_points,
)

K = make_intrinsics(800.0, 320.0, 240.0)
CUBE = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])


def _project_one(s, X, K):
    """Direct per-point projection, written independently of the vectorised code."""
    a, b, g = s[3:]
    Rx = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    Ry = np.array([[math.cos(b), 0, math.sin(b)], [0, 1, 0], [-math.sin(b), 0, math.cos(b)]])
    Rz = np.array([[math.cos(g), -math.sin(g), 0], [math.sin(g), math.cos(g), 0], [0, 0, 1]])
    x = Rz @ Ry @ Rx @ X + s[:3]
    if x[2] <= 1e-3:
        return None
    h = K @ x
    return h[:2] / h[2]


def _loop_distances(s, model, image, K):
    D = np.empty((len(image), len(model)))
    for i, p in enumerate(image):
        for j, X in enumerate(model):
            m = _project_one(s, X, K)
            D[i, j] = BEHIND_PX if m is None else math.hypot(p[0] - m[0], p[1] - m[1])
    return D


def _loop_eq11(s, model, image, K):
    D = _loop_distances(s, model, image, K)
    return sum(min(D[i, j] for j in range(len(model))) for i in range(len(image)))


def _population(rng, n=7):
    pop = np.column_stack([rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), rng.uniform(3, 8, n),
                           rng.uniform(-np.pi, np.pi, (n, 3))])
    pop[0, 2] = 0.2  # part of the cube behind the camera
    return pop


def test_rotation_convention_is_extrinsic_xyz():
    ang = np.array([[0.3, -1.1, 2.0], [-2.5, 0.4, -0.7]])
    expected = Rotation.from_euler("xyz", ang).as_matrix()
    np.testing.assert_allclose(rotation_matrices(ang), expected, atol=1e-12)


def test_chromosome_round_trip():
    s = np.array([0.1, -0.2, 5.0, 0.4, -0.9, 2.2])
    R, t = pose_from_chromosome(s)
    np.testing.assert_allclose(chromosome_from_pose(R, t), s, atol=1e-12)


def test_projection_matches_K_R_X_plus_t():
    rng = np.random.default_rng(0)
    pop = _population(rng)[1:]
    uv, front = project(pop, CUBE, K)
    assert front.all()
    for n, s in enumerate(pop):
        for j, X in enumerate(CUBE):
            np.testing.assert_allclose(uv[n, j], _project_one(s, X, K), rtol=1e-12)


def test_eq11_equals_double_loop():
    rng = np.random.default_rng(1)
    pop = _population(rng)
    image = rng.uniform(0, 640, (9, 2))
    got = fitness_eq11(pop, CUBE, image, K)
    want = [_loop_eq11(s, CUBE, image, K) for s in pop]
    np.testing.assert_allclose(got, want, rtol=1e-10)


def test_eq11_is_zero_at_the_true_pose_and_ignores_missing_model_points():
    s = np.array([0.2, -0.1, 6.0, 0.3, 0.5, -0.2])
    uv, _ = project(s, CUBE, K)
    image = uv[0, :5]  # three corners missing from the image
    assert fitness_eq11(s, CUBE, image, K)[0] == pytest.approx(0.0, abs=1e-9)
    assert fitness_eq11(s + [0.05, 0, 0, 0, 0, 0], CUBE, image, K)[0] > 1.0


def test_robust_fitness_equals_double_loop_both_directions():
    rng = np.random.default_rng(2)
    pop = _population(rng)
    image = rng.uniform(0, 640, (6, 2))
    tau, w = 40.0, 0.7
    got = robust_fitness(pop, CUBE, image, K, tau, w)
    for n, s in enumerate(pop):
        D = _loop_distances(s, CUBE, image, K)
        img = sum(min(min(D[i, :]), tau) for i in range(D.shape[0]))
        mod = sum(min(min(D[:, j]), tau) for j in range(D.shape[1]))
        assert got[n] == pytest.approx(img + w * mod, rel=1e-10)


def test_robust_fitness_caps_a_false_positive_at_tau():
    s = np.array([0.0, 0.0, 5.0, 0.2, 0.3, 0.1])
    uv, _ = project(s, CUBE, K)
    image = np.vstack([uv[0], [[5000.0, 5000.0]]])
    assert robust_fitness(s, CUBE, image, K, tau=10.0, w_model=1.0)[0] == pytest.approx(10.0)


def test_torch_path_matches_numpy():
    rng = np.random.default_rng(3)
    pop = _population(rng, 11)
    image = rng.uniform(0, 640, (8, 2))
    np.testing.assert_allclose(fitness_eq11_torch(pop, CUBE, image, K, device="cpu"),
                               fitness_eq11(pop, CUBE, image, K), rtol=1e-9)
    np.testing.assert_allclose(fitness_eq11_torch(pop, CUBE, image, K, device="cpu", tau=30.0, w_model=0.5),
                               robust_fitness(pop, CUBE, image, K, 30.0, 0.5), rtol=1e-9)


def test_annealed_tau_is_geometric():
    assert annealed_tau(0.0, 64.0, 4.0) == pytest.approx(64.0)
    assert annealed_tau(0.5, 64.0, 4.0) == pytest.approx(16.0)
    assert annealed_tau(1.0, 64.0, 4.0) == pytest.approx(4.0)


def test_problem_evaluate_selects_fitness():
    rng = np.random.default_rng(4)
    pop = _population(rng)
    image = rng.uniform(0, 640, (5, 2))
    plain = PoseProblem(CUBE, image, K, robust=False)
    np.testing.assert_allclose(plain.evaluate(pop, 0.3), fitness_eq11(pop, CUBE, image, K))
    rob = PoseProblem(CUBE, image, K, robust=True, tau_start=50.0, tau_end=5.0)
    np.testing.assert_allclose(rob.evaluate(pop, 1.0), robust_fitness(pop, CUBE, image, K, 5.0, 1.0))


@pytest.mark.parametrize("model, msg", [
    (CUBE[:2], "at least 3"),
    (np.array([[0, 0, 0], [1, 1, 1], [2, 2, 2], [3, 3, 3.0]]), "collinear"),
    (np.ones((4, 3)), "collinear"),
    (np.array([[0, 0, 0], [1, 0, np.nan], [0, 1, 0]]), "NaN"),
    (np.zeros((4, 2)), "shape"),
])
def test_bad_models_refused(model, msg):
    with pytest.raises(ValueError, match=msg):
        validate_model_points(model)


@pytest.mark.parametrize("image, msg", [
    (np.zeros((0, 2)), "empty"),
    ([], "empty"),
    (np.array([[1.0, 2.0], [np.nan, 3.0]]), "NaN"),
    (np.zeros((3, 3)), "shape"),
])
def test_bad_images_refused(image, msg):
    with pytest.raises(ValueError, match=msg):
        validate_image_points(image)


def test_bad_intrinsics_refused():
    with pytest.raises(ValueError, match="focal"):
        validate_intrinsics([[0, 0, 1], [0, 1, 1], [0, 0, 1]])
    with pytest.raises(ValueError, match="bottom row"):
        validate_intrinsics([[1, 0, 1], [0, 1, 1], [0, 1, 1]])
    with pytest.raises(ValueError, match="tau"):
        PoseProblem(CUBE, np.zeros((3, 2)), K, tau_start=1.0, tau_end=2.0)


def _random_views(model, n, rng):
    from agents.skills.evopose_scenes import visible_mask

    for _ in range(n):
        R = Rotation.random(random_state=rng).as_matrix()
        t = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), 8.0]) * model.size
        chrom = chromosome_from_pose(R, t)
        yield hull_visibility(chrom[None, :], model.points)[0], visible_mask(model, R, t, K)


@pytest.mark.parametrize("name", ["cube", "bar"])
def test_hull_visibility_of_a_box_is_the_camera_facing_faces(name):
    from agents.skills.evopose_scenes import make_model

    m = make_model(name)
    for seen, truth in _random_views(m, 200, np.random.default_rng(1)):
        assert np.array_equal(seen, truth)


def test_hull_visibility_counts_points_inside_the_hull_as_seen():
    # the satellite's inner panel corners (8, 9, 12, 13) lie inside the convex hull of the body
    # and the outer panel corners: the hull cannot tell what hides them, so they are seen;
    # and the hull never claims a corner that the scene's box-face and panel rule hides
    from agents.skills.evopose_scenes import make_model

    m = make_model("satellite")
    for seen, truth in _random_views(m, 200, np.random.default_rng(2)):
        assert seen[[8, 9, 12, 13]].all()
        assert not (seen & ~truth).any()
