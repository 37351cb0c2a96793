"""The satellite kind's simulation: CW relative motion, torque-free tumbling, camera, docking."""

import numpy as np
import pytest
from pydantic import ValidationError
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from agents.skills.evopose_problem import make_intrinsics, project, chromosome_from_pose
from agents.skills.evopose_scenes import make_model
from agents.skills.evopose_scenes import rotation_error_deg, symmetry_rotations
from experiments.kinds._satellite_sim import (
    AlphaBeta,
    AttitudeFilter,
    TumblingBody,
    angle_between_deg,
    camera_rotation,
    cw_accel,
    cw_stm,
    docking_attitude_error_deg,
    facing_port,
    great_circle,
    mean_motion,
    phase_reference,
    render_corners,
    slew,
    synchronised_reference,
)
from experiments.kinds.satellite import Mission, SatelliteConfig, run
from experiments.runlog import SeedLog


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


def test_final_approach_reference_brakes_onto_the_capture_range():
    m = Mission()
    axis = np.array([0.0, -1.0, 0.0])
    d = [np.linalg.norm(phase_reference("final_approach", t, axis, m)[0]) for t in np.arange(0, 2000, 1.0)]
    assert d[0] == pytest.approx(m.inspection_range)
    assert np.all(np.diff(d) <= 1e-12) and min(d) >= m.capture_range
    assert d[-1] == pytest.approx(m.capture_range, abs=1e-3)


def test_ideal_sensor_docks_along_vbar_and_reports_the_summary():
    cfg = SatelliteConfig(methods=["solvepnp_known_correspondences"], mission={"dt": 2.0})
    out = run(cfg, 0, SeedLog(None, 0))["solvepnp_known_correspondences"]
    assert out["docked"] and not out["collision"]
    assert out["closest_approach_m"] >= cfg.mission.keep_out
    assert out["delta_v"] > 0
    assert {"success_rate", "median_rot_err_deg", "median_trans_err_rel", "evaluations", "wall_s",
            "per_phase"} <= set(out)
    assert "inspection" in out["per_phase"] and "final_approach" in out["per_phase"]


def test_evopose_in_the_loop_is_deterministic_for_a_seed():
    cfg = SatelliteConfig(methods=["evopose"], budget=2000, frame_budget=300, pop_size=30,
                          mission={"max_time_s": 16.0, "dt": 2.0})
    a, b = SeedLog(None, 1), SeedLog(None, 1)
    run(cfg, 1, a)
    run(cfg, 1, b)
    strip = lambda recs: [{k: v for k, v in r.items() if not k.startswith("wall")} for r in recs]  # noqa: E731
    assert strip(a.records) == strip(b.records) and len(a.records) == 8


@pytest.mark.parametrize("patch", [
    {"mission": {"capture_range": 1.0}},  # inside the keep-out sphere
    {"target": {"inertia": [1.0, -2.0, 3.0]}},
    {"camera": {"sun": [0.0, 0.0, 0.0]}},
    {"chaser": {"start": [1.0, 2.0]}},
    {"budget": 50},
])
def test_bad_satellite_configs_rejected(patch):
    with pytest.raises(ValidationError):
        SatelliteConfig(**patch)


# ------------------------------------------------------------------ attitude-aware docking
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


def _unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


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


def _gt_config(guidance, **mission):
    return SatelliteConfig(methods=["ground_truth"], mission={"dt": 2.0, "guidance": guidance, **mission})


def test_perfect_pose_attitude_guidance_docks_and_position_only_misses_the_port():
    att = run(_gt_config("attitude"), 0, SeedLog(None, 0))["ground_truth"]
    pos = run(_gt_config("position"), 0, SeedLog(None, 0))["ground_truth"]
    m = _gt_config("attitude").mission
    assert att["docked"] and att["contact"] and att["dock_failure"] == "" and not att["collision"]
    assert att["attitude_error_deg"] <= m.attitude_tolerance_deg
    assert att["contact_position_error_m"] <= m.capture_tolerance and att["contact_speed_m_s"] <= m.capture_speed
    # the tumbling target's port is nowhere near the LVLH axis the old guidance flies down
    assert pos["contact"] and not pos["docked"]
    assert pos["attitude_error_deg"] > m.attitude_tolerance_deg and "attitude" in pos["dock_failure"]
    assert pos["port_estimate_error_deg"] is None and att["port_estimate_error_deg"] < 1.0
    assert {"docked", "attitude_error_deg", "contact_position_error_m", "contact_lateral_m",
            "contact_range_error_m", "contact_speed_m_s", "position_estimate_error_m", "guidance",
            "duration_s"} <= set(att)


def test_attitude_guidance_phases_and_the_near_camera():
    log = SeedLog(None, 1)
    out = run(_gt_config("attitude"), 1, log)["ground_truth"]
    phases = [r["phase"] for r in log.records]
    assert phases.index("inspection") < phases.index("alignment") < phases.index("final_approach")
    assert phases[-1] == "captured" and out["final_phase"] == "captured"
    assert log.records[0]["camera"] == "far" and log.records[-1]["camera"] == "near"
    # the docking axis turns into the port during the final approach
    final = [r for r in log.records if r["phase"] == "final_approach"]
    assert final[-1]["dock_axis_err_deg"] < 1.0


def test_a_tight_attitude_tolerance_fails_the_contact_on_attitude_only():
    out = run(_gt_config("attitude", attitude_tolerance_deg=0.01), 0, SeedLog(None, 0))["ground_truth"]
    assert out["contact"] and not out["docked"]
    assert out["dock_failure"] == "attitude"


def test_ground_truth_missions_are_deterministic_for_a_seed():
    cfg = _gt_config("attitude", max_time_s=400.0)
    a, b = SeedLog(None, 2), SeedLog(None, 2)
    run(cfg, 2, a)
    run(cfg, 2, b)
    strip = lambda recs: [{k: v for k, v in r.items() if not k.startswith("wall")} for r in recs]  # noqa: E731
    assert strip(a.records) == strip(b.records) and len(a.records) == 200


@pytest.mark.parametrize("patch, key", [
    ({"mission": {"attitude_tolerance_deg": 0.0}}, "mission.attitude_tolerance_deg"),
    ({"mission": {"attitude_tolerance_deg": 120.0}}, "mission.attitude_tolerance_deg"),
    ({"mission": {"guidance": "vision"}}, "mission.guidance"),
    ({"mission": {"align_rate_deg_s": -1.0}}, "mission.align_rate_deg_s"),
    ({"chaser": {"slew_rate_deg_s": 0.0}}, "chaser.slew_rate_deg_s"),
    ({"chaser": {"dock_bandwidth": 2.0}}, "chaser.dock_bandwidth"),
    ({"camera": {"near_focal_px": -300.0}}, "camera.near_focal_px"),
    ({"camera": {"near_range_m": -1.0}}, "camera.near_range_m"),
    ({"methods": ["ground_truth", "oracle"]}, "methods"),
])
def test_bad_docking_values_rejected_naming_the_key(patch, key):
    with pytest.raises(ValueError, match=key.replace(".", r"\.")):
        SatelliteConfig(**patch)
