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
Ratios are null without agreement.

Task data: ``area``: ``polygon`` (m); ``foraging``: ``objects`` ([x, y, value] or
[x, y, value, mass]); ``target_points``: ``points``; ``perimeter``: ``curve``; ``comm_range``:
``relays`` ([x, y, z, r]). Optional for all: ``deadline`` (s, the mission deadline, a hard
limit) and ``value`` (reward per m² / per m / per point / per relay; foraging objects carry
their own values).

What drives the split: each robot opens by claiming its ideal part — the biggest one its hard
limits (deadline, battery, payload, skills) allow while it still pays — and shrinks its claim
by ``delta`` per offer; the rest is shared in proportion to the others' first claims. So the
deadline (or batteries) is what turns private capabilities into different claims. With a
binding deadline (the bundled configs use 1.2–1.25 × the optimum makespan) the measured
makespan ratios are 1.00–1.2; with no deadline and no battery every robot claims the whole
task, the split is about equal in dim, and the ratio degrades (measured 1.57–1.77 on the
bundled areas without deadline).
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from experiments.plotting import pyplot
from experiments.registry import ExperimentConfig, Kind, StrictModel, register

TASK_DATA = {"area": "polygon", "foraging": "objects", "target_points": "points",
             "perimeter": "curve", "comm_range": "relays"}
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
    deadline: float | None = Field(None, gt=0, description="mission deadline, s (hard limit; it shapes the opening claims)")
    value: float | None = Field(None, gt=0, description="reward per unit dim (not for foraging)")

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


class NegotiateConfig(ExperimentConfig):
    kind: Literal["negotiate"] = "negotiate"
    task: TaskSpec = Field(default_factory=lambda: TaskSpec(
        type="area", polygon=[[0, 0], [60, 0], [60, 40], [0, 40]], deadline=500.0))
    robots: list[RobotSpec] = Field(default_factory=_default_robots)
    delta: float = Field(0.9, gt=0, lt=1, description="demand shrink factor per own offer")
    max_rounds: int = Field(300, ge=1, le=100_000, description="offers before giving up")
    timeout_s: float | None = Field(None, gt=0, description="wall-clock wait limit per message, s")
    pop_size: int = Field(20, ge=4, le=10_000, description="EA population per search")
    generations: int = Field(15, ge=0, le=10_000, description="EA generations per search")
    enumerate_limit: int = Field(50_000, ge=0, le=10_000_000,
                                 description="discrete tasks: complete search up to this many offers")

    @field_validator("task")
    @classmethod
    def _task_builds(cls, v):
        """Build the task now, so a bad polygon or object list is a config error, not a crash
        after the run directory exists."""
        try:
            v.build()
        except (ValueError, TypeError) as exc:
            raise ValueError(f"the task cannot be built: {exc}") from None
        return v

    @field_validator("robots")
    @classmethod
    def _team(cls, v: list[RobotSpec]) -> list[RobotSpec]:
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


def run(cfg: NegotiateConfig, seed: int, log) -> dict:
    from evolution import EAConfig
    from negotiation import NegotiatorConfig, centralized_plan, negotiate, plan_ratios

    t0 = time.perf_counter()
    task = cfg.task.build()
    robots = [r.build() for r in cfg.robots]
    ncfg = NegotiatorConfig(delta=cfg.delta, enumerate_limit=cfg.enumerate_limit,
                            ea=EAConfig(pop_size=cfg.pop_size, generations=cfg.generations,
                                        elite=min(2, cfg.pop_size - 1), mutation_rate=0.3))
    with log.progress(cfg.max_rounds, "negotiate") as bar:
        def on_round(rec: dict) -> None:
            log.record(**rec)
            bar.update(1)

        res = negotiate(task, robots, rng=np.random.default_rng(seed), config=ncfg,
                        max_rounds=cfg.max_rounds, timeout_s=cfg.timeout_s, on_round=on_round)
    log.record(final=True, round=res.rounds, agreed=res.agreed, reason=res.reason,
               offer=None if res.offer is None else res.offer.tolist())
    plan = centralized_plan(task, robots)
    costs = {r.name: r.cost_per_s * res.times_s[r.name] for r in robots if r.name in res.times_s}
    ratios = plan_ratios(plan, res.times_s, costs) if res.agreed else \
        {"makespan_s": None, "cost": None, "makespan_ratio": None, "cost_ratio": None}
    u = list(res.utilities.values())
    return {
        "agreed": res.agreed, "reason": res.reason, "rounds": res.rounds, "messages": res.messages,
        "allocation": res.allocation, "offer": None if res.offer is None else res.offer.tolist(),
        "utilities": res.utilities, "dims": res.dims, "times_s": res.times_s,
        "makespan_s": ratios["makespan_s"], "optimal_makespan_s": plan.makespan_s,
        "makespan_ratio": ratios["makespan_ratio"], "cost": ratios["cost"], "optimal_cost": plan.cost,
        "cost_ratio": ratios["cost_ratio"], "utility_spread": (max(u) - min(u)) if u else None,
        "protocol_errors": len(res.errors), "wall_s": time.perf_counter() - t0,
        "wall_negotiation_s": res.wall_s,
    }


def _seed_records(run_) -> tuple[list[dict], dict | None]:
    seed = run_.records[0]["seed"] if run_.records else 0
    recs = [r for r in run_.records if r.get("seed") == seed]
    rounds = [r for r in recs if not r.get("final")]
    final = next((r for r in recs if r.get("final")), None)
    return rounds, final


def plot(runs, out_dir: Path) -> list[Path]:
    """Per run: claimed dims and utilities over the rounds per robot; the final partition."""
    plt = pyplot()

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    for run_ in runs:
        rounds, _ = _seed_records(run_)
        if not rounds:
            continue
        names = list(rounds[0]["dims"])
        for n in names:
            xs = [r["round"] for r in rounds]
            pre = f"{run_.label}: " if len(runs) > 1 else ""
            ax1.plot(xs, [r["dims"][n] for r in rounds], marker=".", label=f"{pre}{n}")
            ax2.plot(xs, [r["utilities"][n] for r in rounds], marker=".", label=f"{pre}{n}")
    ax1.set(xlabel="round (offer)", ylabel="dim of the robot's part in the offer", title="offer dimensions")
    ax2.set(xlabel="round (offer)", ylabel="utility of the robot's part", title="utilities")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    p = out_dir / "negotiate_rounds.png"
    fig.savefig(p, dpi=100)
    plt.close(fig)
    paths.append(p)
    for run_ in runs:
        _, final = _seed_records(run_)
        cfg = NegotiateConfig.model_validate(run_.config)
        p = out_dir / f"negotiate_partition_{run_.label}.png"
        _draw_partition(cfg, None if final is None else final.get("offer"), p, title=run_.label)
        paths.append(p)
    return paths


def _draw_partition(cfg: NegotiateConfig, offer, path: Path, title: str = "") -> None:
    plt = pyplot()

    task = cfg.task.build()
    robots = [r.build() for r in cfg.robots]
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
           title=f"{title} {task.type}: " + ("agreed partition" if x is not None else "no agreement"))
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


KIND = register(Kind(name="negotiate", schema=NegotiateConfig, run=run, plot=plot,
                     description="robots split a task by alternating offers with EA search; "
                                 "makespan and cost against the omniscient planner"))
