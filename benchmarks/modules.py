"""Modular-robot throughput: robosphere's controlled rollouts against raw pybullet stepping.

Same bodies on both sides, in the same process run: the raw side builds them with
:func:`modules.build` into one DIRECT world per robot (as :func:`modules.simulate` does) and
only calls ``stepSimulation``; the robosphere side runs :func:`modules.simulate` — sensor
ray casts, one batched CPG+network brain step for all robots and the servo commands every
control step (60 Hz), physics at 240 Hz. Reported: simulated seconds per wall second for one
robot (the quadruped, and a 10-module random body) and for a batch of robots (16 random
bodies), the overhead ratio robosphere / raw (aim <= 1.5x), and genome operations per second
(random_genome, mutate, crossover, JSON round trip, build + remove). Each comparison
interleaves the two sides and takes medians; times are given both as wall clock and as this
process's CPU time (everything here is single-threaded), the latter being robust to other
load on a shared machine. Both sides include building the bodies. Note that the two sides do
not do identical physics: an actuated robot moves and makes and breaks contacts, an
unactuated one lies still. So the script also reports, for the controlled run, its total CPU
time over the CPU time spent inside its own physics steps (``total/own physics``): the
controller's overhead on exactly the same physics.

Run: ``python benchmarks/modules.py [--quick]``; results go to benchmarks/results/modules.json.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from benchmarks._common import rate, write_results  # noqa: E402
from modules import (Genome, World, build, crossover, mutate, quadruped, random_genome,  # noqa: E402
                     remove, simulate)
from modules.simulate import simulation_worlds  # noqa: E402


def raw_stepping(genomes: list[Genome], seconds: float) -> tuple[float, float]:
    """(wall, CPU) seconds to build ``genomes`` (one world each) and step them ``seconds`` s
    raw, with no controller."""
    t0, c0 = time.perf_counter(), time.process_time()
    worlds = simulation_worlds(len(genomes))
    robots = [build(g, w) for g, w in zip(genomes, worlds)]
    n = int(round(seconds / worlds[0].time_step))
    for w in worlds:
        for _ in range(n):
            w.step()
    for r in robots:
        remove(r)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    for w in worlds:
        w.reset()
    return wall, cpu


def controlled(genomes: list[Genome], seconds: float) -> tuple[float, float, float]:
    """(wall, CPU, CPU inside ``World.step``) seconds of :func:`modules.simulate` on
    ``genomes`` for ``seconds`` s; the last is the physics share of the same run."""
    inside = [0.0]
    orig = World.step

    def timed_step(self, n=1):
        c = time.process_time()
        orig(self, n)
        inside[0] += time.process_time() - c

    World.step = timed_step
    try:
        t0, c0 = time.perf_counter(), time.process_time()
        simulate(genomes, seconds, settle=0.0)
        return time.perf_counter() - t0, time.process_time() - c0, inside[0]
    finally:
        World.step = orig


def compare(name: str, genomes: list[Genome], seconds: float, reps: int) -> dict:
    """Interleave raw and controlled runs ``reps`` times; report the median of each."""
    simulation_worlds(len(genomes))          # open the clients before timing (both sides reuse them)
    raw, ctl = [], []
    for _ in range(reps):
        raw.append(raw_stepping(genomes, seconds))
        ctl.append(controlled(genomes, seconds))
    raw_w, ctl_w = (float(np.median([r[0] for r in x])) for x in (raw, ctl))
    raw_c, ctl_c = (float(np.median([r[1] for r in x])) for x in (raw, ctl))
    sim_s = seconds * len(genomes)
    out = {"robots": len(genomes), "modules": [g.num_modules for g in genomes][:4],
           "sim_seconds_per_run": sim_s,
           "robosphere_sim_s_per_wall_s": sim_s / ctl_w, "raw_sim_s_per_wall_s": sim_s / raw_w,
           "overhead_ratio": ctl_w / raw_w,
           "robosphere_sim_s_per_cpu_s": sim_s / ctl_c, "raw_sim_s_per_cpu_s": sim_s / raw_c,
           "overhead_ratio_cpu": ctl_c / raw_c,
           "controlled_cpu_over_its_own_physics": float(np.median([c[1] / c[2] for c in ctl]))}
    print(f"{name:30s} robosphere {out['robosphere_sim_s_per_wall_s']:6.1f} sim-s/s "
          f"({out['robosphere_sim_s_per_cpu_s']:6.1f} per CPU-s)   raw pybullet "
          f"{out['raw_sim_s_per_wall_s']:6.1f} sim-s/s ({out['raw_sim_s_per_cpu_s']:6.1f})   "
          f"overhead x{out['overhead_ratio']:.2f} wall, x{out['overhead_ratio_cpu']:.2f} CPU; "
          f"total/own physics x{out['controlled_cpu_over_its_own_physics']:.2f}")
    return out


def genome_ops(min_time: float) -> dict:
    rng = np.random.default_rng(0)
    pool = [random_genome(np.random.default_rng(s), max_modules=10) for s in range(64)]
    i = [0]

    def pick() -> Genome:
        i[0] += 1
        return pool[i[0] % len(pool)]

    world = World()
    ops = {
        "random_genome": lambda: random_genome(rng, max_modules=10),
        "mutate": lambda: mutate(pick(), rng),
        "crossover": lambda: crossover(pick(), pick(), rng),
        "json_round_trip": lambda: Genome.from_json(pick().to_json()),
        "build_remove": lambda: remove(build(pick(), world)),
    }
    out = {}
    for name, fn in ops.items():
        r, _ = rate(fn, min_time=min_time)
        out[name] = r
        print(f"{name:28s} {r:10.0f} /s")
    world.close()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter runs")
    args = ap.parse_args()
    seconds = 2.0 if args.quick else 5.0
    reps = 3 if args.quick else 5
    rnd = [random_genome(np.random.default_rng(100 + s), max_modules=10, min_modules=10)
           for s in range(16)]
    results = {
        "one_robot_quadruped": compare("one robot (quadruped)", [quadruped()], seconds, reps),
        "one_robot_random10": compare("one robot (random, 10 mod.)", rnd[:1], seconds, reps),
        "batch16_random10": compare("batch of 16 (random, 10 mod.)", rnd, seconds / 2, reps),
        "genome_ops_per_s": genome_ops(0.3 if args.quick else 1.0),
        "settings": {"physics_hz": 240, "control_hz": 60, "quick": args.quick},
    }
    path = write_results("modules", results)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
