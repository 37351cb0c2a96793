"""Experiment kind ``negotiate``: robots split a task by alternating offers, against the optimum.

A config names a task (``[task]`` with ``type`` and its data) and a team (``[[robots]]``);
each robot's capabilities stay private to its own negotiator. The run negotiates
(:func:`negotiation.negotiate`), then measures the agreed split against the centralized
omniscient planner (:func:`negotiation.centralized_plan`).

Records (metrics.jsonl): one per round — ``round``, ``proposer``, ``dims`` / ``utilities``
(robot -> dim and utility of its part in that round's offer), ``claims`` (robot -> dim of its
own last claim), ``accepts``, ``messages`` — and a last one with ``final = true`` holding the
agreed ``offer`` (parameters) so that plots can redraw the partition.

Summary: ``agreed``, ``reason``, ``rounds``, ``messages``, ``wall_s``, ``allocation`` (robot ->
its sub-task: parameters of its part), ``offer``, ``utilities``, ``dims`` (m² for areas),
``times_s``, ``makespan_s``, ``optimal_makespan_s``, ``makespan_ratio``, ``cost``,
``optimal_cost``, ``cost_ratio``, ``utility_spread`` (max − min utility), ``protocol_errors``.
Ratios are null without agreement. Also ``task_type``, ``n_robots``, ``plan_shares`` (robot ->
its fraction of the work in the centralized plan: ``r_i·max(0, T* − τ_i) / dim(T)`` for
divisible tasks, the dims of ``Plan.offer_makespan`` for discrete ones) and ``starved`` (the
robots whose agreed part is empty while the plan gives them >= 5 % of the work; null without
agreement).

Random sets: ``[random]`` (see :class:`RandomSpec`) replaces ``[task]`` and ``[[robots]]`` (the
two are mutually exclusive). Seed ``s`` negotiates task type ``task_types[s % len]`` on the
instance :func:`negotiation.instances.random_instance` draws from ``s`` — public data only, no
deadline — so ``seeds = 60`` is 60 instances; discrete instances are capped so that ``R^M``
stays within ``enumerate_limit`` (and the planner's exact enumeration). ``horizon`` goes to
every drawn task as its ``horizon_s``. The final record of each seed names its ``task_type``,
``n_robots`` and, for random sets, the drawn ``task`` and ``robots`` tables.

Cross-seed summary (:func:`aggregate`, the kind's ``Kind.aggregate`` hook, which the runner
adds to summary.json next to the generic means): ``by_task_type`` -> task type -> ``n``,
``agreed``, ``makespan_ratio_median`` / ``_p90`` / ``_worst`` over the agreed seeds,
``starved`` (instances with a starved robot), median ``rounds``, ``messages`` and
``wall_negotiation_s``, and the ``seeds``. ``robosphere show RUN_DIR`` prints it flattened
(``by_task_type.area.makespan_ratio_median`` ...).

Task data: ``area``: ``polygon`` (m); ``foraging``: ``objects`` ([x, y, value] or
[x, y, value, mass]); ``target_points``: ``points``; ``perimeter``: ``curve``; ``comm_range``:
``relays`` ([x, y, z, r]). Optional for all: ``deadline`` (s, the mission deadline, a hard
limit) and ``value`` (reward per m² / per m / per point / per relay; foraging objects carry
their own values).

What drives the split: the task's public ``horizon`` (s, default 1800) — each unit
of work is worth ``value · (1 − t/H)`` when finished at ``t`` (:mod:`agents.utility`). A
robot's k-th claim is the part it finishes within ``H · delta^k`` (:class:`agents.Negotiator`):
its private speed, sensor width and position set the claim's size; each offer grows every
seat's claim, estimated from its public offers, to the common clock at which they fill the
task. No robot reads another's capabilities, and no bundled config holds a figure derived
from the optimum; ``deadline`` is an optional public hard limit. Measured figures: README and
BENCHMARKS.md (``benchmarks/negotiation_random.py``).
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from experiments.plotting import by_seed, colour, figure, first_seed, pyplot, save, seed_band
from experiments.registry import ExperimentConfig, Kind, StrictModel, register

TASK_DATA = {"area": "polygon", "foraging": "objects", "target_points": "points",
             "perimeter": "curve", "comm_range": "relays"}
PLANNER_MAX_ASSIGNMENTS = 2_000_000   # negotiation.centralized_plan's default max_assignments
STARVED_SHARE = 0.05                 # "the plan gives it >= 5 % of the work"
VALUE_KW = {"area": "value_per_m2", "perimeter": "value_per_m", "target_points": "value_per_point",
            "comm_range": "value_per_relay"}


class TaskSpec(StrictModel):
    type: Literal["area", "foraging", "comm_range", "perimeter", "target_points"] = Field(
        "area", description="task type")
    polygon: list[list[float]] | None = Field(None, description="area: [[x, y], ...] vertices, m")
    objects: list[list[float]] | None = Field(None, description="foraging: [[x, y, value(, mass kg)], ...]")
    points: list[list[float]] | None = Field(None, description="target_points: [[x, y], ...], m")
    curve: list[list[float]] | None = Field(None, description="perimeter: closed [[x, y], ...], m")
    relays: list[list[float]] | None = Field(None, description="comm_range: [[x, y, z, r], ...], m")
    deadline: float | None = Field(None, gt=0, description="mission deadline, s (an optional public hard limit)")
    value: float | None = Field(None, gt=0, description="reward per unit dim (not for foraging)")
    horizon: float = Field(1800.0, gt=0, description="public mission horizon, s, over which the value of "
                           "work declines linearly to zero (what makes time matter)")

    @model_validator(mode="after")
    def _data_matches_type(self):
        need = TASK_DATA[self.type]
        if getattr(self, need) is None:
            raise ValueError(f"task type {self.type!r} needs `{need}`")
        extra = [k for k in TASK_DATA.values() if k != need and getattr(self, k) is not None]
        if extra:
            raise ValueError(f"task type {self.type!r} takes `{need}`, not {extra}")
        if self.type == "foraging" and self.value is not None:
            raise ValueError("foraging objects carry their own values; `value` is not allowed")
        return self

    def build(self):
        from negotiation import make_task

        kw = {TASK_DATA[self.type]: getattr(self, TASK_DATA[self.type]), "deadline_s": self.deadline}
        if self.value is not None:
            kw[VALUE_KW[self.type]] = self.value
        kw["horizon_s"] = self.horizon
        return make_task(self.type, **kw)


class RobotSpec(StrictModel):
    name: str = Field(..., min_length=1)
    position: list[float] = Field(..., description="[x, y] start, m")
    speed: float = Field(..., gt=0, description="m/s")
    sensor_width: float = Field(1.0, gt=0, description="swath covered while moving, m")
    battery: float | None = Field(None, gt=0, description="usable energy, J (none = no limit)")
    power: float = Field(100.0, gt=0, description="mean power draw, W")
    payload: float | None = Field(None, gt=0, description="heaviest load, kg (none = no limit)")
    skills: list[str] = Field(default_factory=list)
    cost_per_s: float = Field(0.0, ge=0, description="operating cost, value units per s (time is priced by the task's horizon)")

    @field_validator("position")
    @classmethod
    def _xy(cls, v: list[float]) -> list[float]:
        if len(v) != 2 or not all(math.isfinite(c) for c in v):
            raise ValueError(f"position must be [x, y] with finite numbers, got {v}")
        return v

    def build(self):
        from agents import Robot

        return Robot(self.name, tuple(self.position), self.speed, self.sensor_width,
                     battery=self.battery if self.battery is not None else math.inf, power=self.power,
                     payload=self.payload if self.payload is not None else math.inf,
                     skills=frozenset(self.skills), cost_per_s=self.cost_per_s)


def _default_robots() -> list[RobotSpec]:
    return [RobotSpec(name="fast", position=[0.0, 0.0], speed=2.0, sensor_width=2.0),
            RobotSpec(name="slow", position=[60.0, 40.0], speed=1.0, sensor_width=2.0)]


RANDOM_TYPES = ("area", "foraging", "target_points", "perimeter")


def _ordered_pair(v: list, *, low_min: float, strict: bool, what: str) -> list:
    """``v`` must be ``[low, high]``, finite, ``low <= high`` and ``low`` above ``low_min``."""
    if len(v) != 2 or not all(math.isfinite(x) for x in v):
        raise ValueError(f"must be [low, high] with two finite numbers, got {v}")
    lo, hi = v
    bad_low = lo <= low_min if strict else lo < low_min
    if bad_low:
        raise ValueError(f"low must be {'>' if strict else '>='} {low_min:g} ({what}), got {v}")
    if lo > hi:
        raise ValueError(f"must be ordered [low, high] with low <= high, got {v}")
    return v


class RandomSpec(StrictModel):
    """A random instance set: each seed draws one task and team (:func:`negotiation.instances.
    random_instance`); seed ``s`` gets task type ``task_types[s % len(task_types)]``."""

    task_types: list[Literal["area", "foraging", "target_points", "perimeter"]] = Field(
        default_factory=lambda: list(RANDOM_TYPES), min_length=1,
        description="task types, cycled over the seeds")
    robots: list[int] = Field(default_factory=lambda: [2, 6],
                              description="team size [low, high], inclusive; 2 <= low <= high <= 10")
    speed: list[float] = Field(default_factory=lambda: [0.5, 3.0], description="robot speeds [low, high], m/s")
    sensor_width: list[float] = Field(default_factory=lambda: [0.5, 3.0],
                                      description="sensor widths [low, high], m")
    size: list[float] = Field(default_factory=lambda: [20.0, 60.0],
                              description="task radius / half-width [low, high], m")
    items: list[int] = Field(default_factory=lambda: [3, 8],
                             description="objects / points [low, high] (capped so R^M <= enumerate_limit)")
    mass: list[float] | None = Field(None, description="foraging object masses [low, high], kg (none = no masses)")
    far_fraction: float = Field(0.2, ge=0, le=1, description="probability that a robot starts far away (3-8 sizes)")
    horizon: float = Field(1800.0, gt=0, description="public mission horizon of every task, s")

    @field_validator("task_types")
    @classmethod
    def _distinct_types(cls, v: list[str]) -> list[str]:
        if len(set(v)) != len(v):
            raise ValueError(f"task types must be distinct, got {v}")
        return v

    @field_validator("robots")
    @classmethod
    def _team_range(cls, v: list[int]) -> list[int]:
        _ordered_pair(v, low_min=2, strict=False, what="a negotiation needs at least 2 robots")
        if v[1] > 10:
            raise ValueError(f"high must be <= 10, got {v}")
        return v

    @field_validator("items")
    @classmethod
    def _items_range(cls, v: list[int]) -> list[int]:
        return _ordered_pair(v, low_min=1, strict=False, what="at least one object or point")

    @field_validator("speed", "sensor_width", "size", "mass")
    @classmethod
    def _positive_range(cls, v: list[float] | None) -> list[float] | None:
        return None if v is None else _ordered_pair(v, low_min=0, strict=True, what="positive")

    def draw(self, seed: int, max_assignments: int) -> tuple[str, dict, list[dict]]:
        """(task type, ``[task]`` table, ``[[robots]]`` tables) of seed ``seed``."""
        from negotiation.instances import random_instance

        t = self.task_types[seed % len(self.task_types)]
        task, robots = random_instance(t, seed, robots=self.robots, speed=self.speed,
                                       sensor_width=self.sensor_width, size=self.size, items=self.items,
                                       mass=self.mass, far_fraction=self.far_fraction,
                                       max_assignments=max_assignments)
        return t, task, robots


class NegotiateConfig(ExperimentConfig):
    kind: Literal["negotiate"] = "negotiate"
    task: TaskSpec | None = Field(default_factory=lambda: TaskSpec(
        type="area", polygon=[[0, 0], [60, 0], [60, 40], [0, 40]]),
        description="the task (not with [random])")
    robots: list[RobotSpec] | None = Field(default_factory=_default_robots,
                                           description="the team (not with [random])")
    random: RandomSpec | None = Field(None, description="a random instance set instead of [task] and "
                                                        "[[robots]]: one instance per seed")
    delta: float = Field(0.7, gt=0, lt=1, description="clock (or demand) shrink factor per own offer")
    max_rounds: int = Field(300, ge=1, le=100_000, description="offers before giving up")
    timeout_s: float | None = Field(None, gt=0, description="wall-clock wait limit per message, s")
    pop_size: int = Field(14, ge=4, le=10_000, description="EA population per offer search")
    generations: int = Field(8, ge=0, le=10_000, description="EA generations per offer search")
    enumerate_limit: int = Field(50_000, ge=0, le=10_000_000,
                                 description="discrete tasks: complete search up to this many offers")

    @model_validator(mode="before")
    @classmethod
    def _random_or_fixed(cls, data):
        """``[random]`` replaces ``[task]`` and ``[[robots]]``: giving both is an error."""
        if isinstance(data, dict) and data.get("random") is not None:
            given = [k for k in ("task", "robots") if data.get(k) is not None]
            if given:
                raise ValueError("`[random]` and `[task]`/`[[robots]]` are mutually exclusive: a random "
                                 "set draws each seed's task and team; drop "
                                 + " and ".join(f"`{k}`" for k in given) + " or drop `random`")
            data = {**data, "task": None, "robots": None}
        return data

    @model_validator(mode="after")
    def _something_to_negotiate(self):
        if self.random is None and (self.task is None or self.robots is None):
            raise ValueError("a negotiate config needs `[task]` and `[[robots]]`, or `[random]`")
        return self

    @field_validator("task")
    @classmethod
    def _task_builds(cls, v):
        """Build the task now, so a bad polygon or object list is a config error, not a crash
        after the run directory exists."""
        if v is None:
            return v
        try:
            v.build()
        except (ValueError, TypeError) as exc:
            raise ValueError(f"the task cannot be built: {exc}") from None
        return v

    @field_validator("robots")
    @classmethod
    def _team(cls, v: list[RobotSpec] | None) -> list[RobotSpec] | None:
        if v is None:
            return v
        for i, r in enumerate(v):
            try:
                r.build()
            except (ValueError, TypeError) as exc:
                raise ValueError(f"robot {i} ({r.name!r}) cannot be built: {exc}") from None
        if len(v) < 2:
            raise ValueError(f"a negotiation needs at least 2 robots, got {len(v)}")
        names = [r.name for r in v]
        if len(set(names)) != len(names):
            raise ValueError(f"robot names must be distinct, got {names}")
        return v

    def negotiator_config(self):
        """The :class:`negotiation.NegotiatorConfig` every seat of this config negotiates with."""
        from evolution import EAConfig
        from negotiation import NegotiatorConfig

        return NegotiatorConfig(delta=self.delta, enumerate_limit=self.enumerate_limit,
                                ea=EAConfig(pop_size=self.pop_size, generations=self.generations,
                                            elite=min(2, self.pop_size - 1), mutation_rate=0.3))

    def instance(self, seed: int) -> tuple[TaskSpec, list[RobotSpec]]:
        """The task and team seed ``seed`` negotiates: the fixed ones, or the seed's random draw."""
        if self.random is None:
            return self.task, self.robots
        _, task, robots = self.random.draw(seed, self.max_assignments)
        return (TaskSpec(**task, horizon=self.random.horizon),
                [RobotSpec(**r) for r in robots])

    @property
    def max_assignments(self) -> int:
        """Largest R^M of a random discrete instance: both the negotiators' complete search and
        the planner's exact enumeration stay exact."""
        return max(1, min(self.enumerate_limit, PLANNER_MAX_ASSIGNMENTS))


def plan_shares(task, robots, plan) -> dict[str, float]:
    """Each robot's fraction of the work (dim) in the centralized plan.

    Divisible tasks: ``a_i = r_i · max(0, T* − τ_i)`` (the shares that achieve ``T*``, as in
    :func:`negotiation.min_makespan` and ``envs.task_world.allocation``), over dim(T).
    Discrete tasks: the dims of the plan's min-makespan offer (``Plan.offer_makespan``)."""
    total = float(task.total())
    if total <= 0:
        return {r.name: 0.0 for r in robots}
    if task.divisible:
        rates = np.array([r.coverage_rate if task.type == "area" else r.speed for r in robots])
        tau = np.array([task.distance_to(r.position) / r.speed for r in robots])
        a = rates * np.maximum(0.0, plan.makespan_s - tau)
    elif plan.offer_makespan is not None:
        a = task.dims(np.asarray(plan.offer_makespan, dtype=float)[None], len(robots))[0]
    else:
        return {r.name: 0.0 for r in robots}
    return {r.name: float(x) / total for r, x in zip(robots, a)}


def starved_robots(dims: dict[str, float], shares: dict[str, float], total: float) -> list[str]:
    """Robots whose agreed part is empty while the plan gives them >= STARVED_SHARE of the work."""
    return [n for n, sh in shares.items()
            if sh >= STARVED_SHARE and dims.get(n, 0.0) <= 1e-9 * max(total, 1.0)]


def run(cfg: NegotiateConfig, seed: int, log) -> dict:
    from negotiation import centralized_plan, negotiate, plan_ratios

    t0 = time.perf_counter()
    task_spec, robot_specs = cfg.instance(seed)
    task = task_spec.build()
    robots = [r.build() for r in robot_specs]
    ncfg = cfg.negotiator_config()
    with log.progress(cfg.max_rounds, "negotiate") as bar:
        def on_round(rec: dict) -> None:
            log.record(**rec)
            bar.update(1)

        res = negotiate(task, robots, rng=np.random.default_rng(seed), config=ncfg,
                        max_rounds=cfg.max_rounds, timeout_s=cfg.timeout_s, on_round=on_round)
    drawn = {} if cfg.random is None else {
        "task": task_spec.model_dump(mode="json", exclude_none=True),
        "robots": [r.model_dump(mode="json", exclude_none=True) for r in robot_specs]}
    log.record(final=True, round=res.rounds, agreed=res.agreed, reason=res.reason,
               offer=None if res.offer is None else res.offer.tolist(), task_type=task.type,
               n_robots=len(robots), **drawn)
    plan = centralized_plan(task, robots, max_assignments=PLANNER_MAX_ASSIGNMENTS)
    costs = {r.name: r.cost_per_s * res.times_s[r.name] for r in robots if r.name in res.times_s}
    ratios = plan_ratios(plan, res.times_s, costs) if res.agreed else \
        {"makespan_s": None, "cost": None, "makespan_ratio": None, "cost_ratio": None}
    shares = plan_shares(task, robots, plan)
    u = list(res.utilities.values())
    return {
        "task_type": task.type, "n_robots": len(robots),
        "agreed": res.agreed, "reason": res.reason, "rounds": res.rounds, "messages": res.messages,
        "allocation": res.allocation, "offer": None if res.offer is None else res.offer.tolist(),
        "utilities": res.utilities, "dims": res.dims, "times_s": res.times_s,
        "makespan_s": ratios["makespan_s"], "optimal_makespan_s": plan.makespan_s,
        "makespan_ratio": ratios["makespan_ratio"], "cost": ratios["cost"], "optimal_cost": plan.cost,
        "cost_ratio": ratios["cost_ratio"] if ratios["cost_ratio"] is not None and np.isfinite(ratios["cost_ratio"]) else None,
        "utility_spread": (max(u) - min(u)) if u else None,
        "plan_shares": shares,
        "starved": starved_robots(res.dims, shares, float(task.total())) if res.agreed else None,
        "protocol_errors": len(res.errors), "wall_s": time.perf_counter() - t0,
        "wall_negotiation_s": res.wall_s,
    }


def by_task_type(per_seed: dict[int, dict]) -> dict[str, dict]:
    """Per task type over the seeds: ``n``, ``agreed`` (count), ``makespan_ratio_median`` /
    ``_p90`` / ``_worst`` (over the agreed seeds; null when none agreed), ``starved`` (count of
    agreed instances where some robot got nothing while the plan gives it >= 5 % of the work),
    ``rounds_median``, ``messages_median``, ``wall_negotiation_s_median`` and the ``seeds``."""
    groups: dict[str, list[tuple[int, dict]]] = {}
    for s in sorted(per_seed):
        f = per_seed[s]
        groups.setdefault(str(f.get("task_type", "?")), []).append((s, f))
    out = {}
    for t, rows in groups.items():
        ratios = np.array([f["makespan_ratio"] for _, f in rows
                           if f.get("agreed") and f.get("makespan_ratio") is not None], dtype=float)
        ratios = ratios[np.isfinite(ratios)]
        stat = (lambda fn: float(fn(ratios))) if len(ratios) else (lambda fn: None)
        med = lambda k: float(np.median([f[k] for _, f in rows if f.get(k) is not None]))  # noqa: E731
        out[t] = {"n": len(rows), "agreed": sum(bool(f.get("agreed")) for _, f in rows),
                  "makespan_ratio_median": stat(np.median),
                  "makespan_ratio_p90": stat(lambda x: np.percentile(x, 90)),
                  "makespan_ratio_worst": stat(np.max),
                  "starved": sum(bool(f.get("starved")) for _, f in rows),
                  "rounds_median": med("rounds"), "messages_median": med("messages"),
                  "wall_negotiation_s_median": med("wall_negotiation_s"),
                  "seeds": [s for s, _ in rows]}
    return out


def aggregate(cfg: NegotiateConfig, per_seed: dict[int, dict]) -> dict:
    """The kind's cross-seed figures, added to summary.json by the runner: ``by_task_type``."""
    return {"by_task_type": by_task_type(per_seed)}


def _seed_records(run_, seed=None) -> tuple[list[dict], dict | None]:
    seed = first_seed(run_) if seed is None else seed
    recs = [r for r in run_.records if r.get("seed") == seed]
    rounds = [r for r in recs if not r.get("final")]
    final = next((r for r in recs if r.get("final")), None)
    return rounds, final


def plot(runs, out_dir: Path) -> list[Path]:
    """Per robot: claimed dims and utilities over the rounds (mean over seeds with a 95 % band;
    a seed that agreed earlier holds its agreed offer); runs overlaid, one colour per run and
    robot. Per run: the final partition of its first seed (a one-seed picture)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    fig, (ax1, ax2) = figure(1, 2, figsize=(11, 4))
    k = 0
    for run_ in runs:
        per = by_seed(run_.records, lambda r: not r.get("final") and "dims" in r)
        if not per:
            continue
        names = list(dict.fromkeys(n for rs in per.values() for r in rs for n in r["dims"]))
        pre = f"{run_.label}: " if len(runs) > 1 else ""
        for n in names:
            have = [rs for rs in per.values() if n in rs[0]["dims"]]
            xs = [[r["round"] for r in rs] for rs in have]
            c = colour(k)
            k += 1
            seed_band(ax1, xs, [[r["dims"][n] for r in rs] for rs in have], f"{pre}{n}", c,
                      marker=".", ragged="hold")
            seed_band(ax2, xs, [[r["utilities"][n] for r in rs] for rs in have], f"{pre}{n}", c,
                      marker=".", ragged="hold")
    ax1.set(xlabel="round (offer)", ylabel="dim of the robot's part in the offer", title="offer dimensions")
    ax2.set(xlabel="round (offer)", ylabel="utility of the robot's part", title="utilities")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    paths.append(save(fig, out_dir / "negotiate_rounds.png", dpi=100))
    for run_ in runs:
        cfg = NegotiateConfig.model_validate(run_.config)
        seed = first_seed(run_) if run_.records else cfg.seeds[0]
        _, final = _seed_records(run_, seed)
        p = out_dir / f"negotiate_partition_{run_.label}.png"
        _draw_partition(cfg, None if final is None else final.get("offer"), p, title=run_.label, seed=seed)
        paths.append(p)
    return paths


def _draw_partition(cfg: NegotiateConfig, offer, path: Path, title: str = "", seed: int = 0) -> None:
    plt = pyplot()

    task_spec, robot_specs = cfg.instance(seed)
    task = task_spec.build()
    robots = [r.build() for r in robot_specs]
    R = len(robots)
    colours = plt.get_cmap("tab10")
    fig, ax = plt.subplots(figsize=(6, 5))
    x = None if offer is None else np.asarray(offer, dtype=float)
    if task.type == "area":
        ext = np.asarray(task.polygon.exterior.coords)
        ax.plot(ext[:, 0], ext[:, 1], "k-", lw=1)
        if x is not None:
            for i, part in enumerate(task.split(x, R)):
                geoms = getattr(part, "geoms", [part])
                for g in geoms:
                    if g.is_empty or g.geom_type != "Polygon":
                        continue
                    c = np.asarray(g.exterior.coords)
                    ax.fill(c[:, 0], c[:, 1], color=colours(i % 10), alpha=0.45)
    elif task.type == "perimeter":
        ring = np.vstack([task.vertices, task.vertices[:1]])
        ax.plot(ring[:, 0], ring[:, 1], "k:", lw=1)
        if x is not None:
            for i, (a, b) in enumerate(task.arcs(x, R)):
                if b > a:
                    pts = task.point_at(np.linspace(a, b, 100))
                    ax.plot(pts[:, 0], pts[:, 1], color=colours(i % 10), lw=4)
    else:
        items = {"foraging": lambda: task.objects[:, :2], "target_points": lambda: task.points,
                 "comm_range": lambda: task.relays[:, :2]}[task.type]()
        own = task.owners(x, R)[0] if x is not None else np.full(len(items), -1)
        for m, (px, py) in enumerate(items):
            c = colours(own[m] % 10) if own[m] >= 0 else "grey"
            ax.scatter([px], [py], color=c, s=60, marker="o", edgecolor="k")
    for i, r in enumerate(robots):
        ax.scatter([r.position[0]], [r.position[1]], color=colours(i % 10), marker="^", s=120,
                   edgecolor="k", label=r.name, zorder=5)
    ax.set_aspect("equal")
    ax.set(xlabel="x (m)", ylabel="y (m)",
           title=f"{title} {task.type} (seed {seed}): "
           + ("agreed partition" if x is not None else "no agreement"))
    ax.legend(fontsize=8)
    save(fig, path, dpi=100)


KIND = register(Kind(name="negotiate", schema=NegotiateConfig, run=run, plot=plot, aggregate=aggregate,
                     description="robots split a task by alternating offers over a public horizon (clocked "
                                 "claims, EA search); makespan against the omniscient planner (random set: "
                                 "areas 1.02 median, 1.16 worst x T*; discrete and arcs miss the 1.15 p90 aim)"))
