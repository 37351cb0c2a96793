"""The viability test before birth (EvoSphere: "the genome must pass a viability test in
simulation. If it fails the test it is discarded – a function akin to miscarriage").

The child is built and simulated alone in a sandbox (:func:`ecosystem.sandbox.rollout`) for
``viability.settle`` s and measured over the next ``viability.seconds`` s (the settling keeps a
body's first fall out of its speed). It is a miscarriage when it cannot be built (invalid genome, a body
pybullet refuses, or more modules than the world allows), when two of its non-adjacent modules
overlap by more than ``penetration`` m at a sampled tick (self-collision), when physics blows
up, or when its head moves slower than ``min_speed`` m/s (cannot move).
"""

from __future__ import annotations

from dataclasses import dataclass

from ecosystem.sandbox import rollout
from ecosystem.settings import ViabilitySettings
from modules.genome import Genome, InvalidGenome, validate

__all__ = ["Verdict", "viability_test", "REASONS"]

REASONS = ("cannot_build", "self_collision", "exploded", "cannot_move")


@dataclass
class Verdict:
    """Outcome: ``viable``, the ``reason`` when not (one of :data:`REASONS`) and the sandbox
    speed in m/s."""

    viable: bool
    reason: str | None
    speed: float


def viability_test(genome: Genome, cfg: ViabilitySettings, *, substeps: int,
                   max_modules: int = 64, physics=None) -> Verdict:
    """Test ``genome`` in a sandbox; see the module docstring."""
    try:
        validate(genome)
        if genome.num_modules > max_modules:
            raise InvalidGenome(f"{genome.num_modules} modules > {max_modules}")
        (res,) = rollout([genome], cfg.seconds, substeps=substeps, check_self_collision=True,
                         penetration=cfg.penetration, physics=physics, settle=cfg.settle)
    except (InvalidGenome, RuntimeError, TypeError):
        return Verdict(False, "cannot_build", 0.0)
    if res.self_collision:
        return Verdict(False, "self_collision", res.speed)
    if res.exploded:
        return Verdict(False, "exploded", 0.0)
    if res.speed < cfg.min_speed:
        return Verdict(False, "cannot_move", res.speed)
    return Verdict(True, None, res.speed)
