"""Team-mission jobs in the task world: executor, terrain, allocation methods."""

import itertools

import numpy as np
import pytest

from agents.capabilities import robot_from_capabilities
from agents.skill_registry import SkillFigure
from envs.task_world.executors import GridPlanner
from envs.task_world.job_allocation import allocate_jobs, bundle_times, refusal
from envs.task_world.job_mission import JobMissionSetup, job_world, robot_spec, run_job_mission
from envs.task_world.jobs import JobExecutor, JobSpec, SkillOutcome
from envs.task_world.mission_objects import MapSpec
from envs.task_world.robots import RobotSpec
from envs.task_world.team import Leg, Team
from envs.task_world.world import TaskWorld
from negotiation import JobsTask


def _cap(name, pos, *, speed=1.0, skills=(), p=1.0, t=2.0, terrain=("flat",), rough_speed=None, footprint=1.0,
         payload=10.0):
    figs = tuple(SkillFigure(s, p, t, 100) for s in skills)
    return robot_from_capabilities(name, pos, speed, 10.0, terrain=terrain, rough_speed=rough_speed,
                                   sensor_range=4.0, footprint=footprint, payload=payload, skills=figs)


def _job(name, kind, at, **kw):
    d = {"name": name, "kind": kind, "at": list(at), **kw}
    if kind == "inspect":
        d.setdefault("uses", 1)
    return JobsTask([{k: v for k, v in d.items() if k != "after"}]).jobs[0] | {"after": kw.get("after", [])}


def _setup(jobs, caps, *, width=20.0, height=12.0, rough=(), **kw):
    spec, specs = job_world(jobs, width=width, height=height, rough=rough)
    robots = [robot_spec(c) for c in caps]
    phases = [[j["name"] for j in jobs if j["kind"] == k] for k in ("survey", "inspect", "pick", "carry")]
    return JobMissionSetup(spec, jobs, specs, caps, robots, [p for p in phases if p], **kw)


def _fake(p_by_robot, t=2.0):
    def call(i, job, world, rng):
        ok = bool(rng.random() < p_by_robot[i])
        return SkillOutcome(ok, t, "" if ok else "missed")
    return call


# --------------------------------------------------------------------------- executor
def test_skill_attempts_until_the_uses_succeed_and_time_is_their_sum():
    caps = [_cap("a", (2.0, 6.0), skills=("pose_estimation",), p=0.5)]
    jobs = [_job("look", "inspect", (12.0, 6.0), uses=200)]
    setup = _setup(jobs, caps, max_attempts=1000)
    res = run_job_mission(setup, "negotiation", 0, {"pose_estimation": _fake([0.5])})
    (row,) = res.rows
    assert row["ok"] and row["successes"] == 200
    assert row["attempts"] / 200 == pytest.approx(2.0, rel=0.15)          # geometric: 1 / p
    assert res.skill_calls["pose_estimation"]["calls"] == row["attempts"]
    work = row["end_s"] - row["start_s"]
    assert work == pytest.approx(2.0 * row["attempts"], abs=2 * setup.dt * row["attempts"] + 1.0)


def test_a_skill_that_raises_is_a_failed_attempt_not_a_crash():
    caps = [_cap("a", (2.0, 6.0), skills=("pose_estimation",), p=0.9)]

    def boom(i, job, world, rng):
        raise RuntimeError("camera unplugged")

    setup = _setup([_job("look", "inspect", (12.0, 6.0), uses=2)], caps, max_recoveries=0)
    res = run_job_mission(setup, "negotiation", 0, {"pose_estimation": boom})
    (row,) = res.rows
    assert not row["ok"] and row["attempts"] == 3
    assert "RuntimeError: camera unplugged" in row["reason"] and "3 attempts in a row" in row["reason"]
    assert all(a["reason"] == "RuntimeError: camera unplugged" for a in res.attempts)
    assert not res.completed and res.completion_s is None


def test_a_robot_sent_to_a_job_it_cannot_do_finds_out_there_and_the_job_is_reallocated():
    caps = [_cap("blind", (2.0, 6.0)), _cap("eye", (2.0, 3.0), skills=("pose_estimation",), speed=0.5)]
    jobs = [_job("look", "inspect", (12.0, 6.0))]
    setup = _setup(jobs, caps)
    res = run_job_mission(setup, "negotiation", 0, {"pose_estimation": _fake([1.0, 1.0])}, ignore_skills=True)
    first = [r for r in res.rows if r["round"] == 0]
    assert [(r["robot"], r["ok"], r["reason"]) for r in first] == [("blind", False, "lacks pose_estimation")]
    assert first[0]["arrive_s"] > 5.0                                   # it drove there first
    assert res.completed and [r["robot"] for r in res.rows if r["ok"]] == ["eye"]


def test_a_carry_waits_for_its_pick_and_delivers_every_object_to_its_zone():
    caps = [_cap("picker", (2.0, 6.0), skills=("bin_picking",)), _cap("hauler", (4.0, 2.0))]
    jobs = [_job("pick", "pick", (10.0, 6.0), uses=2), _job("carry", "carry", (10.0, 6.0), to=[3.0, 9.0], uses=2,
                                                              mass=2.0, after=["pick"])]
    setup = _setup(jobs, caps)
    res = run_job_mission(setup, "auction", 0, {"bin_picking": _fake([1.0, 0.0])})
    assert res.completed
    rows = {r["job"]: r for r in res.rows}
    assert rows["carry"]["start_s"] >= rows["pick"]["end_s"] - 1e-9
    w = res.samples[-1]
    assert "carry" in w["done"]


def test_a_skipped_prerequisite_makes_its_dependants_skip():
    caps = [_cap("a", (2.0, 6.0), skills=("bin_picking",), p=0.9)]
    jobs = [_job("pick", "pick", (10.0, 6.0), uses=1),
            _job("carry", "carry", (10.0, 6.0), to=[3.0, 9.0], uses=1, mass=1.0, after=["pick"])]
    setup = _setup(jobs, caps, max_attempts=2, max_recoveries=0)
    res = run_job_mission(setup, "negotiation", 0, {"bin_picking": _fake([0.0])})
    reasons = {r["job"]: r["reason"] for r in res.rows}
    assert reasons["carry"] == "prerequisite not done: pick"
    assert reasons["pick"].startswith("bin_picking failed 2 attempts in a row")


def test_a_robot_gives_up_after_a_run_of_failures_its_own_rate_makes_unlikely():
    from envs.task_world.jobs import attempts_before_giving_up
    for p in (0.05, 0.325, 0.46, 0.76, 0.9, 0.99):
        n = 1
        while (1 - p) ** n > 1e-3:                    # direct loop: the least n with (1-p)^n <= 0.1 %
            n += 1
        assert attempts_before_giving_up(p, 1000) == n
    assert attempts_before_giving_up(0.325, 10) == 10 and attempts_before_giving_up(1.0, 10) == 1
    assert attempts_before_giving_up(0.0, 7) == 7
    with pytest.raises(ValueError, match="success_rate must be in"):
        attempts_before_giving_up(1.5, 10)


# --------------------------------------------------------------------------- terrain
def test_a_robot_that_cannot_cross_rough_terrain_goes_around_it():
    spec = MapSpec(width=20.0, height=12.0, rough=([[8, 0], [10, 0], [10, 9], [8, 9]],))
    r = RobotSpec("w", position=(3.0, 4.0), rough_speed=0.0)
    world = TaskWorld(spec, [r])
    team = Team(world, [GridPlanner(spec, 0.45, rough_factor=np.inf)])
    team.extend(0, [Leg("go", target=np.array([16.0, 4.0]))])
    for _ in range(900):
        if not team.busy().any():
            break
        team.step()
    assert not team.busy().any() and np.linalg.norm(world.pos[0] - [16.0, 4.0]) < 0.5
    assert world.distance_rough[0] == 0.0 and world.distance[0] > 13.0 + 4.0


def test_a_slow_robot_crosses_rough_terrain_at_its_rough_speed():
    spec = MapSpec(width=20.0, height=12.0, rough=([[6, 0], [14, 0], [14, 12], [6, 12]],))
    world = TaskWorld(spec, [RobotSpec("w", position=(3.0, 6.0), speed=1.0, rough_speed=0.25)])
    speeds, on_rough = [], 0.0
    for _ in range(200):
        x = world.pos[0, 0]
        world.step(np.array([1.0]), np.array([0.0]))
        if 6.0 <= x < 14.0:
            on_rough += world.pos[0, 0] - x
        if 6.5 < x < 13.5:
            speeds.append((world.pos[0, 0] - x) / world.dt)
    assert speeds and max(speeds) <= 0.25 + 1e-9 and np.mean(speeds) == pytest.approx(0.25, rel=0.05)
    assert world.distance_rough[0] == pytest.approx(on_rough, rel=1e-9)


def test_rough_terrain_planner_prefers_the_faster_way_round():
    spec = MapSpec(width=20.0, height=12.0, rough=([[8, 0], [10, 0], [10, 9], [8, 9]],))
    slow = GridPlanner(spec, 0.45, rough_factor=10.0)
    fast = GridPlanner(spec, 0.45, rough_factor=1.0)
    d_slow = slow.distance_to((3.0, 4.0), [[16.0, 4.0]])[0]
    d_fast = fast.distance_to((3.0, 4.0), [[16.0, 4.0]])[0]
    assert d_fast == pytest.approx(13.0, abs=1e-6)                  # straight across
    assert 13.0 + 4.0 < d_slow < 13.0 * 10                          # round the end of the strip
    assert not slow.segment_free((3.0, 4.0), (16.0, 4.0))


# --------------------------------------------------------------------------- allocation
def test_refusal_reasons_name_what_is_missing():
    jobs = {j["name"]: j for j in [_job("i", "inspect", (1, 1)), _job("s", "survey", (1, 1), area_m2=4.0,
                                                                        terrain="rough"),
                                   _job("c", "carry", (1, 1), to=[2, 2], mass=5.0)]}
    cap = _cap("r", (0, 0), footprint=0.0, payload=1.0)
    assert refusal(cap, jobs["i"]) == "lacks pose_estimation"
    assert refusal(cap, jobs["i"], ignore_skills=True) is None
    assert refusal(cap, jobs["s"]) == "cannot cross rough terrain"
    assert refusal(cap, jobs["c"]) == "payload 1 kg < 5 kg"


def test_bundle_time_is_travel_plus_work_at_the_robots_speeds():
    task = JobsTask([{"name": "s", "kind": "survey", "at": [4.0, 3.0], "area_m2": 16.0, "terrain": "rough"}])
    cap = _cap("r", (0.0, 0.0), speed=1.0, terrain=("flat", "rough"), rough_speed=0.1, footprint=1.0)
    t, ok = bundle_times(task, cap, np.ones((1, 1), bool), (0.0, 0.0))
    assert ok[0] and t[0] == pytest.approx(5.0 + 16.0 / (0.1 * 1.0))


def test_auction_gives_each_job_to_the_robot_that_finishes_it_first():
    caps = [_cap("west", (0.0, 5.0)), _cap("east", (20.0, 5.0))]
    jobs = [_job("w", "survey", (2.0, 5.0), area_m2=1.0), _job("e", "survey", (18.0, 5.0), area_m2=1.0)]
    plan, unas, _ = allocate_jobs("auction", jobs, [["w", "e"]], list(caps),
                                  [c.position for c in caps], rng=np.random.default_rng(0))
    assert plan == {"west": ["w"], "east": ["e"]} and unas == []


def test_centralized_finds_the_least_makespan_by_brute_force():
    caps = [_cap("a", (0.0, 0.0), speed=1.0), _cap("b", (10.0, 0.0), speed=0.4), _cap("c", (5.0, 8.0), speed=0.7)]
    rng = np.random.default_rng(4)
    jobs = [_job(f"j{k}", "survey", rng.uniform(1, 9, 2), area_m2=float(rng.uniform(1, 6))) for k in range(5)]
    robots = list(caps)
    plan, _, _ = allocate_jobs("centralized", jobs, [[j["name"] for j in jobs]], robots, [c.position for c in caps],
                               rng=rng)
    task = JobsTask([{k: v for k, v in j.items() if k != "after"} for j in jobs])

    def makespan(owner):
        return max(float(bundle_times(task, r, (np.asarray(owner) == k)[None], c.position)[0][0])
                   for k, (r, c) in enumerate(zip(robots, caps)))

    best = min(makespan(o) for o in itertools.product(range(3), repeat=5))
    got = [next(k for k, c in enumerate(caps) if j["name"] in plan[c.name]) for j in jobs]
    assert makespan(got) == pytest.approx(best)


def test_unknown_method_is_refused_with_the_allowed_ones():
    with pytest.raises(ValueError, match="allowed: negotiation, auction, cbba, centralized"):
        allocate_jobs("lottery", [], [], [], [], rng=np.random.default_rng(0))


def test_bad_terrain_and_zones_are_refused_with_what_is_allowed():
    with pytest.raises(ValueError, match="rough region 0 must be >= 3 finite"):
        MapSpec(rough=([[0, 0], [1, 1]],))
    with pytest.raises(ValueError, match="one box per object"):
        MapSpec(objects=[[1, 1, 1.0], [2, 2, 1.0]], object_zones=[[0, 0, 1, 1]])
    with pytest.raises(ValueError, match="x0 < x1"):
        MapSpec(objects=[[1, 1, 1.0]], object_zones=[[2, 0, 1, 1]])
    with pytest.raises(ValueError, match="rough_factor must be >= 1"):
        GridPlanner(MapSpec(), 0.4, rough_factor=0.5)


def test_refusal_is_the_evaluation_reason():
    from envs.task_world.job_allocation import refusal
    from negotiation import JobsTask

    arm = robot_from_capabilities("arm", (0, 0), 0.3, 50.0, sensor_range=2.0, footprint=0.0, payload=3.0)
    job = JobsTask([dict(kind="carry", at=[2, 0], to=[0, 0], mass=5.0, terrain="rough")]).jobs[0]
    assert refusal(arm, job) == "cannot cross rough terrain"
    job = JobsTask([dict(kind="inspect", at=[2, 0], uses=2)]).jobs[0]
    assert refusal(arm, job) == "lacks pose_estimation" and refusal(arm, job, ignore_skills=True) is None
