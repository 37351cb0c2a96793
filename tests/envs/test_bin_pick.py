"""The pybullet bin-picking cell ``robosphere/BinPick-v0``."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs  # noqa: F401  (registers the ids)
from agents.skills.arm import forward_kinematics
from agents.skills.bin_scene import SEED_INTRINSICS, make_shape
from agents.skills.pointcloud import deproject
from envs.bin_pick import BinPickEnv


@pytest.fixture(scope="module")
def small_env():
    env = BinPickEnv(render_mode="rgb_array", width=160, height=120, n_objects=3,
                     max_attempts=2, settle_steps=200)
    yield env
    env.close()


def test_passes_gymnasium_check_env(small_env):
    check_env(small_env, skip_render_check=False)


def test_registered_id_observes_depth_alone_at_160_by_120_by_default():
    env = gym.make("robosphere/BinPick-v0")
    try:
        obs, info = env.reset(seed=1)
        assert set(obs) == {"depth", "intrinsics"}
        assert obs["depth"].shape == (120, 160) and obs["depth"].dtype == np.float32
        np.testing.assert_allclose(obs["intrinsics"], SEED_INTRINSICS * [[0.25], [0.25], [1]])
        assert len(info["objects"]) >= 4
        # capture() still gives the camera's full 640 x 480 images with the seed's K
        cap = env.unwrapped.capture()
        assert cap["rgb"].shape == (480, 640, 3) and cap["depth"].shape == (480, 640)
        np.testing.assert_allclose(env.unwrapped.K, SEED_INTRINSICS)
    finally:
        env.close()


def test_full_observation_is_rgb_and_depth_at_the_seed_resolution():
    env = gym.make("robosphere/BinPick-v0", obs_size=None, channels=("rgb", "depth"),
                   n_objects=2, settle_steps=120)
    try:
        obs, _ = env.reset(seed=1)
        assert obs["rgb"].shape == (480, 640, 3) and obs["rgb"].dtype == np.uint8
        assert obs["depth"].shape == (480, 640) and obs["depth"].dtype == np.float32
        np.testing.assert_allclose(obs["intrinsics"], SEED_INTRINSICS)
    finally:
        env.close()


def test_depth_only_env_passes_check_env_and_renders_rgb_on_demand():
    env = BinPickEnv(render_mode="rgb_array", obs_size=(64, 48), n_objects=2,
                     max_attempts=2, settle_steps=120)
    try:
        check_env(env, skip_render_check=False)
        env.reset(seed=0)
        assert env.render().shape == (48, 64, 3)
    finally:
        env.close()


def test_pybullet_arm_agrees_with_the_dh_forward_kinematics(small_env):
    small_env.reset(seed=2)
    bc = small_env._bc
    for q in (np.zeros(5), np.deg2rad([20, 60, -50, -30, 40]), np.deg2rad([-45, 100, -90, 10, -70])):
        small_env.move_arm(q)
        ls = bc.getLinkState(small_env.robot, small_env.arm_joints[-1],
                             computeForwardKinematics=True)
        T = forward_kinematics(q)
        R = np.array(bc.getMatrixFromQuaternion(ls[5])).reshape(3, 3)
        np.testing.assert_allclose(R, T[:3, :3], atol=1e-6)
        np.testing.assert_allclose(ls[4], T[:3, 3] - 0.16 * T[:3, 2], atol=1e-6)


def test_depth_camera_sees_each_object_where_the_simulator_put_it(small_env):
    small_env.reset(seed=3)
    cap = small_env.capture()
    pts, pix = deproject(cap["depth_true"], small_env.K, return_pixels=True)
    world = pts @ small_env.cam_to_world[:3, :3].T + small_env.cam_to_world[:3, 3]
    body = cap["segmentation"][pix[:, 0], pix[:, 1]]
    for b, name in small_env.objects.items():
        mine = world[body == b]
        if len(mine) < 20:
            continue
        centre = small_env.object_pose(b)[:3, 3]
        reach = make_shape(name).diameter / 2 + 0.005   # a pixel is ~4 mm here
        assert np.linalg.norm(mine - centre, axis=1).max() < reach
    # the noisy image differs from the true one by about the stereo noise
    d, t = cap["depth"], cap["depth_true"]
    both = (d > 0) & (t > 0)
    err = np.abs(d[both] - t[both])
    assert 0.0002 < np.median(err) < 0.003


def test_a_grasp_at_a_sphere_picks_it_and_reads_the_load_cells():
    env = BinPickEnv(width=160, height=120, n_objects=1, shapes=("sphere",), settle_steps=240)
    try:
        env.reset(seed=4)
        (body, name), = env.objects.items()
        p = env.object_pose(body)[:3, 3]
        # fingertips 12 mm below the centre: the fingers close around the equator
        # fingers close along y: clear of the bin walls at x = 0.30 and 0.50
        obs, reward, terminated, truncated, info = env.step(np.array([p[0], p[1], p[2] - 0.012,
                                                                      np.pi / 2]))
        assert reward == 1.0 and info["picked"] == "sphere"
        assert info["grasp_detected"] and min(info["finger_forces"]) > env.grasp_force
        assert terminated and not env.objects
    finally:
        env.close()


def test_a_grasp_in_empty_space_detects_nothing(small_env):
    small_env.reset(seed=5)
    x = small_env.action_space.high[0] - 0.005
    y = small_env.action_space.high[1] - 0.005
    obs, reward, terminated, truncated, info = small_env.step(np.array([x, y, 0.08, 0.0]))
    assert reward == 0.0 and not info["grasp_detected"] and info["picked"] is None
    assert max(info["finger_forces"]) < small_env.grasp_force


def test_unreachable_pick_is_a_clear_result(small_env):
    small_env.reset(seed=6)
    info = small_env.execute_pick(np.array([1.5, 0.0, 0.0]), 0.0)
    assert not info["reachable"] and "unreachable grasp" in info["reason"]


def test_fast_motion_gives_the_full_simulation_result_for_a_real_grasp():
    # the same sphere grasp with and without fast-forwarding: picked either way, same clock
    out = []
    for fast in (False, True):
        env = BinPickEnv(obs_size=(32, 24), n_objects=1, shapes=("sphere",), settle_steps=240,
                         fast_motion=fast)
        try:
            env.reset(seed=4)
            (body, _), = env.objects.items()
            p = env.object_pose(body)[:3, 3]
            _, reward, _, _, info = env.step(np.array([p[0], p[1], p[2] - 0.012, np.pi / 2]))
            out.append((reward, info["picked"], info["grasp_detected"], info["motion_s"]))
        finally:
            env.close()
    assert out[0][:3] == out[1][:3] == (1.0, "sphere", True)
    assert out[0][3] == pytest.approx(out[1][3])


def test_a_skipped_miss_leaves_the_objects_where_they_lay():
    env = BinPickEnv(obs_size=(32, 24), n_objects=3, settle_steps=200)
    try:
        env.reset(seed=5)
        before = {b: env.object_pose(b) for b in env.objects}
        x, y = env.action_space.high[:2] - 0.005
        _, reward, _, _, info = env.step(np.array([x, y, 0.15, 0.0]))   # high above the corner
        assert reward == 0.0 and not info["grasp_detected"] and info["motion_s"] > 3.0
        for b, T in before.items():
            np.testing.assert_allclose(env.object_pose(b), T, atol=1e-4)
        np.testing.assert_allclose(env._q, env.home)
    finally:
        env.close()


def test_the_gripper_hull_holds_pybullets_collision_boxes():
    from envs.bin_pick import CLEARANCE, GRIPPER_HULL, _fk_batch
    env = BinPickEnv(obs_size=(32, 24), n_objects=1, settle_steps=10)
    try:
        env.reset(seed=0)
        rng = np.random.default_rng(0)
        for q in rng.uniform(-1.5, 1.5, (20, 5)):
            env.move_arm(q)
            T = _fk_batch(q[None])[0]
            np.testing.assert_allclose(T, forward_kinematics(q), atol=1e-12)
            P = GRIPPER_HULL @ T[:3, :3].T + T[:3, 3]
            for link in [env.palm, *env.fingers]:
                lo, hi = env._bc.getAABB(env.robot, link)
                assert np.all(np.asarray(lo) >= P.min(axis=0) - CLEARANCE / 5)
                assert np.all(np.asarray(hi) <= P.max(axis=0) + CLEARANCE / 5)
    finally:
        env.close()


def test_bad_arguments_are_rejected():
    with pytest.raises(ValueError, match="render_mode"):
        BinPickEnv(render_mode="human")
    with pytest.raises(ValueError, match="shapes"):
        BinPickEnv(shapes=("torus",))
    with pytest.raises(ValueError, match="channels"):
        BinPickEnv(channels=("normals",))
    with pytest.raises(ValueError, match="channels"):
        BinPickEnv(channels="depth")
    with pytest.raises(ValueError, match="obs_size"):
        BinPickEnv(obs_size=(8, 8))
    env = BinPickEnv(width=32, height=24, n_objects=1, settle_steps=10)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(np.array([0.4, 0.0]))
    env.close()


def test_building_the_env_and_exiting_prints_no_banner_and_no_exit_exception():
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    code = ("import numpy as np, gymnasium as gym, envs\n"
            "from envs.bin_pick import BinPickEnv\n"
            "e = BinPickEnv(obs_size=(32, 24), n_objects=1, settle_steps=10)\n"
            "e.reset(seed=0); e.reset(seed=1); e.step(e.action_space.sample()); e.close()\n"
            "g = gym.make('robosphere/BinPick-v0', obs_size=(32, 24), n_objects=1,"
            " settle_steps=10)\n"
            "g.reset(seed=0)\n"                      # left open: the interpreter's exit closes it
            "print('done')\n")
    res = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": str(root)}, timeout=120)
    out = res.stdout + res.stderr
    assert res.returncode == 0 and "done" in out, out
    for noise in ("argv[0]=", "TypeError", "Exception ignored", "Traceback"):
        assert noise not in out, out
