"""Colour filter, eye-to-hand extrinsics (eqs. 15-18) and intrinsics (eq. 7)."""

import colorsys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from agents.skills.bin_scene import SEED_INTRINSICS
from agents.skills.calibration import (
    apply_transform,
    calibrate_intrinsics,
    calibration_error,
    find_colour_centre,
    fit_extrinsics,
    hsv_mask,
    marker_centre,
    project,
    rgb_to_hsv,
)

# the seed's calibrated matrix (eq. 19) is nearly a rotation; use a proper one near it
P_TRUE = np.eye(4)
P_TRUE[:3, :3] = Rotation.from_euler("xyz", [-135, 5, 165], degrees=True).as_matrix()
P_TRUE[:3, 3] = [0.573011, 0.569819, 0.51468]


def _pairs(n, rng):
    cam = np.column_stack([rng.uniform(-0.15, 0.15, n), rng.uniform(-0.12, 0.12, n),
                           rng.uniform(0.45, 0.75, n)])
    return cam, apply_transform(P_TRUE, cam)


def test_rgb_to_hsv_agrees_with_colorsys():
    rng = np.random.default_rng(0)
    rgb = rng.random((50, 3))
    hsv = rgb_to_hsv(rgb)
    for c, h in zip(rgb, hsv):
        ref = colorsys.rgb_to_hsv(*c)
        assert h[0] == pytest.approx(ref[0] * 360, abs=1e-9)
        assert h[1:] == pytest.approx(ref[1:], abs=1e-12)


def test_colour_centre_of_a_red_disc_on_a_grey_background():
    img = np.full((120, 160, 3), 128, dtype=np.uint8)
    vv, uu = np.mgrid[0:120, 0:160]
    disc = (uu - 101) ** 2 + (vv - 37) ** 2 <= 15 ** 2
    img[disc] = (220, 20, 30)
    img[5:8, 5:8] = (220, 20, 30)            # a small speck of the same colour
    u, v = find_colour_centre(img, hue=(340, 20))
    assert (u, v) == (pytest.approx(101, abs=0.01), pytest.approx(37, abs=0.01))
    assert hsv_mask(img, hue=(100, 140)).sum() == 0
    assert find_colour_centre(img, hue=(100, 140)) is None


def _sphere_view(centre, radius, K, shape=(120, 160)):
    """RGB-D image of a magenta sphere on grey (no depth elsewhere), ray-cast pixel by pixel:
    the nearer root of |t d - c| = r along each pixel's ray d = K^-1 (u, v, 1)."""
    vv, uu = np.mgrid[0:shape[0], 0:shape[1]]
    d = np.stack([(uu - K[0, 2]) / K[0, 0], (vv - K[1, 2]) / K[1, 1], np.ones(shape)], axis=-1)
    a = (d * d).sum(-1)
    b = (d * centre).sum(-1)
    disc = b * b - a * (centre @ centre - radius ** 2)
    hit = disc > 0
    t = np.where(hit, (b - np.sqrt(np.where(hit, disc, 0.0))) / a, 0.0)
    rgb = np.full(shape + (3,), 128, dtype=np.uint8)
    rgb[hit] = (255, 0, 255)
    return rgb, np.where(hit, t, 0.0)                # depth = z of the hit point (d has z = 1)


def test_marker_centre_fits_the_sphere_not_its_visible_side():
    K = np.array([[200.0, 0, 80], [0, 200.0, 60], [0, 0, 1]])
    c_true = np.array([0.02, -0.01, 0.40])
    rgb, depth = _sphere_view(c_true, 0.012, K)
    c = marker_centre(rgb, depth, K, 0.012)
    assert np.linalg.norm(c - c_true) < 2e-4
    mean_z = depth[depth > 0].mean()                 # a centroid with one depth sits on the near side
    assert c[2] - mean_z > 0.008
    half = depth.copy()
    half[:, :80] = 0.0                               # half the marker has no depth return
    assert np.linalg.norm(marker_centre(rgb, half, K, 0.012) - c_true) < 5e-4


def test_marker_centre_is_none_without_the_marker_or_its_depth():
    K = np.array([[200.0, 0, 80], [0, 200.0, 60], [0, 0, 1]])
    rgb, depth = _sphere_view(np.array([0.0, 0.0, 0.4]), 0.012, K)
    assert marker_centre(np.full_like(rgb, 128), depth, K, 0.012) is None
    assert marker_centre(rgb, np.zeros_like(depth), K, 0.012) is None
    far_rgb, far_depth = _sphere_view(np.array([0.0, 0.0, 3.0]), 0.012, K)   # a few pixels only
    assert marker_centre(far_rgb, far_depth, K, 0.012) is None


def test_extrinsics_recovered_within_the_seeds_1_5_mm_from_40_noise_free_pairs():
    rng = np.random.default_rng(1)
    cam, rob = _pairs(50, rng)
    P = fit_extrinsics(cam[:40], rob[:40], lam=1e-4)
    err = calibration_error(P, cam[40:], rob[40:])
    assert err.max_mean < 1.5e-3
    assert err.max_abs.max() < 1.5e-3
    np.testing.assert_allclose(P[3], [0, 0, 0, 1])


def test_eq18_equals_the_ridge_normal_equations_and_nearly_least_squares():
    rng = np.random.default_rng(2)
    cam, rob = _pairs(40, rng)
    rob = rob + rng.normal(0, 0.002, rob.shape)
    X = np.column_stack([cam, np.ones(40)])
    P = fit_extrinsics(cam, rob, lam=1e-4)
    # push-through identity: X^T (X X^T + lam I)^-1 = (X^T X + lam I)^-1 X^T
    P_ridge = np.linalg.solve(X.T @ X + 1e-4 * np.eye(4), X.T @ rob).T
    np.testing.assert_allclose(P[:3], P_ridge, atol=1e-8)
    P_ls = np.linalg.lstsq(X, rob, rcond=None)[0].T
    np.testing.assert_allclose(P[:3], P_ls, atol=2e-3)


def test_extrinsics_error_under_noise_stays_near_the_noise_level():
    rng = np.random.default_rng(3)
    cam, rob = _pairs(50, rng)
    noisy = cam + rng.normal(0, 0.001, cam.shape)          # 1 mm camera noise
    P = fit_extrinsics(noisy[:40], rob[:40])
    err = calibration_error(P, noisy[40:], rob[40:])
    assert 2e-4 < err.max_mean < 2.5e-3


def test_extrinsics_bad_input():
    with pytest.raises(ValueError, match="at least 4"):
        fit_extrinsics(np.zeros((3, 3)), np.zeros((3, 3)))
    flat = np.column_stack([np.arange(6.0), np.arange(6.0) ** 2, np.zeros(6)])
    with pytest.raises(ValueError, match="coplanar"):
        fit_extrinsics(flat, flat)
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        fit_extrinsics(np.zeros((5, 3)), np.zeros((4, 3)))


def test_intrinsics_recovered_from_views_of_a_planar_board():
    K = SEED_INTRINSICS
    gx, gy = np.meshgrid(np.arange(9) * 0.0125, np.arange(7) * 0.0125)
    board = np.column_stack([gx.ravel(), gy.ravel()]) - [0.05, 0.0375]
    rng = np.random.default_rng(4)
    views = []
    for _ in range(6):
        R = Rotation.from_euler("xyz", rng.uniform(-35, 35, 3), degrees=True).as_matrix()
        t = np.array([rng.uniform(-0.03, 0.03), rng.uniform(-0.03, 0.03), rng.uniform(0.3, 0.5)])
        pts = np.column_stack([board, np.zeros(len(board))]) @ R.T + t
        views.append(project(K, pts))
    K_est = calibrate_intrinsics(board, views)
    np.testing.assert_allclose(K_est, K, atol=1e-3 * 611)
    with pytest.raises(ValueError, match="at least 3 views"):
        calibrate_intrinsics(board, views[:2])
