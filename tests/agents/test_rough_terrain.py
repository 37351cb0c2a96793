"""Per-terrain locomotion figures and the price of rough ground."""

import math

import numpy as np
import pytest

from agents.capabilities import capabilities_from_config, capabilities_record, robot_from_capabilities
from agents.robot import Robot
from agents.utility import PartStats, evaluate_part, sweep_time
from negotiation import JobsTask

BOTH = frozenset({"flat", "rough"})


def _all_to_seat0(task, robot):
    """Time and acceptability of ``robot`` doing every job of ``task``."""
    st = task.part_stats(np.array([[0.5] * task.n_items]), 1, 0, robot.position)
    ev = evaluate_part(robot, st, None)
    return float(ev.time_s[0]), bool(ev.feasible[0]), float(ev.energy_j[0]), st


def _walker(speed, epm, **kw):
    return robot_from_capabilities("w", (0, 0), speed, epm, **kw)


# --- locomotion ---------------------------------------------------------------------------------
def test_a_flat_robot_has_no_rough_speed_and_rough_defaults_to_flat():
    flat = _walker(0.5, 30.0)
    assert flat.rough_speed is None and flat.speed_on("rough") is None and flat.speed_on("flat") == 0.5
    assert flat.terrain == {"flat"} and flat.energy_per_m_on("rough") is None
    both = _walker(0.5, 30.0, terrain=BOTH)
    assert both.speed_on("rough") == 0.5 and both.energy_per_m_on("rough") == pytest.approx(30.0)
    given = _walker(0.5, 30.0, terrain=BOTH, rough_speed=0.2, rough_energy_per_m=45.0)
    assert given.speed_on("rough") == 0.2 and given.energy_per_m_on("rough") == 45.0
    assert given.speed_on("flat") == 0.5 and given.terrain == BOTH


@pytest.mark.parametrize("kw, err, match", [
    (dict(rough_speed=0.0), ValueError, "rough_speed must be a positive finite number"),
    (dict(rough_speed=math.inf), ValueError, "rough_speed must be a positive finite number"),
    (dict(rough_speed=float("nan")), ValueError, "rough_speed"),
    (dict(rough_energy_per_m=-1.0), ValueError, "rough_energy_per_m must be a positive"),
    (dict(rough_speed="fast"), TypeError, "rough_speed must be a number"),
])
def test_bad_rough_figures_are_refused(kw, err, match):
    with pytest.raises(err, match=match):
        _walker(0.5, 30.0, terrain=BOTH, **kw)


def test_a_rough_figure_for_a_robot_that_cannot_cross_rough_is_an_error():
    with pytest.raises(ValueError, match="cannot cross rough terrain"):
        _walker(0.5, 30.0, terrain=["flat"], rough_speed=0.2)
    with pytest.raises(ValueError, match="cannot cross rough terrain"):
        capabilities_from_config(dict(name="a", position=[0, 0], speed=1.0, energy_per_m=5.0,
                                      rough_energy_per_m=9.0))


def test_record_reports_rough_figures_and_passes_rough_speed_to_the_negotiator():
    cap = capabilities_from_config(dict(name="w", position=[0, 0], speed=0.2, energy_per_m=24.0,
                                        terrain=["flat", "rough"], rough_speed=0.15, rough_energy_per_m=30.0))
    loc = capabilities_record(cap)["locomotion"]
    assert loc["rough_speed"] == 0.15 and loc["rough_energy_per_m"] == 30.0 and loc["rough_measured"]
    assert cap.rough_speed == 0.15 and cap.speed_rough == 0.15 and cap.speed == 0.2
    plain = robot_from_capabilities("c", (0, 0), 1.0, 10.0)
    assert plain.rough_speed is None and plain.speed_rough == 1.0
    d = capabilities_record(plain)["locomotion"]
    assert d["rough_speed"] is None and d["rough_energy_per_m"] is None


def test_robot_rough_speed_must_be_positive():
    with pytest.raises(ValueError, match="rough_speed"):
        Robot("a", (0, 0), speed=1.0, rough_speed=-0.1)


# --- pricing ------------------------------------------------------------------------------------
def test_rough_survey_of_16_m2_at_rough_speed_0_1_with_footprint_1_takes_160_s():
    w = robot_from_capabilities("w", (0, 0), 1.0, 10.0, terrain=BOTH, rough_speed=0.1,
                                sensor_range=2.0, footprint=1.0)
    task = JobsTask([dict(kind="survey", at=[0, 0], area_m2=16.0, terrain="rough")])
    t, ok, e, st = _all_to_seat0(task, w)
    assert ok and t == pytest.approx(160.0)
    assert float(st.sweep_m2[0]) == 0.0 and float(st.rough_sweep_m2[0]) == 16.0
    assert e == pytest.approx(w.power * 160.0)                  # energy = power * time, as on flat


def test_rough_carry_prices_its_inner_path_at_rough_speed_and_the_travel_at_flat_speed():
    w = robot_from_capabilities("w", (0, -10), 1.0, 10.0, terrain=BOTH, rough_speed=0.5,
                                sensor_range=2.0, footprint=1.0)
    task = JobsTask([dict(kind="carry", at=[0, 0], to=[3, 4], uses=2, mass=0.5, terrain="rough")])
    t, ok, _, st = _all_to_seat0(task, w)
    # travel 10 m at 1 m/s + (2 * 2 - 1) * 5 m = 15 m at 0.5 m/s
    assert ok and t == pytest.approx(10.0 + 30.0)
    assert float(st.path_m[0]) == pytest.approx(10.0) and float(st.rough_path_m[0]) == pytest.approx(15.0)


def test_mixed_jobs_split_flat_and_rough_work():
    w = robot_from_capabilities("w", (0, 0), 0.5, 10.0, terrain=BOTH, rough_speed=0.25,
                                sensor_range=2.0, footprint=2.0)
    task = JobsTask([dict(kind="survey", at=[0, 0], area_m2=10.0),
                     dict(kind="survey", at=[0, 3], area_m2=4.0, terrain="rough")])
    t, ok, _, _ = _all_to_seat0(task, w)
    assert ok and t == pytest.approx(10.0 / (0.5 * 2.0) + 3.0 / 0.5 + 4.0 / (0.25 * 2.0))   # 10 + 6 + 8


def test_a_walker_without_rough_figures_prices_rough_work_as_flat():
    w = robot_from_capabilities("w", (0, 0), 0.2, 20.0, terrain=BOTH,
                                sensor_range=2.0, footprint=0.5)
    task = JobsTask([dict(kind="survey", at=[2, 0], area_m2=10.0, terrain="rough")])
    assert _all_to_seat0(task, w)[0] == pytest.approx(2 / 0.2 + 10.0 / (0.2 * 0.5))


def test_nothing_changes_when_no_job_is_rough():
    jobs = [dict(kind="survey", at=[2, 0], area_m2=10.0), dict(kind="carry", at=[1, 1], to=[4, 5], uses=2),
            dict(kind="inspect", at=[6, 1])]
    task = JobsTask(jobs)
    st = task.part_stats(np.array([[0.5, 0.5, 0.5]]), 1, 0, (0, 0))
    assert st.rough_path_m is None and st.rough_sweep_m2 is None and st.requires == {}
    a = Robot("a", (0, 0), speed=0.7, sensor_width=0.8, skills=frozenset({"pose_estimation"}))
    b = Robot("a", (0, 0), speed=0.7, sensor_width=0.8, skills=frozenset({"pose_estimation"}), rough_speed=0.01)
    ea, eb = evaluate_part(a, st, None), evaluate_part(b, st, None)
    assert np.array_equal(ea.time_s, eb.time_s) and np.array_equal(ea.utility, eb.utility)
    # tour: carry (1.41 m away, 3 x 5 m inside), inspect (from its exit (4, 5)), then the survey
    path = np.hypot(1, 1) + 15.0 + np.hypot(2, 4) + np.hypot(4, 1)
    assert float(st.path_m[0]) == pytest.approx(path)
    assert float(ea.time_s[0]) == pytest.approx(path / 0.7 + 10.0 / (0.7 * 0.8))


def test_rough_stats_are_priced_in_evaluate_part_directly():
    r = Robot("a", (0, 0), speed=2.0, sensor_width=0.5, power=10.0, rough_speed=0.5)
    one = np.ones(1)
    st = PartStats(dim=one, reward=one, travel_m=one * 4, path_m=one * 2, sweep_m2=one * 3,
                   rough_path_m=one * 1.5, rough_sweep_m2=one * 2.0)
    ev = evaluate_part(r, st)
    expect = 4 / 2 + 2 / 2 + 3 / (2 * 0.5) + 1.5 / 0.5 + 2.0 / (0.5 * 0.5)    # 2 + 1 + 3 + 3 + 8
    assert float(ev.time_s[0]) == pytest.approx(expect) and float(ev.energy_j[0]) == pytest.approx(10 * expect)
    assert float(sweep_time(r, 2.0, speed=0.5)) == pytest.approx(8.0)
    arm = Robot("arm", (0, 0), speed=1.0, has_footprint=False)
    st2 = PartStats(dim=one, reward=one, travel_m=one, path_m=one * 0, sweep_m2=one * 0, rough_sweep_m2=one)
    assert not evaluate_part(arm, st2).feasible[0]           # a rough sweep needs a footprint too
