"""Jobs task: indivisible jobs of different kinds, each priced from the capabilities it needs.

One mission mixes sub-tasks that need different capabilities, and each robot prices
a sub-task from what it needs. A job is one of

- ``survey`` — sweep an area (``area_m2`` at ``at``; finds the objects there): needs a
  footprint sensor; time = area / (speed * footprint);
- ``inspect`` — take ``uses`` pose estimates of an object at ``at``: needs the skill
  ``pose_estimation``;
- ``pick`` — pick ``uses`` objects from the bin at ``at``: needs ``bin_picking``;
- ``carry`` — carry ``uses`` objects of ``mass`` kg, one at a time, from ``at`` to ``to``:
  needs the payload; path = (2 * uses - 1) * |to - at| (back and forth, ending at ``to``).

Every job lies on a terrain (``flat`` or ``rough``); a job on rough terrain requires the
skill ``"terrain:rough"`` (see :mod:`agents.capabilities`), and its work — a carry's inner path,
a survey's area — is priced at the robot's rough-terrain speed (``PartStats.rough_path_m``,
``rough_sweep_m2``; :func:`agents.utility.evaluate_part`). Travel between jobs (the tour's legs
from the start and between exit and entry points) is priced at the flat speed (choice: a job's
``terrain`` says where its work lies, not what lies between the sites; a map with terrain
regions along the way is the task world's business, not this price's). With no rough job the
stats are exactly as before (no rough fields). ``skill`` overrides the kind's skill
(any registered skill name, so a new skill plugs in here as data). Skill uses are priced by
the robot (:func:`agents.utility.evaluate_part`): ``uses * time_per_use / success_rate``,
refused without the skill.

Choices: an offer gives each job an owner (:class:`negotiation.task.DiscreteTask`); dim(T_i)
= the value of robot i's jobs (``value``, default 100 each). A robot does its jobs on a greedy
nearest-neighbour open tour from its start: it goes to the nearest job's entry point ``at``
and leaves from its exit point (``to`` for carries, ``at`` otherwise). The order of work the
mission imposes (survey before pick before carry) is not part of the price: it is the
executor's business (waiting), which the price cannot know without the others' private plans.
"""

from __future__ import annotations

from typing import Mapping

import numpy as np

from agents.skill_registry import skill_spec
from agents.utility import PartStats
from common.checks import point2
from negotiation.task import DiscreteTask

__all__ = ["JobsTask", "JOB_KINDS", "JOB_KEYS"]

#: job kind -> the skill it uses (None: no skill use)
JOB_KINDS: dict[str, str | None] = {"survey": None, "inspect": "pose_estimation", "pick": "bin_picking",
                                    "carry": None}
#: the keys a job dict may have
JOB_KEYS = frozenset({"kind", "at", "to", "area_m2", "uses", "mass", "terrain", "value", "skill", "name"})


class JobsTask(DiscreteTask):
    """Jobs ``[{kind, at, ...}, ...]`` (see module docstring for the keys of each kind)."""

    type = "jobs"
    dim_unit = "value"

    def __init__(self, jobs, *, deadline_s: float | None = None,
                 horizon_s: float | None = None) -> None:
        super().__init__(deadline_s=deadline_s, horizon_s=horizon_s)
        if isinstance(jobs, Mapping) or not hasattr(jobs, "__len__") or len(jobs) < 1:
            raise ValueError("jobs must be a non-empty list of job tables")
        M = len(jobs)
        self.jobs: list[dict] = []
        self.entry = np.zeros((M, 2))
        self.exit = np.zeros((M, 2))
        self.inner_m = np.zeros(M)
        self.area = np.zeros(M)
        self.mass = np.zeros(M)
        self.value = np.zeros(M)
        self.rough = np.zeros(M, bool)
        self.uses: dict[str, np.ndarray] = {}
        for m, j in enumerate(jobs):
            if not isinstance(j, Mapping):
                raise ValueError(f"job {m} must be a table, got {j!r}")
            unknown = set(j) - JOB_KEYS
            if unknown:
                raise ValueError(f"job {m}: unknown key(s) {sorted(unknown)}; allowed: {sorted(JOB_KEYS)}")
            kind = j.get("kind")
            if kind not in JOB_KINDS:
                raise ValueError(f"job {m}: unknown kind {kind!r}; allowed: {', '.join(JOB_KINDS)}")
            at = np.asarray(point2(f"job {m} 'at'", j.get("at")))
            to = np.asarray(point2(f"job {m} 'to'", j["to"])) if kind == "carry" else at
            if kind == "carry" and "to" not in j:
                raise ValueError(f"job {m}: a carry needs 'to'")
            uses = j.get("uses", 1)
            if isinstance(uses, bool) or not isinstance(uses, (int, np.integer)) or uses < 1:
                raise ValueError(f"job {m}: uses must be an integer >= 1, got {uses!r}")
            area = float(j.get("area_m2", 0.0))
            if kind == "survey" and not (np.isfinite(area) and area > 0):
                raise ValueError(f"job {m}: a survey needs area_m2 > 0, got {j.get('area_m2')!r}")
            mass = float(j.get("mass", 1.0 if kind == "carry" else 0.0))
            value = float(j.get("value", 100.0))
            if not (np.isfinite(mass) and mass >= 0) or not (np.isfinite(value) and value > 0):
                raise ValueError(f"job {m}: mass must be >= 0 and value > 0, got {mass}, {value}")
            terrain = j.get("terrain", "flat")
            if terrain not in ("flat", "rough"):
                raise ValueError(f"job {m}: terrain must be 'flat' or 'rough', got {terrain!r}")
            skill = j.get("skill", JOB_KINDS[kind])
            if skill is not None:
                skill = skill_spec(skill).name
                self.uses.setdefault(skill, np.zeros(M))[m] = uses
            self.entry[m], self.exit[m] = at, to
            self.inner_m[m] = (2 * uses - 1) * float(np.hypot(*(to - at))) if kind == "carry" else 0.0
            self.area[m] = area if kind == "survey" else 0.0
            self.mass[m] = mass if kind == "carry" else 0.0
            self.value[m] = value
            self.rough[m] = terrain == "rough"
            self.jobs.append({"name": str(j.get("name", f"{kind}{m}")), "kind": kind, "at": at.tolist(),
                              "to": to.tolist(), "area_m2": self.area[m], "uses": int(uses), "mass": self.mass[m],
                              "terrain": terrain, "value": value, "skill": skill})
        self._weights = self.value.copy()

    def tour(self, own: np.ndarray, start) -> tuple[np.ndarray, np.ndarray]:
        """Greedy open tour over the jobs in each row of ``own`` (pop, M): (path length in m
        including the jobs' inner paths, (pop, M) visiting rank of each job, -1 if not owned)."""
        pop, M = own.shape
        left = own.copy()
        cur = np.tile(np.asarray(start, dtype=float), (pop, 1))
        total = np.zeros(pop)
        rank = np.full((pop, M), -1, np.int64)
        rows = np.arange(pop)
        for step in range(M):
            d = np.hypot(self.entry[None, :, 0] - cur[:, :1], self.entry[None, :, 1] - cur[:, 1:2])
            d = np.where(left, d, np.inf)
            k = np.argmin(d, axis=1)
            has = np.isfinite(d[rows, k])
            if not has.any():
                break
            total += np.where(has, d[rows, k] + self.inner_m[k], 0.0)
            cur = np.where(has[:, None], self.exit[k], cur)
            rank[rows[has], k[has]] = step
            left[rows[has], k[has]] = False
        return total, rank

    def part_stats(self, X, R: int, i: int, position) -> PartStats:
        own = self.owners(X, R) == i
        path, _ = self.tour(own, position)
        ownf = own.astype(float)
        zero = np.zeros(len(own))
        rough_kw = {}
        req = {}
        if self.rough.any():
            req = {"terrain:rough": (own & self.rough[None, :]).any(axis=1)}
            rough_path = ownf @ np.where(self.rough, self.inner_m, 0.0)
            rough_area = ownf @ np.where(self.rough, self.area, 0.0)
            path = path - rough_path                        # the tour's travel and flat inner paths
            rough_kw = dict(rough_path_m=rough_path, rough_sweep_m2=rough_area)
            area = ownf @ np.where(self.rough, 0.0, self.area)
        else:
            area = ownf @ self.area
        return PartStats(dim=ownf @ self.value, reward=ownf @ self.value, travel_m=zero, path_m=path,
                         sweep_m2=area, max_mass=np.where(own, self.mass[None, :], 0.0).max(axis=1),
                         requires=req, skill_uses={s: ownf @ u for s, u in self.uses.items()}, **rough_kw)

    def describe_part(self, x: np.ndarray, R: int, i: int) -> list[str]:
        return [self.jobs[m]["name"] for m in np.flatnonzero(self.owners(x, R)[0] == i)]

    def to_json(self) -> dict:
        return {**super().to_json(), "jobs": [dict(j) for j in self.jobs]}
