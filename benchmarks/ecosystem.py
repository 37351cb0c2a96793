"""Ecosystem throughput and soak: world ticks per second with N robots against raw pybullet
stepping of the same bodies, and a long hands-free run showing flat memory and no leaked
pybullet bodies.

Rows:

- ``ticks`` — for N robots (N in 4, 8, 12, 16, 30, in an 8 m arena) and each physics of
  :data:`PHYSICS` (``default``: 1/240 s, 50 solver iterations, 8 substeps; ``fast``, the
  evolution config's: 1/120 s, 20 iterations, 4 substeps; ``fast10``: 10 iterations; a tick is
  1/30 s in all): :meth:`ecosystem.Ecosystem.tick` (sense all heads
  and range sensors, one batched brain step, motors, ``substeps`` physics steps, energy,
  feeding, fault draws, detection, mating search, deaths) with births, deaths, faults and
  fault detection (a 60 s window) switched off so that N and the bodies stay fixed, against
  the same bodies at the same poses in a fresh world with the same arena and engine, stepped
  ``substeps`` times per tick with no controller and no bookkeeping ("raw"); the two are
  timed alternately in four chunks. Ticks and simulated seconds per CPU second of this process
  (the VM is shared, so CPU time is the stable clock), simulated seconds per wall second (what
  a run sees, load included) and the overhead ratio raw / ecosystem (aim: <= 2x).
- ``school`` — sandbox rollouts (:func:`ecosystem.sandbox.rollout`) per CPU and wall second
  in batches of 50 candidates of 1.0 s (one batch per school target: none, source, mate; four
  bodies), default and fast physics; and the whole cost of a newborn's school at the evolution
  config's budget (3 stages of 1 + 5 x 10 rollouts of 1.0 s) plus its viability test.
- ``soak`` — ``--soak-ticks`` ticks (default 20,000; 2,000 with ``--quick``) of a full world with
  the default world
  with more energy (5 sources regrowing at 4 J/s, so that it stays populated), a short school
  and frequent faults: bodies are built and removed often, and births, deaths, miscarriages,
  faults and repairs all happen. Every 1,000 ticks: resident memory (RSS, MB),
  Python heap (tracemalloc, MB), pybullet bodies in the world against the arena + living robots,
  and bodies left in the sandbox worlds. Flat memory = the growth from the first sample after
  warm-up to the last, against the total.

Run: ``python benchmarks/ecosystem.py [--quick] [--soak-ticks N] [--no-soak] [--robots N ...]``
(``--no-soak`` keeps the soak of the existing results file); JSON to
``benchmarks/results/ecosystem.json``.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pybullet as pb

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._common import RESULTS, write_results  # noqa: E402
from ecosystem import Ecosystem, settings_from_dict  # noqa: E402
from ecosystem import sandbox  # noqa: E402
from ecosystem.sandbox import rollout  # noqa: E402
from ecosystem.school import school  # noqa: E402
from ecosystem.settings import PhysicsSettings, SchoolSettings, ViabilitySettings  # noqa: E402
from ecosystem.viability import viability_test  # noqa: E402
from ecosystem.world import Arena  # noqa: E402
from modules.operators import random_genome  # noqa: E402
from modules.phenotype import World, build, head_poses  # noqa: E402


#: The physics compared in the tick rows: the engine's default and the evolution config's.
#: ``fast10`` (10 iterations) is timed at 8, 16 and 30 robots only.
PHYSICS = {"default": ({"time_step": 1.0 / 240.0, "solver_iterations": 50}, 8),
           "fast": ({"time_step": 1.0 / 120.0, "solver_iterations": 20}, 4),
           "fast10": ({"time_step": 1.0 / 120.0, "solver_iterations": 10}, 4)}


def _fixed_world(n: int, physics: str = "default", size: float = 8.0) -> dict:
    ph, substeps = PHYSICS[physics]
    return {"initial_population": n, "bank": {"head": n, "joint": 6 * n, "brick": 6 * n},
            "school": {"generations": 0, "seconds": 0.3}, "max_age": 1e6,
            "mating": {"min_energy": 1e9}, "faults": {"rate": 0.0, "window": 60.0},
            "energy": {"living_cost": 0.0, "actuation_cost": 0.0}, "arena": {"size": size},
            "physics": dict(ph), "substeps": substeps}


class _Clock:
    """CPU and wall seconds spent in :meth:`run`."""

    def __init__(self) -> None:
        self.cpu = self.wall = 0.0
        self.ticks = 0

    def run(self, fn, ticks: int) -> None:
        c, w = time.process_time(), time.perf_counter()
        for _ in range(ticks):
            fn()
        self.cpu += time.process_time() - c
        self.wall += time.perf_counter() - w
        self.ticks += ticks


def bench_ticks(n: int, ticks: int, physics: str = "default", chunks: int = 4) -> dict:
    s = settings_from_dict(_fixed_world(n, physics))
    eco = Ecosystem(s, 0)
    assert (eco.world.time_step, eco.world.solver_iterations) == (s.physics.time_step,
                                                                  s.physics.solver_iterations)
    for _ in range(30):                       # settle
        eco.tick()
    assert eco.population == n
    # raw: the same bodies at the same poses in a fresh world with the same arena and engine
    raw = World(friction=s.arena.friction, time_step=s.physics.time_step,
                solver_iterations=s.physics.solver_iterations)
    Arena(s.arena, s.sources, layout=eco.arena.layout()).build(raw)
    for ind in eco.living:
        p, o = pb.getBasePositionAndOrientation(ind.robot.body, physicsClientId=eco.world.client)
        r = build(ind.body, raw, (p[0], p[1]))
        pb.resetBasePositionAndOrientation(r.body, p, o, physicsClientId=raw.client)
    for _ in range(30):
        raw.step(s.substeps)
    # alternate the two in chunks, so that a change of load on the shared VM hits both alike
    ce, cr = _Clock(), _Clock()
    for _ in range(chunks):
        ce.run(eco.tick, ticks // chunks)
        cr.run(lambda: raw.step(s.substeps), ticks // chunks)
    assert eco.population == n
    pos, _ = head_poses([i.robot for i in eco.living])
    assert np.all(np.isfinite(pos)) and np.abs(pos[:, :2]).max() < s.arena.size / 2 + 0.5
    mods = eco.world_modules()
    eco.close()
    raw.close()
    dt = s.tick_dt
    return {"robots": n, "modules": mods, "physics": physics, "arena_m": s.arena.size,
            "time_step": s.physics.time_step, "solver_iterations": s.physics.solver_iterations,
            "substeps": s.substeps, "tick_dt": dt, "ticks_timed": ce.ticks,
            "ecosystem_ticks_per_s": ce.ticks / ce.cpu, "raw_ticks_per_s": cr.ticks / cr.cpu,
            "overhead_ratio": (ce.ticks / ce.cpu) and cr.ticks / cr.cpu / (ce.ticks / ce.cpu),
            "ecosystem_sim_s_per_s": ce.ticks * dt / ce.cpu,
            "ecosystem_sim_s_per_wall_s": ce.ticks * dt / ce.wall,
            "raw_sim_s_per_s": cr.ticks * dt / cr.cpu,
            "raw_sim_s_per_wall_s": cr.ticks * dt / cr.wall,
            "max_head_z": float(pos[:, 2].max())}


def _bodies(k: int, seed: int = 1) -> list:
    """``k`` viable random bodies of 2-6 modules (fast physics viability)."""
    ph = PhysicsSettings(**PHYSICS["fast"][0])
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < k:
        g = random_genome(rng, max_modules=6, max_depth=3, min_modules=2)
        if viability_test(g, ViabilitySettings(), substeps=PHYSICS["fast"][1], physics=ph).viable:
            out.append(g)
    return out


def bench_school(bodies: int = 4, batch: int = 50, seconds: float = 1.0,
                 newborns: int = 2) -> dict:
    """Sandbox rollouts per second (batches of ``batch`` candidates of ``seconds`` s, one
    batch per school stage's target, for ``bodies`` bodies) under both physics, and the cost of
    a whole newborn's school with the evolution config's budget (3 stages of 1 + 5 x 10
    rollouts of 1.0 s, fast physics) plus its viability test."""
    gs = _bodies(bodies)
    rows = {}
    for name in ("default", "fast"):
        ph, substeps = PHYSICS[name]
        phs = PhysicsSettings(**ph)
        rollout([gs[0]] * batch, 0.1, substeps=substeps, physics=phs)   # fill the world pool
        c, w = time.process_time(), time.perf_counter()
        done = 0
        for g in gs:
            for target in (None, "source", "mate"):
                rollout([g] * batch, seconds, substeps=substeps, target=target, physics=phs)
                done += batch
        cpu, wall = time.process_time() - c, time.perf_counter() - w
        rows[name] = {"rollouts": done, "cpu_s": cpu, "wall_s": wall,
                      "rollouts_per_cpu_s": done / cpu, "rollouts_per_wall_s": done / wall,
                      "sim_s_per_cpu_s": done * seconds / cpu}
    ph = PhysicsSettings(**PHYSICS["fast"][0])
    sub = PHYSICS["fast"][1]
    cfg = SchoolSettings(generations=5, offspring=10, seconds=1.0)
    rng = np.random.default_rng(0)
    per = []
    for g in gs[:newborns]:
        c, w = time.process_time(), time.perf_counter()
        viability_test(g, ViabilitySettings(), substeps=sub, physics=ph)
        _, reps = school(g, cfg, rng, substeps=sub, physics=ph)
        per.append({"modules": g.num_modules, "rollouts": 1 + sum(r.rollouts for r in reps),
                    "cpu_s": time.process_time() - c, "wall_s": time.perf_counter() - w})
    return {"bodies": [g.num_modules for g in gs], "batch": batch, "seconds": seconds,
            "rollouts": rows, "newborn_school": per,
            "newborn_school_cpu_s": float(np.mean([p["cpu_s"] for p in per])),
            "newborn_school_wall_s": float(np.mean([p["wall_s"] for p in per]))}


def _rss_mb() -> float:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2 ** 20


def soak(ticks: int, sample: int = 1000) -> dict:
    s = settings_from_dict({"faults": {"rate": 0.03},
                            "sources": {"count": 5, "regrow": 4.0},
                            "school": {"generations": 1, "offspring": 2, "seconds": 0.8}})
    tracemalloc.start(1)
    eco = Ecosystem(s, 0)
    statics = 1 + len(eco.arena.bodies)
    rows = []
    leaks = 0
    t0 = time.process_time()
    for k in range(1, ticks + 1):
        eco.tick()
        eco.drain_events()
        if k % sample == 0:
            gc.collect()
            bodies = pb.getNumBodies(physicsClientId=eco.world.client)
            leaks += int(bodies != statics + eco.population)
            sb = max([pb.getNumBodies(physicsClientId=w.client) for w in sandbox._POOL] or [0])
            rows.append({"tick": k, "rss_mb": _rss_mb(),
                         "heap_mb": tracemalloc.get_traced_memory()[0] / 2 ** 20,
                         "bodies": bodies, "expected_bodies": statics + eco.population,
                         "sandbox_max_bodies": sb, "population": eco.population,
                         "births": eco.counts["births"], "deaths": eco.counts["deaths"],
                         "lineage": len(eco.lineage)})
            print(f"  soak tick {k}: rss {rows[-1]['rss_mb']:.1f} MB, heap "
                  f"{rows[-1]['heap_mb']:.2f} MB, bodies {bodies} (expected "
                  f"{statics + eco.population}), population {eco.population}, births "
                  f"{eco.counts['births']}", flush=True)
    cpu = time.process_time() - t0
    tracemalloc.stop()
    c = dict(eco.counts)
    eco.close()
    warm = rows[min(1, len(rows) - 1)]
    last = rows[-1]
    return {"ticks": ticks, "cpu_s": cpu, "samples": rows, "body_leaks": leaks,
            "rss_growth_mb": last["rss_mb"] - warm["rss_mb"],
            "heap_growth_mb": last["heap_mb"] - warm["heap_mb"],
            "births": c["births"], "deaths": c["deaths"], "miscarriages": c["miscarriages"],
            "faults": c["faults"], "repairs": c["repairs_done"], "lineage_entries": last["lineage"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="short runs (CI)")
    ap.add_argument("--soak-ticks", type=int, default=None, help="soak length in ticks")
    ap.add_argument("--no-soak", action="store_true",
                    help="skip the soak; keep the soak of the existing results file")
    ap.add_argument("--robots", type=int, nargs="+", default=[4, 8, 12, 16, 30])
    a = ap.parse_args()
    ticks = 120 if a.quick else 600
    soak_ticks = a.soak_ticks or (2000 if a.quick else 20000)
    rows = []
    for n in a.robots:
        for physics in PHYSICS:
            if physics == "fast10" and n not in (8, 16, 30):
                continue
            r = bench_ticks(n, ticks, physics)
            rows.append(r)
            print(f"N={n:2d} robots ({r['modules']} modules), {physics:7s} physics: ecosystem "
                  f"{r['ecosystem_ticks_per_s']:.0f} ticks/CPU s = "
                  f"{r['ecosystem_sim_s_per_s']:.1f} sim s/CPU s "
                  f"({r['ecosystem_sim_s_per_wall_s']:.1f} per wall s), raw pybullet "
                  f"{r['raw_ticks_per_s']:.0f} ticks/CPU s ({r['raw_sim_s_per_s']:.1f} sim s/s), "
                  f"overhead {r['overhead_ratio']:.2f}x", flush=True)
    sc = bench_school(bodies=2 if a.quick else 4, newborns=1 if a.quick else 2)
    for k, v in sc["rollouts"].items():
        print(f"school rollouts ({k} physics, batches of {sc['batch']} x {sc['seconds']} s): "
              f"{v['rollouts_per_cpu_s']:.1f}/CPU s, {v['rollouts_per_wall_s']:.1f}/wall s",
              flush=True)
    print(f"newborn school + viability (fast physics, 3 x 51 rollouts of 1 s): "
          f"{sc['newborn_school_cpu_s']:.1f} CPU s, {sc['newborn_school_wall_s']:.1f} wall s")
    if a.no_soak:
        old = json.loads((RESULTS / "ecosystem.json").read_text())
        sk = old["soak"]
        sk.setdefault("date", old.get("soak_date", old.get("date")))
    else:
        sk = soak(soak_ticks)
        sk["date"] = time.strftime("%Y-%m-%d %H:%M:%S %Z")
    print(f"soak {sk['ticks']} ticks in {sk['cpu_s']:.0f} CPU s: births {sk['births']}, deaths "
          f"{sk['deaths']}, repairs {sk['repairs']}; RSS growth after warm-up "
          f"{sk['rss_growth_mb']:.1f} MB, heap growth {sk['heap_growth_mb']:.2f} MB, "
          f"body leaks {sk['body_leaks']}")
    path = write_results("ecosystem", {"quick": a.quick, "ticks": rows, "school": sc,
                                       "soak": sk})
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
