"""Robot school: staged lifetime learning of a newborn's brain in a private sandbox (seed 000,
slides 3.3: newborns learn "how to move, to find energy sources, to find mates ... before being
released into the world"; EvoSphere feature 4, lifetime learning).

Every rollout runs the brain for ``school.settle`` s before its measured window of
``school.seconds`` s (:mod:`ecosystem.sandbox`), so that a stage rewards moving, not falling
over from the build pose.

Stages, in the order of ``school.stages`` (each may be left out):

- ``move``: fitness = speed of the head over the window in any direction, m/s;
- ``source``: a post like an energy source stands ``target_distance`` m ahead; fitness = how
  fast the head closed on it, ``(d_start - d_end) / seconds`` m/s;
- ``mate``: the same with a box the size of a robot's head (what a mate looks like to the
  range sensors).

Each stage is a (1 + lambda)-ES over the brain parameters (:func:`modules.param_vector`: CPG
frequency, coupling, network weights and every module's amplitude/phase/offset) with the
Gaussian mutation of :func:`evolution.ea.gaussian_mutation` (step ``sigma`` of each range,
every gene) and :func:`evolution.ea.reflect_to_bounds`. Generation 0 evaluates the current
brain together with the first ``lambda`` children (one batch); the best of parent and
children becomes the parent. The budget is bounded: ``1 + generations * offspring`` rollouts
per stage. The stage's result (fitness before and after, rollouts used) is returned as a
:class:`StageReport` for the log. Choice: elitist (1 + lambda) because with a handful of
rollouts per stage it never forgets what an earlier stage taught; stages share one brain, so
later stages start from what the earlier ones learned, and a later stage's child is only kept
when it does at least as well at that stage.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ecosystem.sandbox import SandboxResult, rollout
from ecosystem.settings import SchoolSettings
from evolution.ea import gaussian_mutation, reflect_to_bounds
from modules.genome import Genome
from modules.operators import param_bounds, param_vector, with_params

__all__ = ["StageReport", "stage_fitness", "learn_stage", "school", "school_job"]

_TARGET = {"move": None, "source": "source", "mate": "mate"}


@dataclass
class StageReport:
    """What one stage taught: fitness (m/s) of the brain before and after, rollouts used."""

    stage: str
    before: float
    after: float
    rollouts: int

    def to_dict(self) -> dict:
        return asdict(self)


def stage_fitness(stage: str, res: SandboxResult, seconds: float) -> float:
    """Fitness of one rollout for ``stage`` (m/s, higher is better; 0 when physics blew up)."""
    if res.exploded:
        return 0.0
    if stage == "move":
        return res.speed
    return (res.start_distance - res.end_distance) / seconds


def learn_stage(genome: Genome, stage: str, cfg: SchoolSettings, rng: np.random.Generator, *,
                substeps: int, generations: int | None = None,
                locked: set | None = None, physics=None) -> tuple[Genome, StageReport]:
    """One school stage on ``genome``'s brain; returns the taught genome and the report.
    ``physics``: the sandbox's :class:`ecosystem.settings.PhysicsSettings` (None: default)."""
    if stage not in _TARGET:
        raise ValueError(f"unknown school stage {stage!r}; stages are {list(_TARGET)}")
    gens = cfg.generations if generations is None else generations
    bounds = param_bounds(genome)
    x = param_vector(genome)
    lam = cfg.offspring

    def evaluate(rows: np.ndarray) -> np.ndarray:
        gs = [with_params(genome, r) for r in rows]
        res = rollout(gs, cfg.seconds, substeps=substeps, target=_TARGET[stage],
                      distance=cfg.target_distance,
                      locked=[locked or set()] * len(gs), physics=physics,
                      settle=cfg.settle)
        return np.array([stage_fitness(stage, r, cfg.seconds) for r in res])

    def children() -> np.ndarray:
        pop = np.repeat(x[None, :], lam, axis=0)
        return reflect_to_bounds(gaussian_mutation(pop, cfg.sigma, 1.0, bounds, rng), bounds)

    if gens == 0:
        f0 = float(evaluate(x[None, :])[0])
        return genome.copy(), StageReport(stage, f0, f0, 1)
    kids = children()
    f = evaluate(np.vstack([x[None, :], kids]))
    before, fx, used = float(f[0]), float(f[0]), 1 + lam
    j = int(np.argmax(f[1:]))
    if f[1 + j] > fx:
        x, fx = kids[j], float(f[1 + j])
    for _ in range(gens - 1):
        kids = children()
        f = evaluate(kids)
        used += lam
        j = int(np.argmax(f))
        if f[j] > fx:
            x, fx = kids[j], float(f[j])
    return with_params(genome, x), StageReport(stage, before, fx, used)


def school(genome: Genome, cfg: SchoolSettings, rng: np.random.Generator, *,
           substeps: int, physics=None) -> tuple[Genome, list[StageReport]]:
    """All stages of ``cfg.stages`` in order; returns the taught genome and one report per
    stage."""
    reports = []
    g = genome
    for stage in cfg.stages:
        g, rep = learn_stage(g, stage, cfg, rng, substeps=substeps, physics=physics)
        reports.append(rep)
    return g, reports


def school_job(args: tuple) -> tuple[Genome, list[StageReport]]:
    """:func:`school` from plain values, for a worker process: ``(genome JSON, school settings
    dict, seed, substeps, physics settings dict)``; the rng is ``default_rng(seed)``, so the
    result does not depend on where it runs."""
    from ecosystem.settings import PhysicsSettings

    genome_json, school_cfg, seed, substeps, physics = args
    return school(Genome.from_json(genome_json), SchoolSettings.model_validate(school_cfg),
                  np.random.default_rng(seed), substeps=substeps,
                  physics=PhysicsSettings.model_validate(physics))
