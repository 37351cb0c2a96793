"""Eye-to-hand calibration of the bin-picking cell (envs.calibrate_bin_pick)."""

import numpy as np
import pytest

from envs import calibrate_bin_pick
from envs.bin_pick import BinPickEnv


@pytest.fixture(scope="module")
def env():
    e = BinPickEnv(n_objects=1, depth_noise=False, fast_motion=False)
    e.reset(seed=0)
    yield e
    e.close()


def test_calibration_recovers_the_camera_pose_and_sends_the_arm_home(env):
    P, cal = calibrate_bin_pick(env, np.random.default_rng(0), 8, 4, 1e-4)
    assert P.shape == (4, 4)
    assert cal["P_minus_true_frobenius"] == pytest.approx(float(np.linalg.norm(P - env.cam_to_world)))
    assert cal["P_minus_true_frobenius"] < 0.05
    assert cal["max_mean_mm"] < 1.5 and len(cal["mean_abs_mm"]) == 3 and len(cal["max_abs_mm"]) == 3
    assert max(cal["mean_abs_mm"]) == pytest.approx(cal["max_mean_mm"])
    assert 12 <= cal["views"] <= 48
    after = env.marker_position()
    env.move_arm(env.home)
    assert np.allclose(env.marker_position(), after)


def test_calibration_is_deterministic_for_a_generator_seed(env):
    a = calibrate_bin_pick(env, np.random.default_rng(3), 4, 2, 1e-4)
    b = calibrate_bin_pick(env, np.random.default_rng(3), 4, 2, 1e-4)
    assert np.array_equal(a[0], b[0]) and a[1] == b[1]
