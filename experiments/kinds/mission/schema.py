"""The ``mission`` config: the map, the team, an optional failure, the methods and their settings."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, field_validator, model_validator

from experiments.registry import ExperimentConfig, StrictModel
from experiments.robot_schema import RobotConfig, check_team
from experiments.schema_types import Point2

METHODS = ("negotiation", "equal_split", "auction", "cbba", "centralized")
BASELINES = ("equal_split", "auction", "cbba", "centralized")


class MapConfig(StrictModel):
    width: float = Field(20.0, gt=4, le=500, description="map width, m")
    height: float = Field(20.0, gt=4, le=500, description="map height, m")
    cell: float = Field(0.5, gt=0, le=5, description="coverage grid cell, m")
    obstacles: list[list[list[float]]] = Field(default_factory=list, description="polygons [[x, y], ...], m")
    random_obstacles: int = Field(0, ge=0, le=50, description="rectangular obstacles drawn from the seed")
    victims: list[Point2] = Field(default_factory=list, description="[[x, y], ...], m")
    n_victims: int = Field(0, ge=0, le=200, description="victims drawn from the seed (when `victims` is empty)")
    objects: list[list[float]] = Field(default_factory=list, description="[[x, y, mass_kg], ...]")
    n_objects: int = Field(0, ge=0, le=12, description="objects drawn from the seed (when `objects` is empty)")
    heavy_fraction: float = Field(0.3, ge=0, le=1, description="share of drawn objects that are heavy")
    light_mass: float = Field(2.5, gt=0, description="mass of a drawn light object, kg")
    heavy_mass: float = Field(12.0, gt=0, description="mass of a drawn heavy object, kg")
    drop_zone: list[float] = Field(default_factory=lambda: [0.0, 0.0, 3.0, 3.0], description="[x0, y0, x1, y1], m")

    @field_validator("drop_zone")
    @classmethod
    def _box(cls, v):
        if len(v) != 4 or not (v[0] < v[2] and v[1] < v[3]):
            raise ValueError(f"drop_zone must be [x0, y0, x1, y1] with x0 < x1 and y0 < y1, got {v}")
        return v

    @field_validator("objects")
    @classmethod
    def _objects(cls, v):
        bad = [k for k, o in enumerate(v) if len(o) != 3 or o[2] <= 0]    # (numbers are finite already)
        if bad:
            raise ValueError(f"objects[{bad[0]}] must be [x, y, mass_kg] with mass > 0, got {v[bad[0]]}")
        return v

    @field_validator("obstacles")
    @classmethod
    def _obstacles(cls, v):
        from shapely.geometry import Polygon

        for k, poly in enumerate(v):
            if len(poly) < 3 or any(len(p) != 2 for p in poly):
                raise ValueError(f"obstacles[{k}] must be a polygon of >= 3 finite [x, y] "
                                 f"vertices, got {poly}")
            shape = Polygon(poly)
            if not shape.is_valid or shape.area <= 0:
                raise ValueError(f"obstacles[{k}] must be a simple polygon with positive area, "
                                 f"got {poly}")
        return v

    @model_validator(mode="after")
    def _inside_the_map(self):
        for name, points in (("victims", self.victims), ("objects", self.objects)):
            for k, p in enumerate(points):
                if not (0 <= p[0] <= self.width and 0 <= p[1] <= self.height):
                    raise ValueError(f"map.{name}[{k}] = {p[:2]} lies outside the "
                                     f"{self.width} x {self.height} m map")
        return self


class MissionRobot(RobotConfig):
    """A robot of the task world: the shared robot fields (``speed`` and ``payload`` default to
    its type's) plus its body; :meth:`build` gives the :class:`envs.task_world.RobotSpec`."""

    type: Literal["scout", "ugv", "hauler"] = Field(..., description="robot type (defaults per type)")
    sensor_width: float | None = Field(None, gt=0, description="footprint swath, m")
    battery: float | None = Field(None, gt=0, description="battery, J")
    heading: float = Field(0.0, description="start heading, rad")
    mass: float | None = Field(None, gt=0, description="kg")
    radius: float | None = Field(None, gt=0, le=3, description="body radius, m")
    turn_rate: float | None = Field(None, gt=0, description="rad/s")
    sensor_range: float | None = Field(None, gt=0, description="range-sensor reach, m")
    comm_range: float | None = Field(None, gt=0, description="radio range, m")

    def build(self):
        from envs.task_world import make_robot

        kw = {k: getattr(self, k) for k in ("speed", "sensor_width", "battery", "payload", "mass", "radius",
                                             "turn_rate", "sensor_range", "comm_range")}
        return make_robot(self.name, self.type, position=tuple(self.position), heading=self.heading,
                          skills=frozenset(self.skills), **kw)


class FailureConfig(StrictModel):
    robot: str = Field(..., description="name of the robot removed")
    at_s: float = Field(..., ge=0, description="mission time of the removal, s")


def _default_robots() -> list[MissionRobot]:
    return [MissionRobot(name="scout", type="scout", position=[2.0, 6.0]),
            MissionRobot(name="ugv", type="ugv", position=[6.0, 2.0]),
            MissionRobot(name="hauler", type="hauler", position=[4.5, 4.5])]


class MissionConfig(ExperimentConfig):
    kind: Literal["mission"] = "mission"
    mission: Literal["search_and_rescue", "cooperative_mapping", "cooperative_transport"] = Field(
        "cooperative_mapping", description="which mission")
    map: MapConfig = Field(default_factory=lambda: MapConfig(random_obstacles=3))
    robots: list[MissionRobot] = Field(default_factory=_default_robots)
    failure: FailureConfig | None = Field(None, description="remove a robot mid-mission")
    methods: list[Literal["negotiation", "equal_split", "auction", "cbba", "centralized"]] = Field(
        default_factory=lambda: list(METHODS), description="allocation methods to run")
    coverage_goal: float = Field(0.95, gt=0, le=1, description="mapping: covered share of coverable cells")
    max_time_s: float = Field(400.0, gt=0, le=100_000, description="mission time limit, s")
    dt: float = Field(0.1, gt=0, le=1, description="world step, s")
    record_every_s: float = Field(1.0, gt=0, description="sample period of the metrics, s")
    max_rounds: int = Field(200, ge=1, le=100_000,
                            description="negotiation: offers before giving up; cbba: consensus rounds before giving up")
    object_value: float = Field(200.0, gt=0, description="transport: value of one delivered object")
    value_per_m2: float = Field(1.0, gt=0, description="areas: value of one swept m^2 (a robot's time costs 1 per s)")
    gif: bool = Field(False, description="save an animated GIF of each method's run in the run's plots/")
    gif_every_s: float = Field(2.0, gt=0, description="simulated seconds between GIF frames")
    auction_block_m: float = Field(4.0, gt=0, description="auction and cbba: side of the area blocks, m")
    cbba_lambda: float = Field(0.95, gt=0, le=1, description="cbba: reward discount λ per τ (score Σ c_j λ^(t_j/τ))")
    cbba_tau_s: float | None = Field(None, gt=0, allow_inf_nan=False,
                                     description="cbba: discount time scale τ, s (default max_time_s / 10)")
    price_lanes: bool = Field(False, description="negotiation/centralized: price area parts with the executor's "
                                                 "lanes, links and turns (plans closer to execution, executed missions slower)")

    @field_validator("robots")
    @classmethod
    def _team(cls, v):
        check_team(v, minimum=1, why="a mission")
        return v

    @field_validator("methods")
    @classmethod
    def _methods(cls, v):
        if not v or len(set(v)) != len(v):
            raise ValueError(f"methods must be a non-empty list without repeats, got {v}")
        return v

    @model_validator(mode="after")
    def _consistent(self):
        W, H = self.map.width, self.map.height
        for r in self.robots:
            r.check_inside(W, H, "map")
        if self.failure is not None and self.failure.robot not in [r.name for r in self.robots]:
            raise ValueError(f"failure.robot {self.failure.robot!r} is not one of the robots "
                             f"{[r.name for r in self.robots]}")
        if self.mission == "search_and_rescue" and not (self.map.victims or self.map.n_victims):
            raise ValueError("search_and_rescue needs map.victims or map.n_victims > 0")
        if self.mission == "cooperative_transport" and not (self.map.objects or self.map.n_objects):
            raise ValueError("cooperative_transport needs map.objects or map.n_objects > 0")
        return self
