"""Rollouts: many robots in one pybullet world, their brains stepped as one batch.

:func:`simulate` builds every genome at the origin of its own
:class:`~modules.phenotype.World` (one pybullet client each) and runs ``seconds`` of
simulated time: every control step (``control_hz``) it reads all heads and range sensors,
steps the :class:`~modules.brain.BrainBatch` once for all robots (one batched computation),
and sends each robot its joint targets; physics runs at the fixed 1/240 s step in between.

Choice: one world per robot rather than many robots in one world, because a robot's rollout
then does not depend on which other robots share its batch (in a shared world the offset
position alone changes the floating-point result), so a genome's fitness is the same
whatever the batching, chunking or evaluator; the cost of stepping N small worlds is about
that of one world with N bodies. The worlds come from a per-process pool and are cleared
after each rollout (:meth:`modules.World.clear`: bodies removed, ground and shapes kept, a
full ``resetSimulation`` now and then), because opening a client is ~50x slower; a rollout
in a cleared world equals one in a fresh world (tested).

Fitness (choice): *forward speed* = displacement of the head along +x (the direction the
head faces at build) from the end of a settling time ``settle`` to the end, divided by that
time, in m/s; also in body lengths per second (``speed_bl``, divided by the body's longest
horizontal extent). A rollout whose state stops being finite or whose head leaves
[-50, 50] m (a physics blow-up) scores 0 and is flagged ``exploded``.

:func:`evaluate_json` is the module-level, picklable entry point that evaluators map over
chunks of genomes (JSON text in, plain dicts out), so the same chunk gives the same results
on any evaluator.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from modules.brain import BrainBatch, sensor_inputs
from modules.genome import Genome
from modules.parts import HEAD
from modules.phenotype import (WorldPool, apply_targets, build, head_poses, joint_states,
                               read_ranges, remove)

__all__ = ["RolloutResult", "simulate", "evaluate_json", "simulation_worlds"]


@dataclass
class RolloutResult:
    """What one rollout measured: speed (m/s) and in body lengths/s, the forward distance
    (m), the body length (m), the head trajectory ``(T, 3)`` sampled every ``record_dt`` s
    (relative to the start position) and whether physics blew up."""

    hash: str
    speed: float
    speed_bl: float
    distance: float
    body_length: float
    seconds: float
    num_modules: int
    num_dof: int
    exploded: bool = False
    trajectory: list[list[float]] = field(default_factory=list)

    def to_dict(self) -> dict:
        return asdict(self)


def simulate(genomes: list[Genome], seconds: float = 4.0, *, control_hz: float = 60.0,
             settle: float = 0.5, record_dt: float = 0.1,
             control: bool = True) -> list[RolloutResult]:
    """Roll out every genome for ``seconds`` s of simulated time in one world; see the
    module docstring. ``control=False`` steps the bodies with no brain (for benchmarks)."""
    if not genomes:
        return []
    if not seconds > 0 or not 0 <= settle < seconds:
        raise ValueError(f"need seconds > 0 and 0 <= settle < seconds, got {seconds}, {settle}")
    worlds = _worlds(len(genomes))
    try:
        robots = [build(g, w) for g, w in zip(genomes, worlds)]
        time_step = worlds[0].time_step
        steps_per_ctrl = max(1, int(round(1.0 / (control_hz * time_step))))
        ctrl_dt = steps_per_ctrl * time_step
        n_ctrl = int(round(seconds / ctrl_dt))
        brains = BrainBatch(genomes, ctrl_dt) if control else None
        rec_every = max(1, int(round(record_dt / ctrl_dt)))
        settle_k = int(round(settle / ctrl_dt))
        start = np.array([r.start for r in robots])
        traj: list[np.ndarray] = [np.zeros((len(robots), 3))]
        x_settle = np.zeros(len(robots))
        exploded = np.zeros(len(robots), dtype=bool)
        for k in range(n_ctrl):
            if brains is not None:
                pos, rot = head_poses(robots)
                ranges = np.concatenate([read_ranges([r], (pos[i:i + 1], rot[i:i + 1]))
                                         for i, r in enumerate(robots)])
                targets = brains.step(sensor_inputs(ranges, rot, HEAD.sensor_range))
                for i, r in enumerate(robots):
                    if r.joints:
                        apply_targets(r, targets[i, : r.num_dof], joint_states(r)[0])
            for w in worlds:
                w.step(steps_per_ctrl)
            if k + 1 == settle_k or (k + 1) % rec_every == 0 or k + 1 == n_ctrl:
                pos, _ = head_poses(robots)
                rel = pos - start
                bad = ~np.all(np.isfinite(rel), axis=1) | (np.abs(rel).max(axis=1) > 50.0)
                exploded |= bad
                if k + 1 == settle_k:
                    x_settle = rel[:, 0].copy()
                if (k + 1) % rec_every == 0:
                    traj.append(np.where(np.isfinite(rel), rel, 0.0))
        final, _ = head_poses(robots)
        rel = final - start
        dur = n_ctrl * ctrl_dt - settle_k * ctrl_dt
        out = []
        for i, (g, r) in enumerate(zip(genomes, robots)):
            dist = float(rel[i, 0] - x_settle[i])
            ok = not exploded[i] and np.isfinite(dist)
            speed = dist / dur if ok else 0.0
            out.append(RolloutResult(
                hash=g.hash(), speed=float(speed), speed_bl=float(speed / r.body_length),
                distance=dist if ok else 0.0, body_length=r.body_length,
                seconds=float(n_ctrl * ctrl_dt), num_modules=g.num_modules,
                num_dof=r.num_dof, exploded=bool(exploded[i]),
                trajectory=[[round(float(v), 6) for v in t[i]] for t in traj]))
        for r in robots:
            remove(r)
        return out
    finally:
        for w in worlds:
            w.clear()             # bit for bit a fresh world for the next rollout (World.clear)


#: this process's worlds for :func:`simulate` (default physics)
_POOL = WorldPool()
_worlds = _POOL.take


def simulation_worlds(n: int) -> list:
    """The first ``n`` of this process's pooled :class:`~modules.phenotype.World` objects that
    :func:`simulate` steps (default physics; opened on first use), for callers that time raw
    stepping of the same worlds (``benchmarks/modules.py``)."""
    return _worlds(n)


def evaluate_json(job: tuple) -> list[dict]:
    """Evaluator entry point: ``(genome JSON texts, seconds, control_hz[, settle])`` ->
    result dicts (:meth:`RolloutResult.to_dict`), in order."""
    texts, seconds, control_hz, *rest = job
    settle = rest[0] if rest else 0.5
    genomes = [Genome.from_json(t) for t in texts]
    return [r.to_dict() for r in simulate(genomes, seconds, control_hz=control_hz,
                                          settle=settle)]
