"""Target-points task: observation points to visit, negotiated by complete discrete search.

Choices: each point is worth ``value_per_point``; dim(T_i) = number of points of robot i.
A robot visits its points on a greedy nearest-neighbour open tour from its start (the cost
model, not a claim of tour optimality; the omniscient planner uses the same model, so the
ratios compare allocations, not tour heuristics). The slides negotiate these "simplest cases"
with complete discrete search: the negotiator enumerates all R^M owner vectors when that is
at most its enumeration limit (:meth:`DiscreteTask.enumerate_offers`).

Inspection: ``skill = "pose_estimation"`` (any registered skill) makes every point
need ``uses_per_point`` successful uses of that skill; the robot prices them from its measured
figures (``uses * time_per_use / success_rate``) and refuses points without the skill. No
skill (the default) keeps the task as before.
"""

from __future__ import annotations

import numpy as np

from agents.skill_registry import skill_spec
from agents.utility import PartStats
from common.checks import finite_rows
from negotiation.task import DiscreteTask

__all__ = ["TargetPointsTask", "nearest_neighbour_tour"]


def nearest_neighbour_tour(points: np.ndarray, own: np.ndarray, start) -> np.ndarray:
    """Length (m) of the greedy nearest-neighbour open tour from ``start`` through the points
    selected by each row of the boolean mask ``own`` (pop, M); vectorised over rows."""
    pop, M = own.shape
    left = own.copy()
    cur = np.tile(np.asarray(start, dtype=float), (pop, 1))
    total = np.zeros(pop)
    rows = np.arange(pop)
    for _ in range(M):
        d = np.hypot(points[None, :, 0] - cur[:, :1], points[None, :, 1] - cur[:, 1:2])
        d = np.where(left, d, np.inf)
        k = np.argmin(d, axis=1)
        step = d[rows, k]
        has = np.isfinite(step)
        if not has.any():
            break
        total += np.where(has, step, 0.0)
        cur = np.where(has[:, None], points[k], cur)
        left[rows[has], k[has]] = False
    return total


class TargetPointsTask(DiscreteTask):
    """Observation points ``[[x, y], ...]`` (m), each worth ``value_per_point``."""

    type = "target_points"
    dim_unit = "points"

    def __init__(self, points, *, value_per_point: float = 10.0, deadline_s: float | None = None,
                 horizon_s: float | None = None,
                 skill: str | None = None, uses_per_point: int = 1) -> None:
        super().__init__(deadline_s=deadline_s, horizon_s=horizon_s)
        self.skill = None if skill is None else skill_spec(skill).name
        if isinstance(uses_per_point, bool) or not isinstance(uses_per_point, (int, np.integer)) or uses_per_point < 1:
            raise ValueError(f"uses_per_point must be an integer >= 1, got {uses_per_point!r}")
        self.uses_per_point = int(uses_per_point)
        p = finite_rows("target points", points, "[x, y]", width=2)
        if not (np.isfinite(value_per_point) and value_per_point > 0):
            raise ValueError(f"value_per_point must be finite and > 0, got {value_per_point}")
        self.points = p
        self.value_per_point = float(value_per_point)
        self._weights = np.ones(len(p))

    def part_stats(self, X, R: int, i: int, position) -> PartStats:
        own = self.owners(X, R) == i
        n = own.sum(axis=1).astype(float)
        zero = np.zeros(len(own))
        uses = {} if self.skill is None else {self.skill: self.uses_per_point * n}
        return PartStats(dim=n, reward=self.value_per_point * n, travel_m=zero,
                         path_m=nearest_neighbour_tour(self.points, own, position), sweep_m2=zero,
                         skill_uses=uses)

    def to_json(self) -> dict:
        out = {**super().to_json(), "points": self.points.tolist(), "value_per_point": self.value_per_point}
        if self.skill is not None:
            out.update(skill=self.skill, uses_per_point=self.uses_per_point)
        return out
