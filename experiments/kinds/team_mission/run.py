"""One seed of ``team_mission``: build the team, lay out the world, run every method in it."""

from __future__ import annotations

from pathlib import Path
from time import perf_counter as timer

import numpy as np

from experiments.kinds.team_mission.schema import TeamMissionConfig, _genome_path


def build_team(cfg: TeamMissionConfig):
    """The team's :class:`agents.Robot` records, in config order (evolved robots measured here)."""
    from agents.capabilities import capabilities_from_config
    from agents.skill_registry import resolve_figure
    from experiments.evolved import evolved_capabilities

    team = []
    for r in cfg.robots:
        if r.evolved is None:
            d = r.model_dump(exclude={"evolved", "radius"}, exclude_none=True)
            team.append(capabilities_from_config(d))
            continue
        ev = r.evolved
        c = evolved_capabilities(r.name, r.position, run=ev.run, individual=ev.individual,
                                 genome=None if ev.genome is None else _genome_path(ev.genome),
                                 terrain=tuple(r.terrain or ("flat", "rough")), sensor_range=r.sensor_range,
                                 footprint=r.footprint, payload=r.payload, cost_per_s=r.cost_per_s,
                                 seconds=ev.seconds)
        for s in r.skills:
            c = c.with_figure(resolve_figure(s, r.skill_figures.get(s)))
        team.append(c)
    return team


def random_sites(cfg: TeamMissionConfig, seed: int) -> dict[str, tuple[list[float], list[float] | None]]:
    """Job name -> (site, drop point) drawn uniformly in the world from ``seed`` (1 m from the
    walls; a survey's square inside the world). Jobs that share a site in the config (a bin and
    its carry) share the drawn one, and so do carries that share a drop point."""
    rng = np.random.default_rng([seed, 5])
    W, H = cfg.world.width, cfg.world.height
    drawn: dict[tuple, list[float]] = {}

    def draw(key, margin):
        if key not in drawn:
            drawn[key] = [float(rng.uniform(margin, W - margin)), float(rng.uniform(margin, H - margin))]
        return drawn[key]

    out = {}
    for j in cfg.jobs:
        m = 1.0 + (np.sqrt(j.area_m2) / 2.0 if j.kind == "survey" else 0.0)
        at = draw(("at",) + tuple(j.at), m)
        to = draw(("to",) + tuple(j.to), 1.0) if j.to is not None else None
        out[j.name] = (at, to)
    return out


def job_dicts(cfg: TeamMissionConfig, seed: int = 0) -> list[dict]:
    """The jobs as :class:`negotiation.JobsTask` dicts (validated, skills resolved, terrain from
    the world) plus ``after`` and a survey's ``region`` (sites drawn from ``seed`` with
    ``random_layout``)."""
    from negotiation import JobsTask

    sites = random_sites(cfg, seed) if cfg.random_layout else {}
    out = []
    for j in cfg.jobs:
        d = j.model_dump(exclude={"after", "target", "shapes", "region", "terrain"}, exclude_none=True)
        if j.name in sites:
            d["at"], to = sites[j.name]
            if to is not None:
                d["to"] = to
        d["terrain"] = cfg.job_terrain(d["at"], d.get("to"), cfg.survey_box(j, d["at"]) if j.kind == "survey" else None)
        job = JobsTask([d]).jobs[0]
        job["after"] = list(j.after)
        if j.region is not None and j.name not in sites:
            job["region"] = list(j.region)
        out.append(job)
    return out


def build_setup(cfg: TeamMissionConfig, seed: int, team=None):
    """The world, the jobs and the physical team of one seed (inspect targets' attitudes are
    drawn from the seed: the robots do not know them)."""
    from agents.skills.evopose_scenes import make_model
    from envs.task_world.job_mission import JobMissionSetup, job_world, robot_spec

    team = build_team(cfg) if team is None else team
    jobs = job_dicts(cfg, seed)
    rng = np.random.default_rng([seed, 3])
    targets, view = {}, {}
    for j in cfg.jobs:
        if j.kind == "inspect":
            pts = make_model(j.target).points
            size = float(np.linalg.norm(pts[:, None] - pts[None], axis=-1).max())
            targets[j.name] = {"model": j.target, "height": cfg.pose.camera_height,
                               "attitude": [float(a) for a in rng.uniform(-np.pi, np.pi, 3) * [1, 0.5, 1]]}
            view[j.name] = cfg.pose.view_factor * size
        elif j.kind == "pick":
            targets[j.name] = {"shapes": list(j.shapes) if j.shapes else None}
    boxes = [[[b[0], b[1]], [b[2], b[1]], [b[2], b[3]], [b[0], b[3]]] for b in cfg.world.rough]
    obstacles = [[[b[0], b[1]], [b[2], b[1]], [b[2], b[3]], [b[0], b[3]]] for b in cfg.world.obstacles]
    spec, specs = job_world(jobs, width=cfg.world.width, height=cfg.world.height, obstacles=obstacles, rough=boxes,
                            cell=cfg.world.cell, targets=targets)
    for s in specs:
        if s.name in view:
            s.view_m = view[s.name]
    robots = [robot_spec(c, radius=r.radius) for c, r in zip(team, cfg.robots)]
    return JobMissionSetup(spec=spec, jobs=jobs, job_specs=specs, team=team, robots=robots, phases=cfg.phase_list(),
                           max_time_s=cfg.max_time_s, dt=cfg.dt, max_attempts=cfg.max_attempts,
                           max_recoveries=cfg.max_recoveries, max_rounds=cfg.max_rounds,
                           cbba_lambda=cfg.cbba_lambda, cbba_tau_s=cfg.cbba_tau_s)


def _assignment(plan, jobs, team) -> dict:
    """Robot -> the jobs it took, each with what it needs and every robot's price or refusal."""
    from envs.task_world.job_allocation import bundle_evaluation
    from negotiation import JobsTask
    from negotiation.jobs import JOB_KEYS

    byname = {j["name"]: j for j in jobs}
    robots = {c.name: c for c in team}
    out = {}
    for c in team:
        parts = []
        for n in plan.get(c.name, []):
            job = byname[n]
            task = JobsTask([{k: v for k, v in job.items() if k in JOB_KEYS}])
            others = {}
            for o in team:
                ev = bundle_evaluation(task, robots[o.name], np.ones((1, 1), bool), o.position)
                why = ev.reason[0]          # the negotiation's own reason (agents.utility)
                others[o.name] = {"refused": why} if why is not None else {"price_s": round(float(ev.time_s[0]), 3)}
            parts.append({"job": n, "kind": job["kind"], "needs": job_needs(job), "decided_by": decided_by(c, job),
                          "price_s": others[c.name].get("price_s"),
                          "alternatives": {k: v for k, v in others.items() if k != c.name}})
        out[c.name] = parts
    return out


def job_needs(job: dict) -> list[str]:
    """What a job needs, as text (for the assignment report)."""
    out = []
    if job["kind"] == "survey":
        out.append(f"footprint sensor ({job['area_m2']:g} m^2)")
    if job["skill"]:
        out.append(f"{job['skill']} x{job['uses']}")
    if job["kind"] == "carry":
        out.append(f"payload >= {job['mass']:g} kg")
    if job["terrain"] == "rough":
        out.append("terrain:rough")
    return out


def decided_by(robot, job: dict) -> dict:
    """The capabilities of ``robot`` (an :class:`agents.Robot`) that price ``job``."""
    d = {"speed_m_s": robot.speed}
    if job["kind"] == "survey":
        d["footprint_m"] = robot.footprint_m
    if job["kind"] == "carry":
        d["payload_kg"] = robot.payload
    if job["terrain"] == "rough":
        d["terrain"] = sorted(robot.terrain)
        if "rough" in robot.terrain:
            d["rough_speed_m_s"] = robot.speed_on("rough")
    if job["skill"]:
        f = robot.figure(job["skill"])
        if f is not None:
            d[job["skill"]] = {"success_rate": f.success_rate, "time_per_use_s": f.time_per_use_s,
                               "expected_attempts": f.expected_attempts(),
                               "measured": dict(f.source).get("variant", "run")}
    return d


def run(cfg: TeamMissionConfig, seed: int, log) -> dict:
    from agents.capabilities import capabilities_record
    from envs.task_world.job_mission import run_job_mission
    from envs.task_world.skill_calls import SHORT_NAMES, make_skill_calls

    w0 = timer()
    team = build_team(cfg)
    setup = build_setup(cfg, seed, team)
    log.record(type="map", **setup.spec.to_json(),
               jobs=[{"name": s.name, "kind": s.kind, "at": [float(v) for v in s.at],
                      "to": None if s.to is None else [float(v) for v in s.to],
                      "region": None if s.region is None else [list(map(float, c)) for c in s.region.exterior.coords],
                      "view_m": s.view_m if s.kind == "inspect" else None} for s in setup.job_specs])
    results = {}
    want_gif = cfg.gif and getattr(log, "run_dir", None) is not None
    for method in cfg.methods:
        calls = make_skill_calls(team, noise_px=cfg.pose.noise_px, missing_rate=cfg.pose.missing_rate,
                                 false_positive_rate=cfg.pose.false_positive_rate,
                                 camera_height=cfg.pose.camera_height, depth_noise=cfg.binpick.depth_noise)
        alloc = "negotiation" if method == "skills_ignored" else method
        res = run_job_mission(setup, alloc, seed, calls, ignore_skills=method == "skills_ignored",
                              frame_every_s=cfg.gif_every_s if want_gif and method == "negotiation" else None)
        if res.frames:
            from envs.task_world import save_gif
            save_gif(res.frames, Path(log.run_dir) / "plots" / f"team_mission_seed{seed}.gif", fps=8)
            res.frames = []
        for rec in res.allocations:
            log.record({**rec, "method": method})
        for rec in res.rows + res.attempts:
            log.record({**rec, "method": method})
        for s in res.samples:
            log.record(type="sample", method=method, **s)
        log.record(type="timeline", method=method, robots=res.timeline)
        results[method] = res
    neg = results["negotiation"]
    comp = {m: r.completion_s for m, r in results.items()}
    peers = {m: comp[m] for m in ("auction", "cbba") if m in comp and comp[m] is not None}
    best = min(peers, key=peers.get) if peers else None
    out = {"executed_in": "task_world",
           "completion_s": comp,
           "completed": {m: r.completed for m, r in results.items()},
           "headline": {"negotiation_s": comp["negotiation"], "best_baseline": best,
                        "best_baseline_s": peers.get(best),
                        "ratio": (comp["negotiation"] / peers[best]) if best and comp["negotiation"] else None,
                        "ratio_vs_centralized": (comp["negotiation"] / comp["centralized"])
                        if comp.get("centralized") and comp["negotiation"] else None},
           "speedup": (comp["skills_ignored"] / comp["negotiation"])
           if comp.get("skills_ignored") and comp["negotiation"] else None,
           "skill_calls": {SHORT_NAMES.get(k, k): v for k, v in neg.skill_calls.items()},
           "skill_calls_by_method": {m: {SHORT_NAMES.get(k, k): v for k, v in r.skill_calls.items()}
                                     for m, r in results.items()},
           "assignment": _assignment(neg.plan, setup.jobs, team),
           "plans": {m: r.plan for m, r in results.items()},
           "unassignable": {m: r.unassignable for m, r in results.items()},
           "failures": {m: r.failures for m, r in results.items()},
           "recoveries": {m: max(r.rounds - 1, 0) for m, r in results.items()},
           "energy_j": {m: r.energy_j for m, r in results.items()},
           "distance_m": {m: r.distance_m for m, r in results.items()},
           "team": {c.name: capabilities_record(c) for c in team},
           "wall_s": timer() - w0}
    return out
