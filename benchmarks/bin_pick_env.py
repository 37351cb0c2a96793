"""``robosphere/BinPick-v0`` throughput: env steps per second with random actions.

What an RL user's loop does: ``gymnasium.make``, then ``step(action_space.sample())`` and
``reset`` whenever an episode ends (10 attempts, or an empty bin); resets are part of the
timing, building the env is not. Three configurations of the same cell (5 objects, the seed's
five shapes, depth noise on), the same seeded action stream for each:

- **default**: depth alone at 160 x 120 (the seed's K scaled), ``fast_motion=True``: moves of
  the gripper that stay clear of every object while the objects rest are fast-forwarded,
  descending, closing and lifting near objects are simulated at 240 Hz;
- **full observation**: ``obs_size=None, channels=("rgb", "depth")`` — RGB and depth at the
  D435's 640 x 480, still with ``fast_motion``;
- **full observation, full simulation**: also ``fast_motion=False``: every physics step of every
  pick simulated, as the env did before these options existed (and as the ``binpick`` kind
  still does).

Reference (raw pybullet): ``stepSimulation`` alone on the same settled cell (nothing else
called), per second, and divided by the 1 068 steps a reachable pick takes when simulated in
full — the most env steps/s a fully simulated pick could reach on this machine. Reported per
row: env steps/s (wall clock and this process's CPU time; the CPU figure is robust to other
load on a shared machine), the share of steps whose pick was unreachable, the pybullet steps
actually simulated per env step, and the reward per step.

Run: ``python benchmarks/bin_pick_env.py [--quick]``; results go to
benchmarks/results/bin_pick_env.json.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import envs  # noqa: E402,F401  (registers the ids)
from benchmarks._common import write_results  # noqa: E402

CONFIGS = {
    "default": {},
    "full_observation": {"obs_size": None, "channels": ("rgb", "depth")},
    "full_observation_full_simulation": {"obs_size": None, "channels": ("rgb", "depth"),
                                         "fast_motion": False},
}
FULL_PICK_STEPS = 240 + 192 + 192 + 240 + 144 + 60   # approach, descend, close, lift, home, wait


def random_rollout(kwargs: dict, steps: int, seed: int = 0) -> dict:
    env = gym.make("robosphere/BinPick-v0", **kwargs)
    env.action_space.seed(seed)
    try:
        t0, c0 = time.perf_counter(), time.process_time()
        env.reset(seed=seed)
        episodes, reward, unreachable, physics = 1, 0.0, 0, 0
        for k in range(steps):
            _, r, term, trunc, info = env.step(env.action_space.sample())
            reward += r
            unreachable += not info["reachable"]
            physics += info["physics_steps"]
            if term or trunc:
                env.reset(seed=seed + k + 1)
                episodes += 1
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    finally:
        env.close()
    return {"config": {k: list(v) if isinstance(v, tuple) else v for k, v in kwargs.items()},
            "steps": steps, "episodes": episodes, "wall_s": wall, "cpu_s": cpu,
            "steps_per_s": steps / wall, "steps_per_cpu_s": steps / cpu,
            "unreachable_share": unreachable / steps,
            "physics_steps_per_step": physics / steps, "reward_per_step": reward / steps}


def raw_stepping(seconds: float = 2.0) -> dict:
    """pybullet ``stepSimulation`` per second on the settled default cell, nothing else."""
    env = gym.make("robosphere/BinPick-v0").unwrapped
    try:
        env.reset(seed=0)
        bc = env._bc
        n, t0, c0 = 0, time.perf_counter(), time.process_time()
        while time.perf_counter() - t0 < seconds:
            for _ in range(240):
                bc.stepSimulation()
            n += 240
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    finally:
        env.close()
    return {"physics_steps_per_s": n / wall, "physics_steps_per_cpu_s": n / cpu,
            "full_pick_steps": FULL_PICK_STEPS,
            "full_picks_per_s": n / wall / FULL_PICK_STEPS,
            "full_picks_per_cpu_s": n / cpu / FULL_PICK_STEPS}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer steps (a smoke run)")
    args = ap.parse_args(argv)
    steps = {"default": 300, "full_observation": 100, "full_observation_full_simulation": 30}
    if args.quick:
        steps = {k: max(5, v // 10) for k, v in steps.items()}
    rows = {name: random_rollout(CONFIGS[name], steps[name]) for name in CONFIGS}
    raw = raw_stepping(0.5 if args.quick else 2.0)
    for name, r in rows.items():
        print(f"{name:34s} {r['steps_per_s']:6.1f} steps/s ({r['steps_per_cpu_s']:6.1f} per CPU-s)"
              f"  {r['physics_steps_per_step']:6.0f} physics steps/step, "
              f"{100 * r['unreachable_share']:3.0f} % unreachable, "
              f"reward/step {r['reward_per_step']:.3f}")
    print(f"raw pybullet: {raw['physics_steps_per_s']:.0f} steps/s = "
          f"{raw['full_picks_per_s']:.1f} fully simulated picks/s")
    speedup = rows["default"]["steps_per_cpu_s"] / rows["full_observation_full_simulation"][
        "steps_per_cpu_s"]
    print(f"default / full observation + full simulation: {speedup:.1f}x (CPU time)")
    path = write_results("bin_pick_env", {"rows": rows, "raw_pybullet": raw,
                                          "default_over_full_cpu": speedup,
                                          "quick": args.quick})
    print(f"results: {path}")


if __name__ == "__main__":
    main()
