"""Camera calibration for the bin-picking cell (seed 001 §4.6-4.7, eqs. 7-8, 13-18).

* :func:`hsv_mask` / :func:`find_colour_centre`: the HSV colour filter that finds a marker's or
  an object's centre in an RGB image (the seed's abstract: "HSV filter ... to identify the
  centre of the target object"). The centre is the centroid of the largest 4-connected blob of
  matching pixels (scipy.ndimage), in pixel coordinates ``(u, v)``; the RGB -> HSV conversion
  is the usual hexcone model with H in degrees [0, 360) and S, V in [0, 1], written in numpy
  (OpenCV is a benchmark-only peer).
* :func:`marker_centre`: the camera-frame centre (m) of a spherical marker of known radius from
  one RGB-D view: the HSV blob's pixels (its rim eroded) are deprojected (eqs. 9-10) and a
  sphere of that radius is fitted to them by Gauss-Newton (at most 10 steps, from the points'
  mean pushed one radius along its ray), which is not biased by the marker's visible side or by
  partial occlusion the way a blob centroid with one depth value is.
* :func:`fit_extrinsics`: eye-to-hand extrinsics from corresponding camera and robot points by
  the regularised pseudo-inverse of eqs. (15)-(18), one row of P at a time:
  ``P_k = X_cam^T (X_cam X_cam^T + lam I)^-1 X_robot,k``. The result is the general affine P of
  eq. (8) (the seed does not force the 3x3 block to be a rotation); ``lam = 1e-4`` as in the seed.
* :func:`calibration_error`: per-axis mean absolute and max errors (m) on held-out points —
  the seed reports a 1.5 mm maximum mean error over 10 test points.
* :func:`calibrate_intrinsics`: K (eq. 7) from views of a planar pattern by Zhang's closed form
  (homographies by normalised DLT, then ``B = K^-T K^-1`` from ``v_12 b = 0``,
  ``(v_11 - v_22) b = 0``) — the "calibration board" procedure of §4.6 without lens distortion
  (the seed removes distortion in the RealSense driver).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

__all__ = [
    "rgb_to_hsv",
    "hsv_mask",
    "find_colour_centre",
    "marker_centre",
    "fit_extrinsics",
    "apply_transform",
    "CalibrationError",
    "calibration_error",
    "calibrate_intrinsics",
    "project",
]


def rgb_to_hsv(rgb: np.ndarray) -> np.ndarray:
    """``(..., 3)`` RGB (uint8 or floats in [0, 1]) -> HSV with H in degrees, S and V in [0, 1]."""
    a = np.asarray(rgb)
    if a.shape[-1] != 3:
        raise ValueError(f"rgb must end in a colour axis of 3, got shape {a.shape}")
    x = a.astype(np.float64) / (255.0 if np.issubdtype(a.dtype, np.integer) else 1.0)
    r, g, b = x[..., 0], x[..., 1], x[..., 2]
    mx = x.max(axis=-1)
    mn = x.min(axis=-1)
    c = mx - mn
    safe = np.where(c > 0, c, 1.0)
    h = np.where(mx == r, ((g - b) / safe) % 6, np.where(mx == g, (b - r) / safe + 2,
                                                         (r - g) / safe + 4))
    h = np.where(c > 0, 60.0 * h, 0.0)
    s = np.where(mx > 0, c / np.where(mx > 0, mx, 1.0), 0.0)
    return np.stack([h, s, mx], axis=-1)


def hsv_mask(rgb: np.ndarray, hue: tuple[float, float], sat: tuple[float, float] = (0.4, 1.0),
             val: tuple[float, float] = (0.2, 1.0)) -> np.ndarray:
    """Boolean ``(H, W)`` mask of pixels whose HSV lies in the given ranges. ``hue`` is in
    degrees; a range with ``lo > hi`` wraps through 0 (red: ``(340, 20)``). Saturation and
    value are tested first (cheap); the hue is computed only for the pixels that pass."""
    a = np.asarray(rgb)
    if a.ndim != 3 or a.shape[-1] != 3:
        raise ValueError(f"rgb must be an (H, W, 3) image, got shape {a.shape}")
    x = a.astype(np.float32) / (255.0 if np.issubdtype(a.dtype, np.integer) else 1.0)
    mx = x.max(axis=-1)
    mn = x.min(axis=-1)
    s = np.where(mx > 0, (mx - mn) / np.where(mx > 0, mx, 1), 0)
    cand = (s >= sat[0]) & (s <= sat[1]) & (mx >= val[0]) & (mx <= val[1])
    out = np.zeros(cand.shape, dtype=bool)
    if cand.any():
        h = rgb_to_hsv(x[cand])[:, 0]
        lo, hi = hue
        out[cand] = (h >= lo) & (h <= hi) if lo <= hi else (h >= lo) | (h <= hi)
    return out


def find_colour_centre(rgb: np.ndarray, hue: tuple[float, float],
                       sat: tuple[float, float] = (0.4, 1.0), val: tuple[float, float] = (0.2, 1.0),
                       min_pixels: int = 10) -> tuple[float, float] | None:
    """Centre ``(u, v)`` (pixels; column, row) of the largest blob of the colour, or ``None``
    when no blob of at least ``min_pixels`` pixels matches."""
    mask = hsv_mask(rgb, hue, sat, val)
    lab, n = ndimage.label(mask)
    if n == 0:
        return None
    sizes = np.bincount(lab.ravel())[1:]
    k = int(np.argmax(sizes)) + 1
    if sizes[k - 1] < min_pixels:
        return None
    v, u = np.nonzero(lab == k)
    return float(u.mean()), float(v.mean())


def marker_centre(rgb: np.ndarray, depth: np.ndarray, K: np.ndarray, radius: float,
                  hue: tuple[float, float] = (285, 315), sat: tuple[float, float] = (0.5, 1.0),
                  min_pixels: int = 15) -> np.ndarray | None:
    """Camera-frame centre (m) of the spherical marker of ``radius`` (m) whose colour is
    ``hue``/``sat`` in ``rgb``, from the metric ``depth`` image (m, 0 = no return) and the
    intrinsics ``K`` (see module docstring), or ``None`` when no blob of that colour, or fewer
    than ``min_pixels`` of its eroded pixels with depth, are seen."""
    mask = hsv_mask(rgb, hue=hue, sat=sat)
    lab, n = ndimage.label(mask)
    if n == 0:
        return None
    k = int(np.argmax(np.bincount(lab.ravel())[1:])) + 1
    blob = ndimage.binary_erosion(lab == k)          # drop the blended rim pixels
    v, u = np.nonzero(blob & (depth > 0))
    if len(v) < min_pixels:
        return None
    z = depth[v, u].astype(float)
    pts = np.column_stack([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z])
    ray = pts.mean(axis=0)
    c = pts.mean(axis=0) + radius * ray / np.linalg.norm(ray)
    for _ in range(10):
        d = pts - c
        r = np.linalg.norm(d, axis=1)
        J = -d / r[:, None]
        step = np.linalg.lstsq(J, -(r - radius), rcond=None)[0]
        c = c + step
        if np.linalg.norm(step) < 1e-7:
            break
    return c


def fit_extrinsics(camera_points: np.ndarray, robot_points: np.ndarray, lam: float = 1e-4
                   ) -> np.ndarray:
    """4x4 P with ``robot = P camera`` (homogeneous; eqs. 15-18), from ``(N, 3)`` corresponding
    points in metres, N >= 4 (the four unknowns of each row, eq. 14)."""
    c = np.asarray(camera_points, float)
    r = np.asarray(robot_points, float)
    if c.ndim != 2 or c.shape[1] != 3 or r.shape != c.shape:
        raise ValueError(f"camera_points and robot_points must both be (N, 3), got {c.shape} "
                         f"and {r.shape}")
    if len(c) < 4:
        raise ValueError(f"need at least 4 point pairs for the 4 unknowns per row (eq. 14), "
                         f"got {len(c)}")
    if not (np.all(np.isfinite(c)) and np.all(np.isfinite(r))):
        raise ValueError("calibration points must be finite")
    if lam < 0:
        raise ValueError(f"lam must be >= 0, got {lam}")
    X = np.column_stack([c, np.ones(len(c))])                    # X_cam of eq. (15)
    if np.linalg.matrix_rank(X) < 4:
        raise ValueError("camera points are coplanar or collinear: P is not determined")
    X_pinv = np.linalg.solve(X @ X.T + lam * np.eye(len(c)), X).T  # eq. (18), G symmetric
    P = np.eye(4)
    P[:3, :] = (X_pinv @ r).T                                     # eq. (17), rows P_1..P_3
    return P


def apply_transform(P: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``P`` (4x4) applied to ``(N, 3)`` points."""
    p = np.asarray(points, float)
    return p @ P[:3, :3].T + P[:3, 3]


@dataclass
class CalibrationError:
    """Errors of a calibration on test points (m): mean absolute per axis, max per axis, and
    the seed's figure, the largest of the per-axis means."""

    mean_abs: np.ndarray
    max_abs: np.ndarray
    max_mean: float


def calibration_error(P: np.ndarray, camera_points: np.ndarray, robot_points: np.ndarray
                      ) -> CalibrationError:
    """Per-axis errors of ``P`` on held-out pairs (the seed's 10-point test)."""
    e = np.abs(apply_transform(P, camera_points) - np.asarray(robot_points, float))
    m = e.mean(axis=0)
    return CalibrationError(m, e.max(axis=0), float(m.max()))


def project(K: np.ndarray, points_cam: np.ndarray) -> np.ndarray:
    """Pixels ``(N, 2)`` ``(u, v)`` of camera-frame points (m) through K (inverse of eqs. 9-10)."""
    p = np.asarray(points_cam, float)
    return np.column_stack([K[0, 0] * p[:, 0] / p[:, 2] + K[0, 2],
                            K[1, 1] * p[:, 1] / p[:, 2] + K[1, 2]])


def _homography(obj: np.ndarray, img: np.ndarray) -> np.ndarray:
    def norm(x):
        c = x.mean(axis=0)
        s = np.sqrt(2) / np.linalg.norm(x - c, axis=1).mean()
        return np.array([[s, 0, -s * c[0]], [0, s, -s * c[1]], [0, 0, 1]])

    To, Ti = norm(obj), norm(img)
    o = np.column_stack([obj, np.ones(len(obj))]) @ To.T
    i = np.column_stack([img, np.ones(len(img))]) @ Ti.T
    z = np.zeros((len(o), 3))
    A = np.vstack([np.hstack([-o, z, o * i[:, :1]]), np.hstack([z, -o, o * i[:, 1:2]])])
    H = np.linalg.svd(A)[2][-1].reshape(3, 3)
    H = np.linalg.inv(Ti) @ H @ To
    return H / H[2, 2]


def calibrate_intrinsics(object_points: np.ndarray, image_points: list[np.ndarray]) -> np.ndarray:
    """K (eq. 7) from >= 3 views of a planar pattern: ``object_points`` ``(M, 2)`` on the board
    (m), ``image_points`` a list of ``(M, 2)`` pixel observations (Zhang 2000, no skew term
    forced, no distortion)."""
    obj = np.asarray(object_points, float)
    if obj.ndim != 2 or obj.shape[1] != 2 or len(obj) < 4:
        raise ValueError(f"object_points must be (M, 2) with M >= 4, got {obj.shape}")
    if len(image_points) < 3:
        raise ValueError(f"need at least 3 views of the board, got {len(image_points)}")
    rows = []
    for img in image_points:
        img = np.asarray(img, float)
        if img.shape != obj.shape:
            raise ValueError(f"each view must have shape {obj.shape}, got {img.shape}")
        H = _homography(obj, img)

        def v(i, j):
            h = H.T
            return np.array([h[i, 0] * h[j, 0], h[i, 0] * h[j, 1] + h[i, 1] * h[j, 0],
                             h[i, 1] * h[j, 1], h[i, 2] * h[j, 0] + h[i, 0] * h[j, 2],
                             h[i, 2] * h[j, 1] + h[i, 1] * h[j, 2], h[i, 2] * h[j, 2]])

        rows += [v(0, 1), v(0, 0) - v(1, 1)]
    b = np.linalg.svd(np.array(rows))[2][-1]
    B11, B12, B22, B13, B23, B33 = b
    v0 = (B12 * B13 - B11 * B23) / (B11 * B22 - B12 ** 2)
    lam = B33 - (B13 ** 2 + v0 * (B12 * B13 - B11 * B23)) / B11
    if lam / B11 <= 0:
        raise ValueError("views are degenerate (e.g. all parallel to the image): K not found")
    alpha = np.sqrt(lam / B11)
    beta = np.sqrt(lam * B11 / (B11 * B22 - B12 ** 2))
    gamma = -B12 * alpha ** 2 * beta / lam
    u0 = gamma * v0 / beta - B13 * alpha ** 2 / lam
    return np.array([[alpha, gamma, u0], [0, beta, v0], [0, 0, 1.0]])
