"""Gymnasium environment ``robosphere/ModularLocomotion-v0``: one modular robot in pybullet.

A thin shell over :mod:`modules`: the robot is built from a genome (given as a
:class:`modules.Genome` or its JSON; when none is given, sampled from ``genome_seed`` with
:func:`modules.random_genome` (4 to ``max_modules`` modules), retrying the next seeds until the body has a joint), in its own
pybullet DIRECT client, which :meth:`close` disconnects.

- **Action**: joint targets, one per DOF, in [-1, 1] as a fraction of each joint's limit
  (the module servo of :func:`modules.apply_targets` drives the joint there, within its
  maximum speed and torque). One step is ``1 / control_hz`` s (several 1/240 s physics steps).
- **Observation** (float32): joint angles (rad), joint velocities (rad/s), the two head
  range readings (m), the head orientation quaternion (x, y, z, w); with ``target="light"``
  also the light's direction in the head's frame (cos, sin of its bearing) and its distance (m).
- **Reward**: ``target="forward"``: the head's progress along +x in the step (m);
  ``target="light"``: the decrease of the head's horizontal distance to the light (m); the
  episode then terminates when the head is within ``light_radius`` of the light.
- Episodes are truncated after ``episode_seconds``. ``reset(seed=...)`` seeds a small random
  perturbation of the initial joint angles (uniform +-0.05 rad), so one seed gives one episode.
- ``render_mode="rgb_array"`` renders with pybullet's TinyRenderer (CPU, headless), the
  camera following the head. :func:`save_gif` (:mod:`envs.media`) writes frames as an animated GIF (pillow) and
  :func:`record_rollout` produces frames of a rollout, by default driven by the genome's own
  CPG brain (:class:`CPGPolicy`).
"""

from __future__ import annotations

import math
from typing import Any, Callable

import gymnasium as gym
import numpy as np
import pybullet as pb
from gymnasium import spaces

from envs.media import save_gif
from modules import (HEAD, BrainBatch, Genome, World, apply_targets, build, head_poses,
                     joint_states, random_genome, read_ranges, sensor_inputs)

__all__ = ["ModularLocomotionEnv", "CPGPolicy", "record_rollout", "save_gif", "TARGETS"]

TARGETS = ("forward", "light")


def _coerce_genome(genome: Any) -> Genome:
    if isinstance(genome, Genome):
        return genome.copy()
    if isinstance(genome, (str, bytes, bytearray)):
        return Genome.from_json(genome)
    raise TypeError(f"genome must be a modules.Genome, its JSON text or None, "
                    f"got {type(genome).__name__}")


class ModularLocomotionEnv(gym.Env):
    """A modular robot learning to move (forward, or towards a light); see the module docstring."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, genome: Genome | str | None = None, *, genome_seed: int = 0,
                 max_modules: int = 8, target: str = "forward", episode_seconds: float = 10.0,
                 control_hz: float = 30.0, light_position: tuple[float, float] = (3.0, 0.0),
                 light_radius: float = 0.3, render_mode: str | None = None,
                 width: int = 160, height: int = 120) -> None:
        if target not in TARGETS:
            raise ValueError(f"target must be one of {TARGETS}, got {target!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of "
                             f"{self.metadata['render_modes']}, got {render_mode!r}")
        if not episode_seconds > 0:
            raise ValueError(f"episode_seconds must be > 0, got {episode_seconds!r}")
        if not 0 < control_hz <= 240:
            raise ValueError(f"control_hz must be in (0, 240], got {control_hz!r}")
        if genome is None:
            s = int(genome_seed)
            for k in range(1000):
                g = random_genome(np.random.default_rng(s + k), max_modules=max_modules,
                                  min_modules=min(4, max_modules))
                if g.num_dof:
                    break
            genome = g
        self.genome = _coerce_genome(genome)
        if self.genome.num_dof == 0:
            raise ValueError("the genome's body has no joint module, so there is nothing to "
                             "actuate; give a genome with at least one joint")
        self.target = target
        self.render_mode = render_mode
        self.width, self.height = int(width), int(height)
        self.light = np.asarray(light_position, dtype=float)
        self.light_radius = float(light_radius)
        self._world = World()
        self.frame_skip = max(1, int(round(1.0 / (control_hz * self._world.time_step))))
        self.dt = self.frame_skip * self._world.time_step
        self.max_steps = max(1, int(round(episode_seconds / self.dt)))
        self.robot = build(self.genome, self._world)
        d = self.robot.num_dof
        self.action_space = spaces.Box(-1.0, 1.0, shape=(d,), dtype=np.float32)
        lo = [-math.pi] * d + [-100.0] * d + [0.0, 0.0] + [-1.0] * 4
        hi = [math.pi] * d + [100.0] * d + [HEAD.sensor_range] * 2 + [1.0] * 4
        if target == "light":
            lo += [-1.0, -1.0, 0.0]
            hi += [1.0, 1.0, 1000.0]
        self.observation_space = spaces.Box(np.asarray(lo, np.float32), np.asarray(hi, np.float32),
                                            dtype=np.float32)
        self._steps = 0
        self._prev = 0.0

    # -- helpers ---------------------------------------------------------------------------
    def _head(self) -> tuple[np.ndarray, np.ndarray]:
        pos, rot = head_poses([self.robot])
        return pos[0], rot[0]

    def _light_dist(self, pos: np.ndarray) -> float:
        return float(np.hypot(*(self.light - pos[:2])))

    def _progress(self, pos: np.ndarray) -> float:
        return float(pos[0]) if self.target == "forward" else -self._light_dist(pos)

    def _obs(self) -> np.ndarray:
        q, dq = joint_states(self.robot)
        pos, rot = self._head()
        ranges = read_ranges([self.robot], (pos[None], rot[None]))[0]
        _, quat = pb.getBasePositionAndOrientation(self.robot.body,
                                                   physicsClientId=self._world.client)
        parts = [np.clip(q, -math.pi, math.pi), np.clip(dq, -100.0, 100.0), ranges,
                 np.asarray(quat)]
        if self.target == "light":
            v = rot.T @ np.array([*(self.light - pos[:2]), 0.0])
            bearing = math.atan2(v[1], v[0])
            parts.append([math.cos(bearing), math.sin(bearing),
                          min(self._light_dist(pos), 1000.0)])
        return np.concatenate(parts).astype(np.float32)

    # -- Gymnasium API -------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._world.reset()
        self.robot = build(self.genome, self._world)
        q0 = self.np_random.uniform(-0.05, 0.05, self.robot.num_dof)
        for j, a in zip(self.robot.joints, q0):
            pb.resetJointState(self.robot.body, j, float(a), 0.0,
                               physicsClientId=self._world.client)
        self._steps = 0
        pos, _ = self._head()
        self._prev = self._progress(pos)
        return self._obs(), {"x": float(pos[0]), "y": float(pos[1])}

    def step(self, action):
        a = np.asarray(action, dtype=float).reshape(-1)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError("action must be finite")
        targets = np.clip(a, -1.0, 1.0) * self.robot.limits
        for _ in range(self.frame_skip):
            apply_targets(self.robot, targets)
            self._world.step()
        self._steps += 1
        pos, _ = self._head()
        now = self._progress(pos)
        reward = now - self._prev
        self._prev = now
        terminated = bool(self.target == "light" and self._light_dist(pos) < self.light_radius)
        truncated = self._steps >= self.max_steps
        info = {"x": float(pos[0]), "y": float(pos[1])}
        if self.target == "light":
            info["light_distance"] = self._light_dist(pos)
        return self._obs(), float(reward), terminated, truncated, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        pos, _ = self._head()
        view = pb.computeViewMatrixFromYawPitchRoll(
            cameraTargetPosition=[float(pos[0]), float(pos[1]), 0.05], distance=0.9, yaw=45.0,
            pitch=-30.0, roll=0.0, upAxisIndex=2)
        proj = pb.computeProjectionMatrixFOV(fov=60.0, aspect=self.width / self.height,
                                             nearVal=0.05, farVal=20.0)
        _, _, rgba, _, _ = pb.getCameraImage(self.width, self.height, view, proj,
                                             renderer=pb.ER_TINY_RENDERER,
                                             physicsClientId=self._world.client)
        img = np.asarray(rgba, dtype=np.uint8).reshape(self.height, self.width, 4)
        return np.ascontiguousarray(img[:, :, :3])

    def close(self) -> None:
        if getattr(self, "_world", None) is not None:
            self._world.close()
            self._world = None


class CPGPolicy:
    """The genome's own brain as a policy: observation -> action in [-1, 1].

    Reads the range readings and the head quaternion from the observation, steps a
    one-robot :class:`modules.BrainBatch` by ``dt`` and returns its targets over the limits.
    """

    def __init__(self, genome: Genome, dt: float) -> None:
        self.brain = BrainBatch([genome], dt)
        self.d = self.brain.dofs[0]
        self.limit = self.brain.limit[0, : self.d].numpy()

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        d = self.d
        ranges = np.asarray(obs[2 * d: 2 * d + 2], dtype=float)[None]
        quat = np.asarray(obs[2 * d + 2: 2 * d + 6], dtype=float)
        rot = np.asarray(pb.getMatrixFromQuaternion(quat.tolist())).reshape(1, 3, 3)
        th = self.brain.step(sensor_inputs(ranges, rot, HEAD.sensor_range))[0, :d]
        return (th / self.limit).astype(np.float32)


def record_rollout(env: ModularLocomotionEnv, policy: Callable[[np.ndarray], np.ndarray] | None = None,
                   steps: int = 90, seed: int | None = 0) -> list[np.ndarray]:
    """Frames (H, W, 3 uint8) of a ``steps``-step rollout of ``env`` (rgb_array mode) under
    ``policy`` (default: the genome's CPG brain)."""
    if env.render_mode != "rgb_array":
        raise ValueError("record_rollout needs an env made with render_mode='rgb_array'")
    policy = policy if policy is not None else CPGPolicy(env.genome, env.dt)
    obs, _ = env.reset(seed=seed)
    frames = [env.render()]
    for _ in range(int(steps)):
        obs, _, term, trunc, _ = env.step(policy(obs))
        frames.append(env.render())
        if term or trunc:
            break
    return frames
