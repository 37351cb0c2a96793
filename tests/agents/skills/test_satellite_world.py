"""The satellite world: CW relative motion, torque-free tumbling, the camera, the filters and
the docking geometry (:mod:`agents.skills.satellite_world`)."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from agents.skills import TumblingBody, cw_accel, cw_stm, mean_motion
from agents.skills import camera_rotation, render_corners
from agents.skills import AlphaBeta, AttitudeFilter
from agents.skills import angle_between_deg, docking_attitude_error_deg, facing_port, great_circle, slew
from agents.skills import synchronised_reference
from agents.skills.evopose_problem import chromosome_from_pose, make_intrinsics, project
from agents.skills.evopose_scenes import make_model, rotation_error_deg, symmetry_rotations


def _unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def test_cw_transition_matrix_matches_numerical_integration():
    n = mean_motion(500e3)
    x0 = np.array([10.0, -50.0, 3.0, 0.02, -0.01, 0.005])

    def f(_, s):
        return np.concatenate([s[3:], cw_accel(s[:3], s[3:], n)])

    sol = solve_ivp(f, (0, 600.0), x0, rtol=1e-11, atol=1e-12)
    np.testing.assert_allclose(cw_stm(n, 600.0) @ x0, sol.y[:, -1], rtol=1e-7, atol=1e-7)


def test_mean_motion_gives_the_leo_period():
    assert 2 * np.pi / mean_motion(500e3) == pytest.approx(5677.0, rel=2e-3)  # ~94.6 min


def test_torque_free_body_conserves_energy_and_momentum():
    body = TumblingBody([900.0, 600.0, 1000.0], [0.02, -0.01, 0.015], np.eye(3))
    e0, h0 = body.energy(), body.momentum_lvlh()
    for _ in range(500):
        body.step(0.5)
    assert body.energy() == pytest.approx(e0, rel=1e-6)
    np.testing.assert_allclose(body.momentum_lvlh(), h0, rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(body.R @ body.R.T, np.eye(3), atol=1e-12)


def test_symmetric_spin_about_a_principal_axis_is_steady():
    body = TumblingBody([500.0, 500.0, 800.0], [0.0, 0.0, 0.1], np.eye(3))
    for _ in range(100):
        body.step(0.1)
    np.testing.assert_allclose(body.w, [0.0, 0.0, 0.1], atol=1e-12)
    np.testing.assert_allclose(body.R, Rotation.from_rotvec([0, 0, 1.0]).as_matrix(), atol=1e-9)


def test_a_steady_tumble_turns_by_the_rotation_vector_of_its_rate():
    # a spherical top keeps its body rate: after k steps R = exp(k dt [w]x), by scipy
    w = np.array([0.03, -0.02, 0.05])
    body = TumblingBody([700.0, 700.0, 700.0], w, np.eye(3))
    for _ in range(40):
        body.step(0.5)
    np.testing.assert_allclose(body.R, Rotation.from_rotvec(w * 20.0).as_matrix(), atol=1e-12)


def test_camera_boresight_points_along_the_direction():
    d = np.array([0.3, -2.0, 0.5])
    Rc = camera_rotation(d)
    np.testing.assert_allclose(Rc[:, 2], d / np.linalg.norm(d))
    np.testing.assert_allclose(Rc.T @ Rc, np.eye(3), atol=1e-12)
    assert np.linalg.det(Rc) == pytest.approx(1.0)


def test_rendered_points_are_the_projections_of_their_labelled_corners():
    model = make_model("satellite")
    K = make_intrinsics(800.0, 320.0, 240.0)
    Rt = Rotation.from_euler("xyz", [0.3, 0.5, -0.2]).as_matrix()
    r = np.array([2.0, -30.0, 1.0])
    Rc = camera_rotation(-r)
    pts, labels, R_true, t_true = render_corners(model, Rt, r, Rc, K, (640, 480), np.array([1.0, 0, 0]),
                                                 np.random.default_rng(0), noise_px=0.0, shadow_drop=0.0,
                                                 glints=3.0)
    uv = project(chromosome_from_pose(R_true, t_true), model.points, K)[0][0]
    real = labels >= 0
    assert real.sum() >= 8
    np.testing.assert_allclose(pts[real], uv[labels[real]], atol=1e-9)
    # the target centre is on the boresight
    np.testing.assert_allclose(t_true[:2], 0.0, atol=1e-9)
    assert t_true[2] == pytest.approx(np.linalg.norm(r))


def test_shadows_drop_points():
    model = make_model("satellite")
    K = make_intrinsics(800.0, 320.0, 240.0)
    r = np.array([0.0, -30.0, 0.0])
    args = (model, np.eye(3), r, camera_rotation(-r), K, (640, 480), np.array([0.0, 1.0, 0.0]))
    lit = render_corners(*args, np.random.default_rng(1), noise_px=0, shadow_drop=0.0, glints=0)[0]
    dark = render_corners(*args, np.random.default_rng(1), noise_px=0, shadow_drop=1.0, glints=0)[0]
    assert len(dark) < len(lit)


def test_alpha_beta_locks_only_on_consistent_fixes_and_gates_outliers():
    f = AlphaBeta(lock=3)
    assert not f.offer([0, -50, 0], 1.0)
    assert not f.offer([0, -10, 0], 1.0)  # inconsistent: lock-in restarts
    f.offer([0, -10.1, 0], 1.0)
    assert f.offer([0, -10.2, 0], 1.0) and f.r is not None
    np.testing.assert_allclose(f.v, [0, -0.1, 0], atol=1e-12)
    assert not f.offer([0, 40, 0], 1.0)  # far from the prediction: rejected


def test_alpha_beta_update_and_restart_after_too_many_rejections():
    f = AlphaBeta(lock=2, max_rejects=3)
    f.offer([0.0, -10.0, 0.0], 1.0)
    f.offer([0.0, -10.0, 0.0], 1.0)
    assert f.locked and np.allclose(f.v, 0.0)
    assert f.offer([0.0, -9.0, 0.0], 1.0)  # within the 2 m gate: r += alpha e, v += beta e / dt
    np.testing.assert_allclose(f.r, [0.0, -10.0 + 0.4, 0.0])
    np.testing.assert_allclose(f.v, [0.0, 0.05, 0.0])
    for _ in range(2):
        assert not f.offer([0.0, 30.0, 0.0], 1.0) and f.locked
    assert not f.offer([0.0, 30.0, 0.0], 1.0) and not f.locked  # the third rejection drops it
    assert f.offer([0.0, 30.0, 0.0], 1.0) and f.locked  # the rejected fix started the new lock-in
    np.testing.assert_allclose(f.r, [0.0, 30.0, 0.0])


def test_attitude_filter_drops_its_lock_after_too_many_rejections():
    f = AttitudeFilter(lock=2, max_rejects=2)
    f.offer(np.eye(3), 1.0)
    assert f.offer(np.eye(3), 1.0) and f.locked and f.age == 0.0
    far = Rotation.from_rotvec([0.0, 0.0, np.radians(60)]).as_matrix()
    assert not f.offer(far, 1.0) and f.locked
    assert not f.offer(far, 1.0) and not f.locked
    assert f.offer(far, 1.0) and f.locked  # the rejected fix and this one lock on the new attitude
    np.testing.assert_allclose(f.R, far, atol=1e-12)
    np.testing.assert_allclose(f.w, 0.0, atol=1e-12)


# ------------------------------------------------------------------ docking geometry
def test_docking_attitude_error_of_a_hand_worked_rotation():
    # target turned 30 deg about LVLH z: its +x port points along (cos 30, sin 30, 0)
    R = Rotation.from_euler("z", 30, degrees=True).as_matrix()
    p = facing_port(R, [5.0, 1.0, 0.0])
    np.testing.assert_allclose(p, [np.cos(np.radians(30)), 0.5, 0.0], atol=1e-12)
    # a chaser looking down -x (into the old LVLH axis) is 30 deg off the port axis
    assert docking_attitude_error_deg([-1.0, 0.0, 0.0], p) == pytest.approx(30.0)
    assert docking_attitude_error_deg(-p, p) == pytest.approx(0.0, abs=1e-6)
    # from the other side the -x port faces the chaser; looking along +x is then 30 deg off
    q = facing_port(R, [-5.0, 0.0, 0.0])
    np.testing.assert_allclose(q, -p, atol=1e-12)
    assert docking_attitude_error_deg([1.0, 0.0, 0.0], q) == pytest.approx(30.0)
    # 90 deg about z: the +x port points along +y; a docking axis tilted 10 deg in the x-y plane
    R90 = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    b = [np.sin(np.radians(10)), -np.cos(np.radians(10)), 0.0]
    assert docking_attitude_error_deg(b, facing_port(R90, [0.0, 5.0, 0.0])) == pytest.approx(10.0)


def test_slew_is_rate_limited_and_great_circle_reaches_the_goal():
    a = slew([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], np.radians(10))
    assert angle_between_deg(a, [1.0, 0.0, 0.0]) == pytest.approx(10.0)
    assert angle_between_deg(a, [0.0, 1.0, 0.0]) == pytest.approx(80.0)
    np.testing.assert_allclose(slew([1.0, 0, 0], [1.0, 0.01, 0], 0.1), _unit([1.0, 0.01, 0]))
    u, tan = great_circle([1.0, 0, 0], [0, 0, 1.0], np.radians(30))
    np.testing.assert_allclose(u, [np.cos(np.radians(30)), 0, np.sin(np.radians(30))], atol=1e-12)
    assert np.dot(u, tan) == pytest.approx(0.0, abs=1e-12) and tan[2] > 0
    u, tan = great_circle([1.0, 0, 0], [0, 0, 1.0], np.radians(100))
    np.testing.assert_allclose(u, [0, 0, 1.0]) and np.testing.assert_allclose(tan, 0.0)


def test_synchronised_reference_matches_finite_differences():
    w_b = np.array([0.01, -0.02, 0.015])  # a spherical top: the body rate stays constant
    body = TumblingBody([700.0, 700.0, 700.0], w_b, Rotation.from_euler("xyz", [0.3, -0.2, 1.0]).as_matrix())
    u_b = _unit([1.0, 0.2, -0.1])

    def at(t):
        b = TumblingBody(body.J, w_b, body.R)
        for _ in range(int(round(t / 0.01))):
            b.step(0.01)
        d, dd, ddd = 10.0 - 0.1 * t + 0.01 * t * t, -0.1 + 0.02 * t, 0.02
        return synchronised_reference(d, dd, ddd, b.R, b.R @ w_b, u_b)

    r0, v0, a0 = at(1.0)
    rp, vp, _ = at(1.1)
    rm, vm, _ = at(0.9)
    np.testing.assert_allclose((rp - rm) / 0.2, v0, atol=5e-6)
    np.testing.assert_allclose((vp - vm) / 0.2, a0, atol=5e-6)


def test_attitude_filter_follows_a_tumble_through_symmetric_fixes():
    model = make_model("satellite")
    syms = symmetry_rotations(model.points)
    assert len(syms) == 4  # 180 deg about each body axis: +x and -x faces look alike
    body = TumblingBody([900.0, 600.0, 1000.0], np.radians([0.6, -0.5, 0.5]), np.eye(3))
    f = AttitudeFilter(symmetries=syms)
    rng = np.random.default_rng(3)
    for _ in range(150):
        f.predict(2.0)
        noisy = body.R @ Rotation.from_rotvec(rng.standard_normal(3) * np.radians(0.3)).as_matrix()
        f.offer(noisy @ syms[rng.integers(len(syms))], 2.0)  # each fix on a random symmetric branch
        body.step(2.0)
    f.predict(2.0)
    assert f.locked and f.age <= 2.0
    assert rotation_error_deg(f.R, body.R, syms) < 1.0
    np.testing.assert_allclose(np.degrees(np.linalg.norm(f.rate_lvlh())),
                               np.degrees(np.linalg.norm(body.R @ body.w)), rtol=0.1)
