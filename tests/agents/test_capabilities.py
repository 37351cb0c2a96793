"""Capabilities as data: measured skill figures, the registry, expected-retry pricing, refusals."""

import json
import math

import numpy as np
import pytest

from agents import (Robot, capabilities_from_config, capabilities_record, evaluate_part, robot_from_capabilities,
                    skill_blind)
from agents.skill_registry import (BUNDLED_FIGURES, SKILLS, MissingRunError, SkillFigure, SkillSpec,
                                   figure_from_run, figure_from_summary, load_figures_file, register_skill,
                                   resolve_figure, skill_spec)
from negotiation import JobsTask, TargetPointsTask, negotiate


def _pose_run(tmp_path, success=0.8, wall=0.5, n=10, name="pose-run"):
    d = tmp_path / name
    d.mkdir()
    (d / "config.toml").write_text('kind = "pose"\nseeds = [0]\n')
    (d / "summary.json").write_text(json.dumps({"static": {"evopose": {"success_rate": success, "wall_s": wall,
                                                                        "n": n}}}))
    return d


def _binpick_run(tmp_path, attempts=10, successes=7, mean=7.5, name="binpick-run"):
    d = tmp_path / name
    d.mkdir()
    (d / "config.toml").write_text('kind = "binpick"\n')
    (d / "summary.json").write_text(json.dumps({"skill": {"attempts": attempts, "successes": successes,
                                                          "mean_pick_s": mean}}))
    return d


def _one_point_time(robot, task):
    st = task.part_stats(np.array([[0.5] * task.n_items]), 1, 0, robot.position)
    ev = evaluate_part(robot, st, None)
    return float(ev.time_s[0]), bool(ev.feasible[0])


# --- figures come from measured runs ---------------------------------------------------------
def test_pose_figure_is_read_from_a_pose_run_directory(tmp_path):
    f = figure_from_run("pose_estimation", _pose_run(tmp_path, 0.8, 0.5, 10))
    assert (f.success_rate, f.time_per_use_s, f.trials) == (0.8, 0.5, 10)
    assert dict(f.source)["kind"] == "pose"


def test_binpick_figure_is_the_skill_record_of_a_binpick_run(tmp_path):
    f = figure_from_run("bin_picking", _binpick_run(tmp_path, 8, 2, 6.0))
    assert f.success_rate == pytest.approx(0.25) and f.time_per_use_s == 6.0 and f.trials == 8


def test_a_changed_measured_figure_changes_the_price(tmp_path):
    task = TargetPointsTask([[3.0, 4.0]], skill="pose_estimation", uses_per_point=4)
    times = []
    for k, p in enumerate((0.8, 0.4)):
        fig = resolve_figure("pose_estimation", {"run": str(_pose_run(tmp_path, p, 0.5, 10, f"r{k}"))})
        cap = capabilities_from_config(dict(name="a", position=[0, 0], speed=1.0, energy_per_m=10.0,
                                            skills=["pose_estimation"],
                                            skill_figures={"pose_estimation": {"run": dict(fig.source)["run"]}}))
        times.append(_one_point_time(cap, task)[0])
    # 5 m of travel + 4 uses * 0.5 s / p: 7.5 s at p = 0.8, 10 s at p = 0.4
    assert times == pytest.approx([5 + 4 * 0.5 / 0.8, 5 + 4 * 0.5 / 0.4])


def test_multi_seed_summary_averages_weighted_by_trials():
    s = {"per_seed": {"0": {"static": {"evopose": {"success_rate": 1.0, "wall_s": 1.0, "n": 30}}},
                      "1": {"static": {"evopose": {"success_rate": 0.0, "wall_s": 3.0, "n": 10}}}}}
    f = figure_from_summary("pose_estimation", s)
    assert f.success_rate == pytest.approx(0.75) and f.time_per_use_s == pytest.approx(1.5) and f.trials == 40


def test_run_of_the_wrong_kind_is_rejected(tmp_path):
    d = _binpick_run(tmp_path)
    with pytest.raises(ValueError, match="measured by kind 'pose'"):
        figure_from_run("pose_estimation", d)


def test_missing_run_directory_or_summary_gives_a_clear_error(tmp_path):
    with pytest.raises(MissingRunError, match="does not exist"):
        figure_from_run("bin_picking", tmp_path / "nope")
    (tmp_path / "unfinished").mkdir()
    with pytest.raises(ValueError, match="summary.json"):
        figure_from_run("bin_picking", tmp_path / "unfinished")


def test_bundled_figures_were_read_from_runs_of_each_skills_kind():
    data = json.loads(BUNDLED_FIGURES.read_text())
    assert data["produced_by"], "the bundled figures must say how they were produced"
    figs = load_figures_file(BUNDLED_FIGURES)
    assert {"pose_estimation", "bin_picking"} <= set(figs)
    for skill, variants in data["skills"].items():
        for var, f in variants.items():
            assert f["source"]["kind"] == SKILLS[skill].kind
            assert json.loads(f["source"]["config"])["kind"] == SKILLS[skill].kind
            assert f["trials"] > 0 and 0 <= f["success_rate"] <= 1
            assert figs[skill][var].success_rate == f["success_rate"]


def test_capabilities_from_config_takes_figures_from_the_bundled_file_not_the_config():
    cap = capabilities_from_config(dict(name="a", position=[0, 0], speed=1.0, energy_per_m=10.0,
                                        skills=["bin_picking"], skill_figures={"bin_picking": "coarse"}))
    assert cap.figure("bin_picking") == load_figures_file(BUNDLED_FIGURES)["bin_picking"]["coarse"]


# --- pricing: retries, refusals ----------------------------------------------------------------
def test_expected_retries_are_priced_as_time_over_success_rate():
    fig = SkillFigure("bin_picking", 0.25, 3.0, 20)
    r = Robot("a", (0, 0), speed=2.0, figures=(fig,))
    task = JobsTask([dict(kind="pick", at=[6.0, 8.0], uses=5)])
    t, ok = _one_point_time(r, task)
    assert ok
    assert t == pytest.approx(10.0 / 2.0 + 5 * 3.0 / 0.25)      # travel + uses * t / p (geometric mean 1/p)
    # the same robot with a certain skill pays only the attempts it needs
    t1, _ = _one_point_time(Robot("a", (0, 0), speed=2.0, figures=(SkillFigure("bin_picking", 1.0, 3.0),)), task)
    assert t - t1 == pytest.approx(5 * 3.0 * (1 / 0.25 - 1))


def test_foraging_with_a_skill_prices_one_use_per_object():
    fig = SkillFigure("bin_picking", 0.5, 2.0, 10)
    r = Robot("a", (0, 0), speed=1.0, figures=(fig,))
    from negotiation import ForagingTask
    task = ForagingTask([[3, 4, 10], [0, 1, 10]], skill="bin_picking")
    t, ok = _one_point_time(r, task)
    assert ok and t == pytest.approx(2 * 5 + 2 * 1 + 2 * 2.0 / 0.5)


def test_a_robot_without_the_needed_skill_refuses_the_part():
    task = JobsTask([dict(kind="inspect", at=[1, 1], uses=2)])
    assert not _one_point_time(Robot("a", (0, 0), speed=1.0), task)[1]
    never = Robot("b", (0, 0), speed=1.0, figures=(SkillFigure("pose_estimation", 0.0, 1.0, 5),))
    assert not _one_point_time(never, task)[1]


def test_mapping_needs_a_footprint_and_rough_terrain_needs_a_walker():
    arm = robot_from_capabilities("arm", (0, 0), 0.3, 50.0, sensor_range=2.0, footprint=0.0, payload=3.0)
    walker = robot_from_capabilities("w", (0, 0), 0.2, 20.0, sensor_range=2.0, footprint=0.5,
                                     terrain=("flat", "rough"))
    survey = JobsTask([dict(kind="survey", at=[2, 0], area_m2=10.0)])
    rough = JobsTask([dict(kind="carry", at=[2, 0], to=[0, 0], mass=0.5, terrain="rough")])
    assert not _one_point_time(arm, survey)[1]
    t, ok = _one_point_time(walker, survey)
    assert ok and t == pytest.approx(2 / 0.2 + 10.0 / (0.2 * 0.5))
    assert not _one_point_time(arm, rough)[1] and _one_point_time(walker, rough)[1]


def test_ignoring_skills_prices_every_skill_as_free_and_certain():
    cap = capabilities_from_config(dict(name="a", position=[0, 0], speed=1.0, energy_per_m=10.0))
    task = JobsTask([dict(kind="pick", at=[3, 4], uses=3)])
    assert not _one_point_time(cap, task)[1]
    t, ok = _one_point_time(skill_blind(cap), task)
    assert ok and t == pytest.approx(5.0)


def test_energy_per_metre_becomes_the_robots_power():
    r = robot_from_capabilities("a", (0, 0), 0.5, 40.0)
    assert r.power == pytest.approx(20.0) and r.energy_per_m == pytest.approx(40.0)
    ev = evaluate_part(r, TargetPointsTask([[6, 8]]).part_stats(np.array([[0.5]]), 1, 0, (0, 0)), None)
    assert float(ev.energy_j[0]) == pytest.approx(40.0 * 10.0)


# --- removing a skill moves the parts that need it -------------------------------------------
def _inspectors(skills_a):
    fig = SkillFigure("pose_estimation", 0.5, 1.0, 10)
    a = robot_from_capabilities("a", (0.0, 0.0), 1.0, 10.0, skills=skills_a)
    b = robot_from_capabilities("b", (20.0, 0.0), 1.0, 10.0, skills=(fig,))
    return a, b


def test_removing_a_skill_moves_the_parts_that_need_it_to_another_robot():
    task = TargetPointsTask([[1, 0], [2, 0], [18, 0], [19, 0]], value_per_point=200.0, skill="pose_estimation",
                            uses_per_point=3)
    a, b = _inspectors((SkillFigure("pose_estimation", 0.5, 1.0, 10),))
    res = negotiate(task, [a, b], rng=0)
    assert res.agreed and res.allocation["a"]            # with the skill, a takes the points near it
    res2 = negotiate(task, [a.without_skill("pose_estimation"), b], rng=0)
    assert res2.agreed and res2.allocation["a"] == [] and res2.allocation["b"] == [0, 1, 2, 3]


# --- registry: a new skill plugs in without negotiation code ---------------------------------
def test_a_newly_registered_skill_is_priced_by_the_unchanged_tasks(tmp_path):
    spec = register_skill(SkillSpec("welding", "weld", lambda s: (s["rate"], s["seam_s"], s["n"])))
    try:
        d = tmp_path / "weld-run"
        d.mkdir()
        (d / "config.toml").write_text('kind = "weld"\n')
        (d / "summary.json").write_text(json.dumps({"rate": 0.5, "seam_s": 4.0, "n": 6}))
        cap = capabilities_from_config(dict(name="w", position=[0, 0], speed=1.0, energy_per_m=5.0,
                                            skills=["welding"], skill_figures={"welding": {"run": str(d)}}))
        task = JobsTask([dict(kind="inspect", skill="welding", at=[0, 3], uses=2)])
        t, ok = _one_point_time(cap, task)
        assert ok and t == pytest.approx(3.0 + 2 * 4.0 / 0.5)
        assert spec.name in SKILLS
    finally:
        SKILLS.pop("welding")


# --- bad input ---------------------------------------------------------------------------------
def test_unknown_skill_names_give_clear_errors():
    with pytest.raises(ValueError, match="unknown skill 'teleport'.*registered skills"):
        capabilities_from_config(dict(name="a", position=[0, 0], speed=1.0, energy_per_m=1.0, skills=["teleport"]))
    with pytest.raises(ValueError, match="unknown skill"):
        JobsTask([dict(kind="inspect", at=[0, 0], skill="teleport")])
    with pytest.raises(ValueError, match="unknown skill"):
        TargetPointsTask([[0, 0]], skill="teleport")
    with pytest.raises(ValueError, match="no measured variant 'shiny'; available"):
        resolve_figure("bin_picking", "shiny")
    with pytest.raises(ValueError, match="already registered"):
        register_skill(skill_spec("bin_picking"))


def test_bad_capability_values_are_rejected():
    with pytest.raises(ValueError, match="speed"):
        robot_from_capabilities("a", (0, 0), 0.0, 1.0)
    with pytest.raises(ValueError, match="unknown terrain 'lava'"):
        robot_from_capabilities("a", (0, 0), 1.0, 1.0, terrain=["lava"])
    with pytest.raises(ValueError, match="success_rate must be in"):
        SkillFigure("bin_picking", 1.5, 1.0)
    with pytest.raises(ValueError, match="unknown key"):
        capabilities_from_config(dict(name="a", position=[0, 0], speed=1.0, energy_per_m=1.0, colour="red"))
    with pytest.raises(ValueError, match="has no skill 'bin_picking'"):
        robot_from_capabilities("a", (0, 0), 1.0, 1.0).without_skill("bin_picking")
    with pytest.raises(ValueError, match="unknown kind"):
        JobsTask([dict(kind="dance", at=[0, 0])])
    assert math.isinf(robot_from_capabilities("a", (0, 0), 1.0, 1.0).payload)


def test_jobs_tour_goes_nearest_entry_first_and_adds_the_carry_round_trips():
    task = JobsTask([dict(kind="carry", at=[10.0, 0.0], to=[0.0, 0.0], uses=2, mass=1.0),
                     dict(kind="survey", at=[3.0, 4.0], area_m2=4.0)])
    r = Robot("a", (0.0, 0.0), speed=1.0, sensor_width=2.0)
    st = task.part_stats(np.array([[0.5, 0.5]]), 1, 0, r.position)
    # by hand: start -> survey (5 m, nearest), survey -> carry pick-up (|(10,0)-(3,4)|), then
    # 3 legs of 10 m (there and back once, and the last trip to the drop)
    expect = 5.0 + math.hypot(7.0, 4.0) + 3 * 10.0
    assert float(st.path_m[0]) == pytest.approx(expect)
    assert float(st.sweep_m2[0]) == 4.0 and float(st.max_mass[0]) == 1.0
    ev = evaluate_part(r, st, None)
    assert float(ev.time_s[0]) == pytest.approx(expect + 4.0 / 2.0)


def test_an_area_task_gives_nothing_to_a_robot_without_a_footprint_sensor():
    from negotiation import AreaTask
    task = AreaTask([[0, 0], [10, 0], [10, 10], [0, 10]], value_per_m2=10.0)
    arm = robot_from_capabilities("arm", (0.0, 0.0), 0.5, 10.0, sensor_range=2.0, footprint=0.0)
    cam = robot_from_capabilities("cam", (10.0, 10.0), 1.0, 10.0, sensor_range=2.0, footprint=2.0)
    res = negotiate(task, [arm, cam], rng=0)
    assert res.agreed and res.dims["arm"] == pytest.approx(0.0, abs=1e-6)
    assert res.dims["cam"] == pytest.approx(100.0)


# --- the evaluation says why a part is unacceptable ---------------------------------------------
def _reason(robot, task, deadline_s=None):
    st = task.part_stats(np.array([[0.5] * task.n_items]), 1, 0, robot.position)
    ev = evaluate_part(robot, st, deadline_s)
    assert (ev.reason[0] is None) == bool(ev.feasible[0])
    return ev.reason[0]


def test_the_reason_names_the_first_broken_limit():
    arm = robot_from_capabilities("arm", (0, 0), 0.3, 50.0, sensor_range=2.0, footprint=0.0, payload=3.0)
    wheel = robot_from_capabilities("w", (0, 0), 1.0, 20.0, sensor_range=2.0, footprint=1.0, payload=0.0)
    survey = JobsTask([dict(kind="survey", at=[2, 0], area_m2=10.0)])
    rough_survey = JobsTask([dict(kind="survey", at=[2, 0], area_m2=10.0, terrain="rough")])
    heavy = JobsTask([dict(kind="carry", at=[2, 0], to=[0, 0], mass=5.0)])
    pick = JobsTask([dict(kind="pick", at=[1, 1], uses=2)])
    assert _reason(arm, survey) == "no footprint sensor"
    assert _reason(arm, rough_survey) == "cannot cross rough terrain"     # terrain comes first
    assert _reason(arm, heavy) == "payload 3 kg < 5 kg"
    assert _reason(wheel, heavy) == "payload 0 kg < 5 kg"                 # not the 1e-9 stand-in
    assert _reason(wheel, pick) == "lacks bin_picking"
    never = Robot("b", (0, 0), speed=1.0, figures=(SkillFigure("bin_picking", 0.0, 1.0, 5),))
    assert _reason(never, pick) == "bin_picking never succeeds"
    assert _reason(wheel, survey) is None
    assert _reason(skill_blind(wheel), pick) is None
    light = JobsTask([dict(kind="carry", at=[2, 0], to=[0, 0], mass=0.5)])
    assert _reason(Robot("s", (0, 0), speed=0.1), light, deadline_s=5.0).endswith("> deadline 5 s")
    assert _reason(Robot("e", (0, 0), speed=1.0, battery=1.0, power=100.0), light).endswith("> battery 1 J")



# --- one record: the capability view of an agents.Robot ----------------------------------------
def test_capability_builder_and_record_round_trip():
    fig = SkillFigure("bin_picking", 0.5, 2.0, 10)
    r = robot_from_capabilities("w", (1.0, 2.0), 0.25, 40.0, terrain=("flat", "rough"), rough_speed=0.1,
                                rough_energy_per_m=55.0, sensor_range=3.0, footprint=0.0, payload=2.0,
                                skills=(fig,), cost_per_s=0.5, origin={"run": "x"})
    # by hand: power = energy per metre * speed; no footprint -> the range stands in as swath
    assert r.power == pytest.approx(10.0) and r.sensor_width == 3.0 and not r.has_footprint
    assert r.skills == {"terrain:flat", "terrain:rough", "bin_picking"} and r.figure("bin_picking") == fig
    rec = capabilities_record(r)
    assert rec["locomotion"] == {"speed": 0.25, "energy_per_m": pytest.approx(40.0), "terrain": ["flat", "rough"],
                                 "rough_speed": 0.1, "rough_energy_per_m": 55.0, "rough_measured": True}
    assert rec["sensing"] == {"range_m": 3.0, "footprint_m": 0.0} and rec["payload_kg"] == 2.0
    assert rec["battery_j"] == "inf" and rec["origin"] == {"run": "x"} and list(rec["skills"]) == ["bin_picking"]


def test_skill_blind_keeps_everything_but_the_skills():
    fig = SkillFigure("pose_estimation", 0.25, 1.0, 10)
    r = Robot("a", (0, 0), speed=1.0, figures=(fig,), turn_rate=2.0, lane_overlap=0.8, rough_speed=0.3,
              skills=frozenset({"terrain:rough"}))
    b = skill_blind(r)
    assert b.figures == () and set(SKILLS) | {"terrain:rough"} <= b.skills
    assert (b.turn_rate, b.lane_overlap, b.rough_speed, b.speed) == (2.0, 0.8, 0.3, 1.0)


def test_with_figure_replaces_and_without_skill_removes():
    r = Robot("a", (0, 0), speed=1.0, figures=(SkillFigure("bin_picking", 0.5, 2.0, 10),))
    r2 = r.with_figure(SkillFigure("bin_picking", 0.9, 1.0, 20))
    assert r2.figure("bin_picking").success_rate == 0.9 and len(r2.figures) == 1
    r3 = r2.without_skill("bin_picking")
    assert r3.figures == () and "bin_picking" not in r3.skills
    with pytest.raises(ValueError, match="has no skill 'bin_picking'"):
        r3.without_skill("bin_picking")
