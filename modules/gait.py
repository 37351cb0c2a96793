"""An evolved body's gait, measured: forward speed and energy per metre on flat and rough ground.

:func:`measure_gait` rolls a genome out in pybullet with its own brain (the rollout of
:func:`modules.simulate`, same control rate and settling time) and returns its
:class:`GaitFigures`: ``speed`` (m/s, forward speed of the head after settling, exactly
:func:`modules.simulate`'s figure) and ``energy_per_m`` (J/m) from the joints' work.
:func:`ecosystem.walker_capabilities` turns these figures into the plain capabilities record
with which an evolved robot joins a team.

Energy (choice; the modules' simulator has no energy model): the mechanical power of the
joints ``Σ |τ_k ω_k|`` (N m × rad/s, the applied motor torque and joint velocity read every
control step) integrated over the measuring window (after ``settle``), divided by a drive
efficiency ``efficiency`` (:data:`EFFICIENCY`, 0.5, a small geared servo), plus ``idle_w`` per
module of electronics (:data:`IDLE_W_PER_MODULE`, 0.2 W), divided by the distance walked.

Terrain: the flat figures come from a rollout on the plane; the rough figures from the same
rollout, same brain, same energy model, on the heightfield of :mod:`modules.terrain`
(:data:`ROUGH`: 2 cm RMS bumps about one module wide, the body built on a flat start pad just
larger than its reach, :func:`rough_terrain_for`), pooled over terrain seeds (one heightfield
is one sample of the ground; the walker's speed on single seeds varies by some ±20 %; an
evolved robot's rough figures are pooled over :data:`ROUGH_SEEDS`).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from modules.genome import Genome, layout
from modules.parts import CELL
from modules.terrain import RoughTerrain

__all__ = ["EFFICIENCY", "IDLE_W_PER_MODULE", "ROUGH", "ROUGH_SEEDS", "GaitFigures", "body_reach",
           "measure_gait", "rough_terrain_for"]

EFFICIENCY = 0.5
IDLE_W_PER_MODULE = 0.2
#: the heightfield of the rough-terrain rollout (2 cm RMS bumps one module wide, seed 0, a flat
#: start pad of 0.35 m radius at the origin; :mod:`modules.terrain`)
ROUGH = RoughTerrain()
#: terrain seeds an evolved robot's rough figures are pooled over
ROUGH_SEEDS = (0, 1, 2)


class GaitFigures(dict):
    """speed (m/s), distance_m (m), seconds measured (s), mechanical_j, energy_j, energy_per_m
    (J/m; inf when it did not move forward), terrain ("flat" or "rough")."""


def body_reach(genome: Genome) -> float:
    """Horizontal reach (m) of ``genome``'s rest pose from its head's centre: the farthest
    module cell centre plus a module's half diagonal (the start pad must hold the whole body)."""
    cells = np.array([p.cell for p in layout(genome)], dtype=float)
    return float(np.hypot(cells[:, 0], cells[:, 1]).max() * CELL + CELL / math.sqrt(2))


def rough_terrain_for(genome: Genome, seed: int = 0, base: RoughTerrain | None = None) -> RoughTerrain:
    """The heightfield a rough rollout of ``genome`` runs on: ``base`` (default :data:`ROUGH`)
    with terrain seed ``seed`` and a start pad at least the body's reach (:func:`body_reach`)
    plus 5 cm, so the body is built on level ground and meets the bumps as soon as it walks."""
    base = ROUGH if base is None else base
    return replace(base, seed=int(seed), pad_radius_m=max(base.pad_radius_m, body_reach(genome) + 0.05))


def _rollout(genome: Genome, world, seconds: float, control_hz: float, settle: float) -> tuple[float, float, float]:
    """One rollout in ``world``: (forward distance after settling m, measured time s, joint work J)."""
    import pybullet as pb

    from modules.brain import BrainBatch, sensor_inputs
    from modules.parts import HEAD
    from modules.phenotype import apply_targets, build, head_poses, joint_states, read_ranges, remove

    robot = build(genome, world)
    steps_per_ctrl = max(1, int(round(1.0 / (control_hz * world.time_step))))
    ctrl_dt = steps_per_ctrl * world.time_step
    n_ctrl = int(round(seconds / ctrl_dt))
    settle_k = int(round(settle / ctrl_dt))
    brains = BrainBatch([genome], ctrl_dt)
    start = np.array(robot.start)
    x_settle = 0.0
    work = 0.0
    for k in range(n_ctrl):
        pos, rot = head_poses([robot])
        ranges = read_ranges([robot], (pos, rot))
        targets = brains.step(sensor_inputs(ranges, rot, HEAD.sensor_range))
        if robot.joints:
            apply_targets(robot, targets[0, : robot.num_dof], joint_states(robot)[0])
        world.step(steps_per_ctrl)
        if robot.joints and k >= settle_k:
            st = pb.getJointStates(robot.body, robot.joints, physicsClientId=world.client)
            work += sum(abs(s[1] * s[3]) for s in st) * ctrl_dt
        if k + 1 == settle_k:
            x_settle = float(head_poses([robot])[0][0, 0] - start[0])
    final = head_poses([robot])[0][0]
    dur = n_ctrl * ctrl_dt - settle_k * ctrl_dt
    dist = float(final[0] - start[0] - x_settle)
    if not math.isfinite(dist) or np.abs(final - start).max() > 50.0:
        raise ValueError(f"genome {genome.hash()}: the rollout blew up (physics)")
    remove(robot)
    return dist, dur, work


def measure_gait(genome: Genome, seconds: float = 3.0, *, control_hz: float = 60.0, settle: float = 0.5,
                 efficiency: float = EFFICIENCY, idle_w_per_module: float = IDLE_W_PER_MODULE,
                 terrain: str = "flat", rough: RoughTerrain | None = None,
                 rough_seeds: tuple[int, ...] = (0,)) -> GaitFigures:
    """Roll ``genome`` out (as :func:`modules.simulate` does) and measure its speed and the
    energy it spends per metre (see module docstring).

    ``terrain="flat"``: one rollout on the plane. ``terrain="rough"``: one rollout per seed of
    ``rough_seeds`` on the heightfield ``rough`` (default :func:`rough_terrain_for` the body:
    :data:`ROUGH` with a start pad that holds it) re-seeded with that seed, pooled: speed =
    total forward distance / total measured time, energy_per_m = total energy / total distance
    (``per_seed_speed`` lists each rollout's speed)."""
    from modules.phenotype import World

    if not seconds > 0 or not 0 <= settle < seconds:
        raise ValueError(f"need seconds > 0 and 0 <= settle < seconds, got {seconds}, {settle}")
    if terrain not in ("flat", "rough"):
        raise ValueError(f"terrain must be 'flat' or 'rough', got {terrain!r}")
    if rough is not None and terrain != "rough":
        raise ValueError("a rough terrain spec was given for a flat rollout (pass terrain='rough')")
    seeds = tuple(rough_seeds) if terrain == "rough" else (None,)
    if not seeds:
        raise ValueError("rough_seeds must name at least one terrain seed")
    dists, durs, works = [], [], []
    for sd in seeds:
        spec = None
        if sd is not None:
            spec = rough_terrain_for(genome, sd) if rough is None else replace(rough, seed=int(sd))
        world = World(terrain=spec)
        try:
            d, t, w = _rollout(genome, world, seconds, control_hz, settle)
        finally:
            world.close()
        dists.append(d); durs.append(t); works.append(w)
    dist, dur, work = float(sum(dists)), float(sum(durs)), float(sum(works))
    energy = work / efficiency + idle_w_per_module * genome.num_modules * dur
    out = GaitFigures(speed=dist / dur, distance_m=dist, seconds=dur, mechanical_j=work, energy_j=energy,
                      energy_per_m=energy / dist if dist > 0 else math.inf, terrain=terrain)
    if terrain == "rough":
        out["per_seed_speed"] = [d / t for d, t in zip(dists, durs)]
        out["terrain_seeds"] = list(seeds)
    return out
