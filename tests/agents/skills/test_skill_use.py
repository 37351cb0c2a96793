"""Skills called at the moment of use: pose and bin-pick attempts, the relative pose, the arm's
motion time."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import agents.skills.skill_use as skill_use
from agents.skills.arm import HOME_Q, pick_motion_time, quintic_duration, top_down_ik
from agents.skills.skill_use import BinPickUse, PoseUse, SkillAttempt, relative_pose


# ------------------------------------------------------------------------- relative pose
def test_relative_pose_of_a_target_straight_ahead():
    R, t = relative_pose((0.0, 0.0), 0.0, 1.5, (5.0, 0.0, 0.0))
    np.testing.assert_allclose(t, [0.0, 1.5, 5.0], atol=1e-12)   # below the camera: +y (down)
    # the target's +x (its front, facing away) is the camera's forward z; world up is -y
    np.testing.assert_allclose(R @ [1, 0, 0], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(R @ [0, 0, 1], [0, -1, 0], atol=1e-12)
    np.testing.assert_allclose(R @ [0, 1, 0], [-1, 0, 0], atol=1e-12)  # world left is camera -x


def test_relative_pose_follows_the_robot_heading_and_the_target_yaw():
    # robot at (2, 1) heading +y; target 4 m ahead at camera height, 3 m further right is +x
    R, t = relative_pose((2.0, 1.0), np.pi / 2, 1.0, (5.0, 5.0, 1.0), (np.pi / 2, 0.0, 0.0))
    np.testing.assert_allclose(t, [3.0, 0.0, 4.0], atol=1e-12)
    # a target yawed with the robot looks the same as an unyawed one seen from heading 0
    R0, _ = relative_pose((0.0, 0.0), 0.0, 1.0, (4.0, 0.0, 1.0))
    np.testing.assert_allclose(R, R0, atol=1e-12)


# ------------------------------------------------------------------------------- pose use
def test_pose_attempt_on_a_clean_close_cube_succeeds():
    use = PoseUse("cube", noise_px=0.0, missing_rate=0.0, compute_s=0.3)
    R = Rotation.from_euler("xyz", [20, 30, 10], degrees=True).as_matrix()
    a = use.attempt(R, np.array([0.1, -0.1, 4.0]), np.random.default_rng(0))
    assert isinstance(a, SkillAttempt)
    assert a.ok and a.reason == ""
    assert a.detail["rot_err_deg"] < 1.0 and a.detail["trans_err_rel"] < 0.01
    assert a.time_s == 0.3


def test_pose_attempt_behind_the_camera_fails_with_a_reason_and_no_retry():
    use = PoseUse("cube", compute_s=0.3)
    R, t = relative_pose((0.0, 0.0), np.pi, 1.0, (5.0, 0.0, 1.0))   # robot faces away
    a = use.attempt(R, t, np.random.default_rng(0))
    assert not a.ok and "out of view" in a.reason and "behind" in a.reason
    assert a.time_s == 0.0
    assert not use.should_retry(1, a)


def test_pose_attempt_outside_the_image_fails_with_a_reason():
    use = PoseUse("cube")
    a = use.attempt(np.eye(3), np.array([30.0, 0.0, 4.0]), np.random.default_rng(0))
    assert not a.ok and "out of view" in a.reason and "outside the image" in a.reason


def test_an_exception_in_evopose_is_a_failed_attempt(monkeypatch):
    def boom(*args, **kwargs):
        raise RuntimeError("solver exploded")

    monkeypatch.setattr(skill_use, "estimate_pose", boom)
    use = PoseUse("cube", compute_s=0.2, missing_rate=0.0)
    R = Rotation.from_euler("xyz", [20, 30, 10], degrees=True).as_matrix()
    a = use.attempt(R, np.array([0.0, 0.0, 4.0]), np.random.default_rng(0))
    assert not a.ok and "solver exploded" in a.reason and a.time_s == 0.2


def test_pose_attempt_is_deterministic_for_a_seed():
    use = PoseUse("satellite", noise_px=0.5, missing_rate=0.1, budget=3000)
    R = Rotation.from_euler("xyz", [40, -20, 60], degrees=True).as_matrix()
    t = np.array([0.5, 0.2, 25.0])
    assert use.attempt(R, t, np.random.default_rng(7)) == use.attempt(R, t, np.random.default_rng(7))


def test_pose_gives_up_after_max_attempts():
    use = PoseUse("cube", max_attempts=3)
    fail = SkillAttempt(False, 0.3, "pose off", {"retryable": True})
    assert use.should_retry(1, fail) and use.should_retry(2, fail)
    assert not use.should_retry(3, fail)
    assert not use.should_retry(1, SkillAttempt(True, 0.3))


# ----------------------------------------------------------------------------- arm timing
def test_quintic_duration_is_the_speed_limited_closed_form():
    q0 = np.zeros(5)
    q1 = np.array([0.2, -1.2, 0.5, 0.0, 0.1])
    assert quintic_duration(q0, q1, 1.0) == pytest.approx(1.875 * 1.2)
    speeds = np.array([1.0, 2.0, 0.25, 1.0, 1.0])          # joint 3 is the slow one now
    assert quintic_duration(q0, q1, speeds) == pytest.approx(1.875 * 0.5 / 0.25)
    assert quintic_duration(q0, q0 + 1e-3, 1.0, min_duration=0.25) == 0.25
    with pytest.raises(ValueError, match="max_speed"):
        quintic_duration(q0, q1, 0.0)


def test_quintic_duration_keeps_the_sampled_trajectory_within_the_speed_limit():
    from agents.skills.arm import joint_trajectory

    q0, q1 = np.zeros(5), np.array([0.0, 1.0, -0.6, 0.3, 0.0])
    T = quintic_duration(q0, q1, 1.0, min_duration=0.0)
    dt = 1e-3
    v = np.abs(np.diff(joint_trajectory(q0, q1, T, dt), axis=0)) / (T / np.ceil(T / dt))
    assert v.max() <= 1.0 + 1e-6 and v.max() > 0.999


def test_pick_motion_time_sums_the_pick_sequence():
    p = np.array([0.40, 0.0, 0.02])
    above, grasp, lift = (top_down_ik(p + [0, 0, dz], np.pi / 2).q for dz in (0.10, 0.0, 0.12))
    m = pick_motion_time(above, grasp, lift, HOME_Q, max_speed=1.0, close_s=0.8)
    assert m["home_above"] == pytest.approx(quintic_duration(HOME_Q, above, 1.0))
    assert m["lift_home"] == pytest.approx(quintic_duration(lift, HOME_Q, 1.0))
    assert m["close"] == 0.8
    assert m["total"] == pytest.approx(sum(v for k, v in m.items() if k != "total"))


# --------------------------------------------------------------------------- bin-pick use
@pytest.fixture(scope="module")
def picker():
    return BinPickUse(("cube", "block", "cone"), compute_s=0.5)


def test_bin_pick_attempt_is_deterministic_and_takes_motion_time(picker):
    a = picker.attempt(np.random.default_rng(3), "block", 3)
    b = picker.attempt(np.random.default_rng(3), "block", 3)
    assert a == b
    assert a.detail["shape"] == "block" and len(a.detail["clutter"]) == 3
    # this seed's grasp is reachable, so the arm moves (the pose is off: it misses)
    assert a.detail["motion_s"] > 0 and a.time_s == pytest.approx(0.5 + a.detail["motion_s"])
    assert a.ok == (a.reason == "")


def test_bin_pick_attempts_mostly_succeed(picker):
    shapes = ("cube", "block", "cone")
    att = [picker.attempt(np.random.default_rng(100 + i), shapes[i % 3], 3) for i in range(10)]
    assert sum(a.ok for a in att) >= 5            # measured: see the module docstring
    assert all(a.reason for a in att if not a.ok)
    assert all(a.detail["motion_s"] > 1.0 for a in att if a.ok)


def test_bin_pick_of_an_unknown_shape_is_a_failed_attempt(picker):
    a = picker.attempt(np.random.default_rng(0), "torus", 2)
    assert not a.ok and "torus" in a.reason and a.time_s == 0.5


def test_bin_pick_skill_is_trained_once_per_shape_set():
    a = BinPickUse(("cube", "block", "cone"))
    b = BinPickUse(("cone", "cube", "block"))
    assert a.skill is b.skill
