"""Eye-to-hand calibration of the bin-picking cell (seed 001 §4.7, eqs. 9-10, 15-18).

:func:`calibrate_bin_pick` moves the arm of a :class:`envs.bin_pick.BinPickEnv` so that its palm
marker shows at random poses over the bin, finds the marker in each RGB-D view (the HSV filter
of :func:`agents.skills.calibration.find_colour_centre`, then the sphere fit of
:func:`agents.skills.calibration.marker_centre`, which gives the camera point: eqs. 9-10 plus
the marker radius along the ray), reads the robot point from forward kinematics
(:meth:`BinPickEnv.marker_position`), fits P (camera -> robot) by the regularised pseudo-inverse
(eqs. 15-18, :func:`agents.skills.calibration.fit_extrinsics`) on the first ``n_fit`` pairs and
tests it on the other ``n_test``.

Why here: the procedure drives the env (its arm, camera and marker), so it lives beside it; the
array algorithms it calls stay in :mod:`agents.skills.calibration`.

Poses (choice of the cell's geometry): tool positions uniform in x 0.32-0.48 m, y ±0.08 m,
z 0.10-0.26 m over the bin, pointing down; the palm's marker (on tool +y) is turned sideways,
towards the camera's centre line (yaw π on the y < 0 side, 0 on the other, ±0.4 rad of jitter),
so that the forearm, which hangs between the camera and the palm, does not hide it. Unreachable
poses and views in which the marker is not found are drawn again, up to ``4 (n_fit + n_test)``
views in all.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from envs.bin_pick import BinPickEnv

__all__ = ["MARKER_HUE", "MARKER_SAT", "calibrate_bin_pick"]

#: the palm marker's colour (magenta) for the HSV filter: hue (degrees) and saturation ranges
MARKER_HUE = (285, 315)
MARKER_SAT = (0.5, 1.0)


def calibrate_bin_pick(env: BinPickEnv, rng: np.random.Generator, n_fit: int, n_test: int, lam: float
                       ) -> tuple[np.ndarray, dict]:
    """Eye-to-hand calibration of ``env`` with its palm marker (see module docstring): P
    (4x4, camera -> robot, homogeneous) and its figures — ``max_mean_mm`` and per-axis
    ``mean_abs_mm``/``max_abs_mm`` on the ``n_test`` held-out pairs (mm), ``views`` (views taken)
    and ``P_minus_true_frobenius`` (distance of P from the env's true camera pose). ``lam``: the
    regularisation of eq. 18. The arm is sent home at the end; randomness from ``rng``."""
    # agents.skills (torch) and pybullet load here, not on ``import envs``
    from agents.skills.arm import top_down_ik
    from agents.skills.calibration import calibration_error, find_colour_centre, fit_extrinsics, marker_centre
    from envs.bin_pick import MARKER_RADIUS

    K = env.K
    cam, rob = [], []
    tries = 0
    while len(cam) < n_fit + n_test:
        tries += 1
        if tries > 4 * (n_fit + n_test):
            raise RuntimeError(f"calibration found the marker in only {len(cam)} of {tries} views")
        p = np.array([rng.uniform(0.32, 0.48), rng.uniform(-0.08, 0.08), rng.uniform(0.10, 0.26)])
        yaw = (np.pi if p[1] < 0 else 0.0) + rng.uniform(-0.4, 0.4)
        ik = top_down_ik(p, float(yaw))
        if not ik.reachable:
            continue
        env.move_arm(ik.q)
        img = env.capture(rng)
        c = find_colour_centre(img["rgb"], hue=MARKER_HUE, sat=MARKER_SAT, min_pixels=15)
        if c is None:
            continue
        centre = marker_centre(img["rgb"], img["depth"], K, MARKER_RADIUS, hue=MARKER_HUE, sat=MARKER_SAT)
        if centre is None:
            continue
        cam.append(centre)
        rob.append(env.marker_position())
    cam, rob = np.array(cam), np.array(rob)
    P = fit_extrinsics(cam[:n_fit], rob[:n_fit], lam=lam)
    err = calibration_error(P, cam[n_fit:], rob[n_fit:])
    truth = np.linalg.norm(P - env.cam_to_world)
    env.move_arm(env.home)
    return P, {"max_mean_mm": err.max_mean * 1000, "mean_abs_mm": (err.mean_abs * 1000).tolist(),
               "max_abs_mm": (err.max_abs * 1000).tolist(), "views": tries,
               "P_minus_true_frobenius": float(truth)}
