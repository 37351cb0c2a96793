"""The ``negotiate`` config: a task (``[task]``) and a team (``[[robots]]``), or a random
instance set (``[random]``), and the negotiators' settings."""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field, field_validator, model_validator

from experiments.registry import ExperimentConfig, StrictModel, list_field
from experiments.robot_schema import RobotConfig, check_team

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


class NegotiateRobot(RobotConfig):
    """A negotiating robot: the shared robot fields (``speed`` required, ``payload`` > 0, as
    :class:`agents.Robot` needs) plus its sensor, energy and cost; :meth:`build` gives the
    private :class:`agents.Robot` of its negotiator."""

    speed: float = Field(..., gt=0, description="m/s")
    payload: float | None = Field(None, gt=0, description="heaviest load, kg (none = no limit)")
    sensor_width: float = Field(1.0, gt=0, description="swath covered while moving, m")
    battery: float | None = Field(None, gt=0, description="usable energy, J (none = no limit)")
    power: float = Field(100.0, gt=0, description="mean power draw, W")
    cost_per_s: float = Field(0.0, ge=0, description="operating cost, value units per s (time is priced by the task's horizon)")

    def build(self):
        from agents import Robot

        return Robot(self.name, tuple(self.position), self.speed, self.sensor_width,
                     battery=self.battery if self.battery is not None else math.inf, power=self.power,
                     payload=self.payload if self.payload is not None else math.inf,
                     skills=frozenset(self.skills), cost_per_s=self.cost_per_s)


def _default_robots() -> list[NegotiateRobot]:
    return [NegotiateRobot(name="fast", position=[0.0, 0.0], speed=2.0, sensor_width=2.0),
            NegotiateRobot(name="slow", position=[60.0, 40.0], speed=1.0, sensor_width=2.0)]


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

    task_types: list[Literal["area", "foraging", "target_points", "perimeter"]] = list_field(
        RANDOM_TYPES, "task types, cycled over the seeds", min_length=1)
    robots: list[int] = list_field([2, 6], "team size [low, high], inclusive; 2 <= low <= high <= 10")
    speed: list[float] = list_field([0.5, 3.0], "robot speeds [low, high], m/s")
    sensor_width: list[float] = list_field([0.5, 3.0], "sensor widths [low, high], m")
    size: list[float] = list_field([20.0, 60.0], "task radius / half-width [low, high], m")
    items: list[int] = list_field([3, 8], "objects / points [low, high] (capped so R^M <= enumerate_limit)")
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
    robots: list[NegotiateRobot] | None = Field(default_factory=_default_robots,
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
    def _team(cls, v: list[NegotiateRobot] | None) -> list[NegotiateRobot] | None:
        if v is None:
            return v
        for i, r in enumerate(v):
            try:
                r.build()
            except (ValueError, TypeError) as exc:
                raise ValueError(f"robot {i} ({r.name!r}) cannot be built: {exc}") from None
        check_team(v, minimum=2, why="a negotiation")
        return v

    def negotiator_config(self):
        """The :class:`agents.NegotiatorConfig` every seat of this config negotiates with."""
        from evolution import EAConfig
        from agents import NegotiatorConfig

        return NegotiatorConfig(delta=self.delta, enumerate_limit=self.enumerate_limit,
                                ea=EAConfig(pop_size=self.pop_size, generations=self.generations,
                                            elite=min(2, self.pop_size - 1), mutation_rate=0.3))

    def instance(self, seed: int) -> tuple[TaskSpec, list[NegotiateRobot]]:
        """The task and team seed ``seed`` negotiates: the fixed ones, or the seed's random draw."""
        if self.random is None:
            return self.task, self.robots
        _, task, robots = self.random.draw(seed, self.max_assignments)
        return (TaskSpec(**task, horizon=self.random.horizon),
                [NegotiateRobot(**r) for r in robots])

    @property
    def max_assignments(self) -> int:
        """Largest R^M of a random discrete instance: both the negotiators' complete search and
        the planner's exact enumeration stay exact."""
        return max(1, min(self.enumerate_limit, PLANNER_MAX_ASSIGNMENTS))
