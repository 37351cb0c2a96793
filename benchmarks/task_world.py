"""Task-world stepping speed: agent-steps per second with random actions, against PettingZoo
peers in the same process run.

Measured (each for at least ``--time`` seconds, episodes reset when they end; every timing
includes sampling the random actions, ``env.step`` — physics, rewards, observations — and the
resets of finished episodes; none includes rendering):

- ``task_world_v0`` ParallelEnv with 3 robots (scout, ugv, hauler: the bundled team size) and
  with 20 robots, vector observations (range rays, pose, sub-task summary);
- the bare :class:`envs.task_world.TaskWorld` step (physics, energy, coverage, grips, rays)
  without the PettingZoo layer, 20 robots;
- the **vector-observation peer**: MPE2's ``simple_spread_v4`` (Farama's multi-particle
  environments, the standard cooperative-navigation benchmark), configured as its
  documentation's defaults: ``N=3, local_ratio=0.5, max_cycles=25, continuous_actions=False``,
  and with ``N=20`` for the 20-agent row (same settings otherwise);
- PettingZoo's own pymunk environment ``butterfly/pistonball_v6`` as documented
  (``continuous=True``, 20 pistons, ``max_cycles=125``), whose observations are 457 × 120 RGB
  images: an image-observation environment, kept for reference, not a like-for-like peer.

Prints agent-steps/s and the ratios task_world / simple_spread (same agent count) and
task_world / pistonball; writes ``benchmarks/results/task_world.json``. ``--quick`` shortens
every measurement.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._common import write_results  # noqa: E402


def _agent_steps(env, seconds: float, seed: int = 0) -> dict:
    env.reset(seed=seed)
    for i, a in enumerate(env.possible_agents):
        env.action_space(a).seed(seed + i)
    steps = agent_steps = episodes = 0
    t0 = time.perf_counter()
    while True:
        if not env.agents:
            env.reset()
            episodes += 1
        actions = {a: env.action_space(a).sample() for a in env.agents}
        env.step(actions)
        steps += 1
        agent_steps += len(actions)
        el = time.perf_counter() - t0
        if el >= seconds and steps >= 10:
            break
    return {"agent_steps_per_s": agent_steps / el, "env_steps_per_s": steps / el, "env_steps": steps,
            "agents": len(env.possible_agents), "seconds": el}


def _raw_world(n: int, seconds: float) -> dict:
    from envs.task_world import TaskWorld, make_robot, random_map

    rng = np.random.default_rng(0)
    types = ["scout", "ugv", "hauler"]
    starts = rng.uniform(2.0, 38.0, (n, 2))
    spec = random_map(rng, width=40.0, height=40.0, n_obstacles=6, n_victims=10, n_objects=8,
                      keep_clear=starts, clear_radius=1.0)
    w = TaskWorld(spec, [make_robot(f"r{i}", types[i % 3], position=tuple(starts[i])) for i in range(n)])
    steps = 0
    t0 = time.perf_counter()
    while True:
        w.step(rng.uniform(-1.0, 1.0, n) * w.max_speed, rng.uniform(-1.0, 1.0, n) * w.turn_rate,
               rng.random(n) < 0.5)
        steps += 1
        el = time.perf_counter() - t0
        if el >= seconds and steps >= 10:
            break
    return {"agent_steps_per_s": n * steps / el, "env_steps_per_s": steps / el, "env_steps": steps,
            "agents": n, "seconds": el}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short measurements")
    ap.add_argument("--time", type=float, default=None, help="seconds per measurement")
    args = ap.parse_args(argv)
    seconds = args.time or (1.0 if args.quick else 5.0)

    from envs import task_world_v0

    res: dict = {"seconds_per_measurement": seconds}
    res["task_world_3"] = _agent_steps(task_world_v0.parallel_env(max_cycles=500), seconds)
    res["task_world_20"] = _agent_steps(task_world_v0.parallel_env(
        robot_types=["scout", "ugv", "hauler"] * 6 + ["scout", "ugv"], map_size=40.0, max_cycles=500), seconds)
    res["task_world_raw_20"] = _raw_world(20, seconds)
    try:
        from mpe2 import simple_spread_v4
    except Exception as exc:  # pip install mpe2 (the bench extra)
        res["simple_spread_3"] = res["simple_spread_20"] = {"error": f"{type(exc).__name__}: {exc}"}
    else:
        for n in (3, 20):
            res[f"simple_spread_{n}"] = _agent_steps(simple_spread_v4.parallel_env(
                N=n, local_ratio=0.5, max_cycles=25, continuous_actions=False), seconds)
    try:
        from pettingzoo.butterfly import pistonball_v6
    except Exception as exc:  # pygame missing: pip install 'pettingzoo[butterfly]'
        res["pistonball"] = {"error": f"{type(exc).__name__}: {exc}"}
    else:
        res["pistonball"] = _agent_steps(pistonball_v6.parallel_env(continuous=True), seconds)
    pb = res["pistonball"].get("agent_steps_per_s")
    rows = [("task_world_v0, 3 robots", "task_world_3", "simple_spread_3"),
            ("simple_spread_v4, N=3", "simple_spread_3", None),
            ("task_world_v0, 20 robots", "task_world_20", "simple_spread_20"),
            ("TaskWorld.step, 20 robots", "task_world_raw_20", "simple_spread_20"),
            ("simple_spread_v4, N=20", "simple_spread_20", None),
            ("pistonball_v6, 20 pistons", "pistonball", None)]
    print(f"{'environment':30s} {'agent-steps/s':>14s} {'env steps/s':>12s} {'x simple_spread':>16s} {'x pistonball':>13s}")
    for label, key, peer in rows:
        r = res[key]
        if "error" in r:
            print(f"{label:30s} {r['error']}")
            continue
        ratio = r["agent_steps_per_s"] / pb if pb else float("nan")
        sp = res.get(peer, {}).get("agent_steps_per_s") if peer else None
        ratio_sp = r["agent_steps_per_s"] / sp if sp else float("nan")
        if key.startswith("task_world"):
            res[key]["ratio_vs_pistonball"] = ratio
            res[key]["ratio_vs_simple_spread"] = ratio_sp
        print(f"{label:30s} {r['agent_steps_per_s']:14.0f} {r['env_steps_per_s']:12.1f} {ratio_sp:16.2f} {ratio:13.2f}")
    res["peers"] = {"simple_spread_v4": "mpe2 defaults: local_ratio=0.5, max_cycles=25, continuous_actions=False",
                    "pistonball_v6": "continuous=True, defaults otherwise (image observations)"}
    path = write_results("task_world", res)
    print(f"wrote {path}")
    return res


if __name__ == "__main__":
    main()
