"""Foraging task: indivisible objects ``(x, y, value[, mass])`` to fetch (slides Fig. 1b).

Choices: an offer gives each object an owner (:class:`negotiation.task.DiscreteTask`);
dim(T_i) = total value of robot i's objects. A robot fetches its objects one at a time and
brings each back to its start (a depot at its position): path = Σ 2·|object − start|. That
cost is separable per object, which keeps the omniscient planner exact by enumeration.
An object heavier than the robot's payload makes the part unacceptable. Mass defaults to
1 kg; reward = value (value units).

Picking: ``skill = "bin_picking"`` (any registered skill) makes every object need
one successful use of that skill (priced from the robot's measured figures as expected
retries, refused without the skill). No skill (the default) keeps the task as before.
"""

from __future__ import annotations

import numpy as np

from agents.skill_registry import skill_spec
from agents.utility import PartStats
from negotiation.task import DiscreteTask

__all__ = ["ForagingTask"]


class ForagingTask(DiscreteTask):
    """Objects ``[[x, y, value], ...]`` or ``[[x, y, value, mass_kg], ...]``."""

    type = "foraging"
    dim_unit = "value"

    def __init__(self, objects, *, deadline_s: float | None = None,
                 horizon_s: float | None = None, skill: str | None = None) -> None:
        super().__init__(deadline_s=deadline_s, horizon_s=horizon_s)
        self.skill = None if skill is None else skill_spec(skill).name
        try:
            o = np.asarray(objects, dtype=float)
        except (TypeError, ValueError):
            raise ValueError("foraging objects must be rows [x, y, value] or [x, y, value, mass]") from None
        if o.ndim != 2 or o.shape[0] < 1 or o.shape[1] not in (3, 4):
            raise ValueError(f"foraging objects must be rows [x, y, value(, mass)], got shape {o.shape}")
        if not np.all(np.isfinite(o)):
            raise ValueError("foraging objects must be finite")
        if np.any(o[:, 2] <= 0):
            raise ValueError(f"foraging object values must be > 0, got {o[:, 2].tolist()}")
        if o.shape[1] == 3:
            o = np.concatenate([o, np.ones((len(o), 1))], axis=1)
        if np.any(o[:, 3] <= 0):
            raise ValueError("foraging object masses must be > 0 kg")
        self.objects = o
        self._weights = o[:, 2].copy()

    def part_stats(self, X, R: int, i: int, position) -> PartStats:
        own = self.owners(X, R) == i                                  # (pop, M)
        d = np.hypot(self.objects[:, 0] - position[0], self.objects[:, 1] - position[1])
        zero = np.zeros(len(own))
        return PartStats(dim=own @ self._weights, reward=own @ self._weights, travel_m=zero,
                         path_m=own @ (2.0 * d), sweep_m2=zero,
                         max_mass=np.where(own, self.objects[None, :, 3], 0.0).max(axis=1),
                         skill_uses={} if self.skill is None else {self.skill: own.sum(axis=1).astype(float)})

    def to_json(self) -> dict:
        out = {**super().to_json(), "objects": self.objects.tolist()}
        if self.skill is not None:
            out["skill"] = self.skill
        return out
