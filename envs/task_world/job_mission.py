"""One team-mission run in the task world: allocate the jobs with one method, execute, measure.

:func:`job_world` lays the jobs out on a map: a survey's region (its ``region`` box, else a
square of ``area_m2`` centred on ``at``), a carry's objects (``uses`` objects of ``mass`` kg
around ``at``, inactive until the carry's gate opens, delivered into a 1.5 m box around ``to``),
rough-terrain regions, obstacles. :func:`run_job_mission` allocates with a method of
:mod:`envs.task_world.job_allocation` and runs the :class:`~envs.task_world.jobs.JobExecutor` in
the pymunk world until every robot's queue is empty; jobs that failed or were skipped are
re-allocated from where the robots stand when the round is over (``max_recoveries`` rounds), with
the capabilities now known (a skill-blind allocation learns its robots' skills after round 0).

Physical robots come from the team's :class:`agents.Robot` records (:func:`robot_spec`): top
speed and rough speed from the locomotion (a robot that cannot cross rough terrain has rough speed 0: its planner
keeps it off), footprint sensor width, payload, radius; batteries are not modelled here (a
robot's energy is reported, from its measured energy per metre on flat and rough ground times
the distance it drove on each).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from shapely.geometry import box

from agents.capabilities import skill_blind
from envs.task_world.executors import GridPlanner
from envs.task_world.job_allocation import allocate_jobs, refusal
from envs.task_world.jobs import JobExecutor, JobSpec, SkillCall
from envs.task_world.mission_objects import MapSpec
from envs.task_world.robots import RobotSpec
from envs.task_world.team import Team
from envs.task_world.world import TaskWorld

__all__ = ["JobMissionSetup", "JobMissionResult", "job_world", "robot_spec", "run_job_mission"]

ZONE_M = 1.5
KIND_ORDER = ("survey", "inspect", "pick", "carry")


def robot_spec(robot, *, radius: float = 0.35, comm_range: float = 50.0) -> RobotSpec:
    """The physical body of team member ``robot`` (an :class:`agents.Robot`; see the module
    docstring)."""
    return RobotSpec(name=robot.name, position=tuple(robot.position), speed=robot.speed,
                     rough_speed=float(robot.speed_on("rough") or 0.0), radius=radius,
                     sensor_range=robot.sensor_range,
                     sensor_width=robot.footprint_m if robot.has_footprint else 0.05,
                     payload=robot.payload, battery=float("inf"), comm_range=comm_range, mass=10.0)


def job_world(jobs: list[dict], *, width: float, height: float, obstacles=(), rough=(), cell: float = 0.5,
              view_m: float = 3.0, targets: dict | None = None) -> tuple[MapSpec, list[JobSpec]]:
    """The map and the executor's jobs for ``jobs`` (JobsTask job dicts plus ``after``, and
    optionally ``region`` [x0, y0, x1, y1] for a survey). ``targets``: job name -> inspect target
    description handed to its skill call."""
    objs, zones, specs = [], [], []
    for j in jobs:
        at = np.asarray(j["at"], float)
        region, objects = None, ()
        if j["kind"] == "survey":
            if j.get("region") is not None:
                region = box(*j["region"])
            else:
                h = float(np.sqrt(j["area_m2"])) / 2.0
                region = box(at[0] - h, at[1] - h, at[0] + h, at[1] + h)
            region = region.intersection(box(0, 0, width, height))
        elif j["kind"] == "carry":
            n = int(j["uses"])
            k0 = len(objs)
            for q in range(n):
                a = 2 * np.pi * q / max(n, 1)
                p = at + (0.0 if n == 1 else 0.35) * np.array([np.cos(a), np.sin(a)])
                objs.append([p[0], p[1], max(float(j["mass"]), 1e-3)])
                to = np.asarray(j["to"], float)
                zones.append([to[0] - ZONE_M / 2, to[1] - ZONE_M / 2, to[0] + ZONE_M / 2, to[1] + ZONE_M / 2])
            objects = tuple(range(k0, k0 + n))
        specs.append(JobSpec(name=j["name"], kind=j["kind"], at=at,
                             to=np.asarray(j["to"], float) if j["kind"] == "carry" else None,
                             uses=int(j["uses"]), skill=j.get("skill"), after=tuple(j.get("after", ())),
                             region=region, objects=objects, target=dict((targets or {}).get(j["name"], {})),
                             view_m=view_m))
    spec = MapSpec(width=width, height=height, obstacles=tuple(obstacles), rough=tuple(rough),
                   objects=np.asarray(objs, float).reshape(-1, 3), object_zones=np.asarray(zones, float).reshape(-1, 4),
                   drop_zone=(0.0, 0.0, 1.0, 1.0), cell=cell)
    return spec, specs


@dataclass
class JobMissionSetup:
    """Everything one run needs (m, s): the map and jobs (:func:`job_world`), the team's
    capability records (the truth) and their physical robots, the phases, the limits."""

    spec: MapSpec
    jobs: list[dict]
    job_specs: list[JobSpec]
    team: list                      # agents.Robot, in robot order
    robots: list[RobotSpec]
    phases: list[list[str]]
    max_time_s: float = 1800.0
    dt: float = 0.1
    max_attempts: int = 30
    max_recoveries: int = 3
    max_rounds: int = 200
    cbba_lambda: float = 0.95
    cbba_tau_s: float = 60.0
    record_every_s: float = 2.0


@dataclass
class JobMissionResult:
    method: str
    ignore_skills: bool
    completed: bool
    completion_s: float | None
    rounds: int
    rows: list[dict]
    allocations: list[dict]
    unassignable: dict[str, str]
    failures: list[dict]
    skill_calls: dict[str, dict]
    attempts: list[dict]
    timeline: dict[str, list]
    samples: list[dict]
    energy_j: dict[str, float]
    distance_m: dict[str, float]
    plan: dict[str, list[str]]
    frames: list = field(default_factory=list)


def run_job_mission(setup: JobMissionSetup, method: str, seed: int, skill_calls: dict[str, SkillCall], *,
                    ignore_skills: bool = False, frame_every_s: float | None = None) -> JobMissionResult:
    """Allocate with ``method`` (skills ignored by the allocator in the first round when asked)
    and execute in the task world until every queue is empty or ``max_time_s``."""
    from envs.task_world.render import render_frame

    rng = np.random.default_rng([seed, 11])
    world = TaskWorld(setup.spec, setup.robots, dt=setup.dt)
    planners = []
    for r in setup.robots:
        rs = r.rough_top_speed
        planners.append(GridPlanner(setup.spec, r.radius + 0.1,
                                    rough_factor=np.inf if rs <= 0 else max(r.speed / rs, 1.0)))
    team = Team(world, planners)
    byname = {j["name"]: j for j in setup.jobs}
    caps = setup.team

    def can_do(i: int, job: JobSpec) -> str | None:
        return refusal(caps[i], byname[job.name])

    def rate(i: int, skill: str) -> float:
        f = caps[i].figure(skill)
        return 0.0 if f is None else f.success_rate

    ex = JobExecutor(world, team, setup.job_specs, can_do=can_do, skill_calls=skill_calls, rng=rng,
                     max_attempts=setup.max_attempts, success_rate=rate)
    names = world.names
    todo = [j["name"] for j in setup.jobs]
    allocations, first_plan = [], None
    unassignable: dict[str, str] = {}
    samples: list[dict] = []
    frames = [render_frame(world, rays=False)] if frame_every_s else []
    next_frame = frame_every_s or np.inf
    next_sample = 0.0
    rnd = 0
    max_steps = int(np.ceil(setup.max_time_s / setup.dt))
    steps = 0

    def sample() -> dict:
        return {"t": round(world.time, 6),
                "pos": {n: [round(float(world.pos[i, 0]), 3), round(float(world.pos[i, 1]), 3)]
                        for i, n in enumerate(names)},
                "done": sorted(k for k, v in ex.status.items() if v == "done")}

    while todo and rnd <= setup.max_recoveries and steps < max_steps:
        view = [replace_position(skill_blind(c) if ignore_skills and rnd == 0 else c, world.pos[i])
                for i, c in enumerate(caps)]
        jobs = [byname[n] for n in todo]
        plan, unas, info = allocate_jobs(method, jobs, setup.phases, view, world.pos.copy(), rng=rng,
                                         horizon_s=max(setup.max_time_s - world.time, setup.dt),
                                         max_rounds=setup.max_rounds, cbba_lambda=setup.cbba_lambda,
                                         cbba_tau_s=setup.cbba_tau_s)
        for n in unas:
            why = {c.name: refusal(c, byname[n], ignore_skills=ignore_skills and rnd == 0) for c in caps}
            unassignable[n] = "; ".join(f"{k}: {v}" for k, v in why.items() if v) or "no robot accepts it"
        for rec in info:
            allocations.append({"type": "allocation", "method": method, "round": rnd, **rec})
        if first_plan is None:
            first_plan = {k: list(v) for k, v in plan.items()}
        if not any(plan.values()):
            break
        for n in todo:
            ex.status.pop(n, None)
        ex.round = rnd
        for i, n in enumerate(names):
            if plan.get(n):
                ex.assign(i, plan[n])
        while ex.busy() and steps < max_steps:
            if world.time >= next_sample - 1e-9:
                samples.append(sample())
                next_sample += setup.record_every_s
            ex.step()
            steps += 1
            if world.time >= next_frame - 1e-9:
                frames.append(render_frame(world, rays=False))
                next_frame += frame_every_s
        todo = [n for n in todo if ex.status.get(n) != "done" and n not in unassignable]
        rnd += 1
    samples.append(sample())
    complete = all(ex.status.get(j["name"]) == "done" for j in setup.jobs)
    energy = {}
    for i, c in enumerate(caps):
        e_rough = c.rough_energy_per_m or c.energy_per_m
        d_r = float(world.distance_rough[i])
        energy[c.name] = float(c.energy_per_m * (world.distance[i] - d_r) + e_rough * d_r)
    stats = {k: {"calls": v["calls"], "successes": v["successes"], "time_s": round(v["time_s"], 6)}
             for k, v in ex.skill_stats.items()}
    return JobMissionResult(
        method=method, ignore_skills=ignore_skills, completed=complete,
        completion_s=round(max(ex.done_at.values()), 6) if complete and ex.done_at else None,
        rounds=rnd, rows=ex.rows, allocations=allocations, unassignable=unassignable,
        failures=[{"robot": r["robot"], "job": r["job"], "round": r["round"], "reason": r["reason"]}
                  for r in ex.rows if not r["ok"]],
        skill_calls=stats, attempts=ex.attempts,
        timeline={n: [[lab, job, round(a, 6), round(b, 6)] for lab, job, a, b in ex.timeline[i]]
                  for i, n in enumerate(names)},
        samples=samples, energy_j=energy, distance_m={n: float(world.distance[i]) for i, n in enumerate(names)},
        plan=first_plan or {}, frames=frames)


def replace_position(robot, pos):
    """The allocator's robot placed at ``pos`` (m)."""
    from dataclasses import replace

    return replace(robot, position=(float(pos[0]), float(pos[1])))
