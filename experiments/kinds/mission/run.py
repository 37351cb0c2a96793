"""One seed of ``mission``: build the map and team, run every allocation method in the world."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from experiments.kinds.mission.schema import BASELINES, MissionConfig

def build_setup(cfg: MissionConfig, seed: int):
    """The :class:`envs.task_world.mission.MissionSetup` for one seed (random content from it)."""
    from envs.task_world import MapSpec, random_map
    from envs.task_world.mission import MissionSetup

    m = cfg.map
    robots = [r.build() for r in cfg.robots]
    rng = np.random.default_rng([seed, 11])
    drawn = random_map(rng, width=m.width, height=m.height, n_obstacles=m.random_obstacles,
                       n_victims=0 if m.victims else m.n_victims, n_objects=0 if m.objects else m.n_objects,
                       heavy_fraction=m.heavy_fraction, light_mass=m.light_mass, heavy_mass=m.heavy_mass,
                       keep_clear=[r.position for r in robots], clear_radius=1.5, drop_zone=tuple(m.drop_zone),
                       cell=m.cell, fixed_obstacles=m.obstacles)
    victims = np.asarray(m.victims, float).reshape(-1, 2) if m.victims else drawn.victims
    objects = np.asarray(m.objects, float).reshape(-1, 3) if m.objects else drawn.objects
    if cfg.mission != "search_and_rescue":
        victims = np.zeros((0, 2))
    if cfg.mission != "cooperative_transport":
        objects = np.zeros((0, 3))
    spec = MapSpec(width=m.width, height=m.height, cell=m.cell,
                   obstacles=drawn.obstacles,
                   victims=victims, objects=objects, drop_zone=tuple(m.drop_zone))
    bad = [r.name for r in robots if spec.in_obstacle([r.position], r.radius)[0]]
    if bad:
        raise ValueError(f"robot start inside an obstacle or closer than its radius to it: {bad}")
    failure = (cfg.failure.robot, cfg.failure.at_s) if cfg.failure else None
    return MissionSetup(mission=cfg.mission, spec=spec, robots=robots, coverage_goal=cfg.coverage_goal,
                        max_time_s=cfg.max_time_s, dt=cfg.dt, failure=failure, record_every_s=cfg.record_every_s,
                        max_rounds=cfg.max_rounds, object_value=cfg.object_value, block_m=cfg.auction_block_m,
                        value_per_m2=cfg.value_per_m2, cbba_lambda=cfg.cbba_lambda, cbba_tau_s=cfg.cbba_tau_s,
                        price_lanes=cfg.price_lanes)


def run(cfg: MissionConfig, seed: int, log) -> dict:
    from envs.task_world.mission import run_method

    t0 = time.perf_counter()
    setup = build_setup(cfg, seed)
    log.record(type="map", **setup.spec.to_json())
    results = {}
    with log.progress(len(cfg.methods), "methods") as bar:
        for method in cfg.methods:
            tm = time.perf_counter()
            want_gif = cfg.gif and getattr(log, "run_dir", None) is not None
            res = run_method(setup, method, seed, frame_every_s=cfg.gif_every_s if want_gif else None)
            if want_gif and res.frames:
                from envs.task_world import save_gif

                save_gif(res.frames, Path(log.run_dir) / "plots" / f"{method}_seed{seed}.gif", fps=8)
                res.frames = []
            for s in res.samples:
                log.record(type="sample", method=method, **s)
            for e in res.events:
                log.record(type="event", method=method, **e)
            results[method] = (res, time.perf_counter() - tm)
            bar.update(1)
    completion = {m: r.completion_s for m, (r, _) in results.items()}
    base = [completion[m] for m in BASELINES if completion.get(m) is not None]
    neg = completion.get("negotiation")
    ratio = (neg / min(base)) if (neg is not None and base and min(base) > 0) else None
    main = results.get("negotiation", next(iter(results.values())))[0]
    neg_info = results["negotiation"][0].info if "negotiation" in results else {}
    summary = {
        "mission": cfg.mission,
        "completion_s": completion,
        "completed": {m: r.completed for m, (r, _) in results.items()},
        "ratio_vs_best_baseline": ratio,
        "distance_m": main.distance_m,
        "energy_j": main.energy_j,
        "idle_s": main.idle_s,
        "distance_m_by_method": {m: r.distance_m for m, (r, _) in results.items()},
        "energy_j_by_method": {m: r.energy_j for m, (r, _) in results.items()},
        "idle_s_by_method": {m: r.idle_s for m, (r, _) in results.items()},
        "planned_makespan_s": {m: r.info.get("planned_makespan_s") for m, (r, _) in results.items()},
        "final": {m: r.final for m, (r, _) in results.items()},
        "renegotiations": {m: sum(e["event"] == "renegotiation" for e in r.events) for m, (r, _) in results.items()},
        "refused_objects": {m: r.final["objects_refused"] for m, (r, _) in results.items()},
        "wall_s": time.perf_counter() - t0,
        "wall_s_by_method": {m: w for m, (_, w) in results.items()},
    }
    if "negotiation" in results:
        summary["negotiation"] = {"agreed": bool(neg_info.get("agreed", False)),
                                  "rounds": int(neg_info.get("rounds", 0)),
                                  "messages": int(neg_info.get("messages", 0)),
                                  "fallback": neg_info.get("fallback")}
        summary["wall_negotiation_s"] = float(neg_info.get("wall_negotiation_s", 0.0))
    return summary
