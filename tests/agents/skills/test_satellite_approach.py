"""The satellite approach: the phases' references and whole missions flown by
:func:`agents.skills.satellite_approach.fly_approach` (docking, determinism, the near camera)."""

import numpy as np
import pytest

from agents.skills import ApproachMission, ApproachPlan, approach_steps, fly_approach, phase_reference


def _fly(method, seed, plan=None, **mission):
    """One mission with the default plan, ``plan``'s and ``mission``'s changes (``dt`` 2 s
    unless given): ``(summary, records)``, the records without their wall-clock fields."""
    plan = ApproachPlan(mission=ApproachMission(**{"dt": 2.0, **mission}), **(plan or {}))
    records = []
    out = fly_approach(plan, method, seed, on_step=records.append)
    return out, [{k: v for k, v in r.items() if not k.startswith("wall")} for r in records]


def test_final_approach_reference_brakes_onto_the_capture_range():
    m = ApproachMission()
    axis = np.array([0.0, -1.0, 0.0])
    d = [np.linalg.norm(phase_reference("final_approach", t, axis, m)[0]) for t in np.arange(0, 2000, 1.0)]
    assert d[0] == pytest.approx(m.inspection_range)
    assert np.all(np.diff(d) <= 1e-12) and min(d) >= m.capture_range
    assert d[-1] == pytest.approx(m.capture_range, abs=1e-3)


def test_ideal_sensor_docks_along_vbar_and_reports_the_summary():
    out, _ = _fly("solvepnp_known_correspondences", 0)
    assert out["docked"] and not out["collision"]
    assert out["closest_approach_m"] >= ApproachMission().keep_out
    assert out["delta_v"] > 0
    assert {"success_rate", "median_rot_err_deg", "median_trans_err_rel", "evaluations", "wall_s",
            "per_phase"} <= set(out)
    assert "inspection" in out["per_phase"] and "final_approach" in out["per_phase"]


def test_evopose_in_the_loop_is_deterministic_for_a_seed():
    small = {"budget": 2000, "frame_budget": 300, "pop_size": 30}
    _, a = _fly("evopose", 1, small, max_time_s=16.0)
    _, b = _fly("evopose", 1, small, max_time_s=16.0)
    assert a == b and len(a) == 8 == approach_steps(ApproachMission(max_time_s=16.0, dt=2.0))


def test_perfect_pose_attitude_guidance_docks_and_position_only_misses_the_port():
    att, _ = _fly("ground_truth", 0, guidance="attitude")
    pos, _ = _fly("ground_truth", 0, guidance="position")
    m = ApproachMission()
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
    out, records = _fly("ground_truth", 1)
    phases = [r["phase"] for r in records]
    assert phases.index("inspection") < phases.index("alignment") < phases.index("final_approach")
    assert phases[-1] == "captured" and out["final_phase"] == "captured"
    assert records[0]["camera"] == "far" and records[-1]["camera"] == "near"
    # the docking axis turns into the port during the final approach
    final = [r for r in records if r["phase"] == "final_approach"]
    assert final[-1]["dock_axis_err_deg"] < 1.0


def test_a_tight_attitude_tolerance_fails_the_contact_on_attitude_only():
    out, _ = _fly("ground_truth", 0, attitude_tolerance_deg=0.01)
    assert out["contact"] and not out["docked"]
    assert out["dock_failure"] == "attitude"


def test_ground_truth_missions_are_deterministic_for_a_seed():
    _, a = _fly("ground_truth", 2, max_time_s=400.0)
    _, b = _fly("ground_truth", 2, max_time_s=400.0)
    assert a == b and len(a) == 200


def test_an_unknown_method_is_refused():
    with pytest.raises(ValueError, match="oracle"):
        fly_approach(ApproachPlan(), "oracle", 0)
