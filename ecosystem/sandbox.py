"""Private sandbox rollouts: a robot alone on a flat floor (the robot school, the viability
test, re-learning after a fault), many candidates at once.

Each candidate gets its own :class:`modules.World` (from a per-process pool, cleared before
every rollout with :meth:`modules.World.clear`, which keeps the ground and the shapes and resets
now and then: a rollout in a cleared or reset world equals one in a fresh world, bit for bit),
so a candidate's result does not depend on the others in its batch; all candidates' brains are
stepped as one :class:`modules.BrainBatch`, with the same control law and tick as the ecosystem
(:mod:`ecosystem.control`). A *target* (a post like an energy source, or a box the size of a
robot's head, like a mate) may stand ``distance`` m straight ahead of the head.

Settling (``settle`` s): a body is built in its rest pose, all joints at zero, and many bodies
do not rest that way: they topple under gravity, or their gait throws them over in its first
second, and the head travels 0.1-0.35 m doing so. Over a 1.5-s test that fall reads as 0.1-0.24
m/s, more than most bodies ever walk (``benchmarks/ecosystem_transfer.py``). With ``settle`` >
0 the brain runs for ``settle`` s first and every figure is measured from where the head is
then, over the next ``seconds`` s, as :func:`modules.simulate` measures a gait after settling;
``settle = 0`` measures from the build pose.

Measured per candidate: horizontal displacement of the head (m), its speed over the measured
window (m/s), the distance to the target at the start of the window and at the end (m), whether
physics blew up
(non-finite or > 50 m) and, when asked, whether two non-adjacent modules overlapped by more than
``penetration`` m at one of the sampled ticks (self-collision; modules of one body do not
collide in pybullet, so the test asks for their closest points).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as pb

from ecosystem.control import dof_keys, drive, module_links, pad_robots, read_joints, sense
from ecosystem.world import POST_HEIGHT, POST_RADIUS
from modules.brain import BrainBatch
from modules.genome import Genome, layout
from modules.parts import HEAD
from modules.phenotype import SOLVER_ITERATIONS, TIME_STEP, WorldPool, build, remove

__all__ = ["SandboxResult", "rollout", "self_collides"]

TARGETS = (None, "source", "mate")


@dataclass
class SandboxResult:
    """One rollout: displacement (m), speed (m/s), distance to the target at start and end
    (m; the start distance when there is no target), blow-up and self-collision flags."""

    displacement: float
    speed: float
    start_distance: float
    end_distance: float
    exploded: bool
    self_collision: bool


#: the sandbox's own worlds (apart from :func:`modules.simulate`'s: their physics may differ)
_POOL = WorldPool()
_worlds = _POOL.take


def self_collides(robot, genome: Genome, penetration: float) -> bool:
    """Whether two modules of ``robot`` that are not parent and child overlap by more than
    ``penetration`` m now."""
    links = module_links(genome)
    placed = layout(genome)
    parent = {p.path: p.parent for p in placed}
    paths = [p.path for p in placed]
    c = robot.world.client
    for i, a in enumerate(paths):
        for b in paths[i + 1:]:
            if parent[b] == a or parent[a] == b:
                continue
            cps = pb.getClosestPoints(robot.body, robot.body, 0.0, links[a], links[b],
                                      physicsClientId=c)
            if any(cp[8] < -penetration for cp in cps):
                return True
    return False


def rollout(genomes: list[Genome], seconds: float, *, substeps: int, target: str | None = None,
            distance: float = 0.8, locked: list[set] | None = None,
            check_self_collision: bool = False, penetration: float = 0.005,
            friction: float = 1.0, physics=None, settle: float = 0.0) -> list[SandboxResult]:
    """Roll every genome out alone for ``settle + seconds`` s and measure the last ``seconds``
    (see the module docstring). ``locked``:
    per genome, the DOF keys ``(path, k)`` held locked (a fault being re-learned);
    ``physics``: an :class:`ecosystem.settings.PhysicsSettings` (None: the default engine
    step and iterations)."""
    if target not in TARGETS:
        raise ValueError(f"target must be one of {TARGETS}, got {target!r}")
    if not settle >= 0.0:
        raise ValueError(f"settle must be >= 0 s, got {settle!r}")
    if not genomes:
        return []
    ts = TIME_STEP if physics is None else physics.time_step
    iters = SOLVER_ITERATIONS if physics is None else physics.solver_iterations
    worlds = _worlds(len(genomes), ts, iters)
    robots = []
    try:
        for w in worlds[:len(genomes)]:
            w.clear()          # as good as a fresh world (modules.World.clear), cheaper
        robots = [build(g, w) for g, w in zip(genomes, worlds)]
        tgt_xy = []
        for r, w in zip(robots, worlds):
            c = w.client
            p = np.asarray(r.start)
            t = p[:2] + np.array([distance, 0.0])
            tgt_xy.append(t)
            if target == "source":
                col = pb.createCollisionShape(pb.GEOM_CYLINDER, radius=POST_RADIUS,
                                              height=POST_HEIGHT, physicsClientId=c)
                pb.createMultiBody(0, col, -1, [t[0], t[1], POST_HEIGHT / 2], physicsClientId=c)
            elif target == "mate":
                h = HEAD.size / 2
                col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[h] * 3,
                                              physicsClientId=c)
                pb.createMultiBody(0, col, -1, [t[0], t[1], h + 0.005], physicsClientId=c)
        tgt_xy = np.asarray(tgt_xy)
        dt = substeps * worlds[0].time_step
        n_ticks = max(1, int(round(seconds / dt)))
        n_settle = int(round(settle / dt))
        brains = BrainBatch(genomes, dt)
        keys = [dof_keys(g) for g in genomes]
        pad = pad_robots(robots, brains.d, locked, keys)
        start = built = np.array([r.start for r in robots])
        d0 = d_build = np.linalg.norm(start[:, :2] - tgt_xy, axis=1)
        collided = np.zeros(len(robots), dtype=bool)
        total = n_settle + n_ticks
        sample = max(1, total // 6)
        for k in range(total):
            pos, _, inputs = sense(robots, shared_world=False)
            if n_settle and k == n_settle:         # the measured window starts here
                start = pos.copy()
                d0 = np.linalg.norm(start[:, :2] - tgt_xy, axis=1)
            targets = brains.step(inputs)
            q, _, _ = read_joints(robots, brains.d)
            drive(robots, targets, q, pad)
            for w in worlds[:len(robots)]:
                w.step(substeps)
            if check_self_collision and (k + 1) % sample == 0:
                for i, (r, g) in enumerate(zip(robots, genomes)):
                    if not collided[i]:
                        collided[i] = self_collides(r, g, penetration)
        pos, _, _ = sense(robots, shared_world=False)
        out = []
        for i in range(len(robots)):
            rel = pos[i] - start[i]
            bad = not np.all(np.isfinite(rel)) or np.abs(pos[i] - built[i]).max() > 50.0
            disp = 0.0 if bad else float(np.linalg.norm(rel[:2]))
            if bad:
                d_start = d1 = float(d_build[i])
            else:
                d_start, d1 = float(d0[i]), float(np.linalg.norm(pos[i, :2] - tgt_xy[i]))
            out.append(SandboxResult(disp, disp / (n_ticks * dt), d_start, d1,
                                     bool(bad), bool(collided[i])))
        return out
    finally:
        for r in robots:      # the next rollout clears the world anyway
            remove(r)
